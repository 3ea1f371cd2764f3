"""Writing a :class:`~wallslide.reproduce.Reproduction`: claims.json, figures, report.md, report.html.

The report is built once as a list of blocks (headings, paragraphs, tables, code, figures) and
rendered twice, to Markdown and to a single self-contained HTML file with the figures embedded.
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from ._version import __version__
from ._jit import backend_name
from .certify import format_certificate
from .claims import BOUND_MARGIN, SETTLE_THETA, SETTLE_Y, SLIGHT_SURGE, SURGE_BASELINE
from .config import dumps
from .controllers import EstimatorForm
from .outputs import dumps_json
from .plotting import plot_estimates, plot_states
from .reproduce import PRESET_NAMES, SCENARIOS, Reproduction, Variant


@dataclass(frozen=True)
class Block:
    kind: str  # "h1", "h2", "h3", "p", "table", "pre", "img"
    content: Any
    extra: Any = None


def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "never" if unit == "s" else "n/a"
    if isinstance(v, float):
        text = f"{v:.4g}"
    else:
        text = str(v)
    return f"{text} {unit}" if unit and unit not in ("1", "episodes") else text


def write_figures(rep: Reproduction, out: Path) -> dict[str, str]:
    """The figures (PNG) of the report: file name -> caption."""
    figs: dict[str, str] = {}
    for preset in PRESET_NAMES:
        v = Variant(preset, EstimatorForm.DERIVED)
        for name in SCENARIOS:
            r = rep.runs[(name, v)].default
            fig, _ = plot_states(r)
            fig.savefig(out / f"{name}_{preset}_states.png", dpi=110)
            figs[f"{name}_{preset}_states.png"] = f"{name}, {preset} gains: states against their references"
            fig, _ = plot_estimates(r)
            fig.savefig(out / f"{name}_{preset}_estimates.png", dpi=110)
            figs[f"{name}_{preset}_estimates.png"] = f"{name}, {preset} gains: estimates against mu0, with the bound"
    fig = Figure(figsize=(11.0, 3.6))
    axs = fig.subplots(1, 2, sharey=True)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.86, bottom=0.14, wspace=0.06)
    for ax, preset in zip(axs, PRESET_NAMES):
        r = rep.runs[("sine", Variant(preset, EstimatorForm.DERIVED))].default
        plot_estimates(r, ax=ax, which=("mu1_hat",))
        g = r.scenario.controller.gains
        ax.set_title(f"sine, {preset} gains (k2 = {g.k2:g}, kv = {g.kv:g}): position-channel estimate", fontsize=9)
    axs[1].set_ylabel("")
    fig.savefig(out / "sine_mu1_presets.png", dpi=110)
    figs["sine_mu1_presets.png"] = "sine: mu1_hat with the certified gains (left) and the paper's Table 1 gains (right)"
    fig = Figure(figsize=(11.0, 3.6))
    axs = fig.subplots(1, 2, sharey=True)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.86, bottom=0.14, wspace=0.06)
    for ax, form in zip(axs, (EstimatorForm.DERIVED, EstimatorForm.PRINTED)):
        r = rep.runs[("sine", Variant("certified", form))].default
        plot_estimates(r, ax=ax, which=("mu2_hat",))
        ax.set_title(f"sine, certified gains: mu2_hat with eq. (15) {form.value}", fontsize=9)
    axs[1].set_ylabel("")
    fig.savefig(out / "sine_mu2_forms.png", dpi=110)
    figs["sine_mu2_forms.png"] = "sine: mu2_hat with the derivation-consistent (15) (left) and the printed (15) (right)"
    return figs


def _claims_table(claims: list[dict[str, Any]], n_seeds: int) -> Block:
    header = ["claim", "scenario", "gains", "eq. (15)", "the paper says", "paper", "test", "measured (seed 1)",
              "result", f"median / worst over {n_seeds} seeds", "seeds passing"]
    rows = []
    for c in claims:
        rows.append([c["id"], c["scenario"], c["preset"], c["estimator_form"], c["claim"], c["paper_value"],
                     c["criterion"], _fmt(c["measured"], c["unit"]), "PASS" if c["passed"] else "FAIL",
                     f"{_fmt(c['seeds']['median'], c['unit'])} / {_fmt(c['seeds']['worst'], c['unit'])}",
                     f"{c['seeds']['passed']}/{c['seeds']['n']}"])
    return Block("table", header, rows)


def _summary_rows(claims: list[dict[str, Any]]) -> list[list[str]]:
    rows = []
    for preset in PRESET_NAMES:
        for form in ("derived", "printed"):
            sel = [c for c in claims if c["preset"] == preset and c["estimator_form"] == form]
            if not sel:
                continue
            failed = [c["id"] for c in sel if not c["passed"]]
            rows.append([preset, form, f"{len(sel) - len(failed)}/{len(sel)}", ", ".join(failed) or "-"])
    return rows


def build_blocks(rep: Reproduction, figures: dict[str, str], command: str) -> list[Block]:
    d = rep.diagnosis.values
    cert, paper = rep.certificates["certified"], rep.certificates["paper"]
    dc, dp = d["certified"], d["paper"]
    pc, pp = d["printed_certified"], d["printed_paper"]
    hov = d["hover_certified"]
    by = {(c["id"], c["preset"], c["estimator_form"]): c for c in rep.claims}
    s1mu1_c, s1mu1_p = by[("S1-mu1", "certified", "derived")], by[("S1-mu1", "paper", "derived")]
    blocks = [
        Block("h1", "wallslide: reproduction of Section 5"),
        Block("p", f"Written by wallslide {__version__} ({backend_name()}) with `{command}`. Every number below "
                   "was measured on the runs this command made; the only numbers typed in are the paper's own, "
                   "in the column 'paper'. The scenario files of every run are in `configs/`."),
        Block("p", f"Each of the paper's three simulations ran with the **certified** gains (Table 1 with k2 = 1) "
                   f"and with the **paper** gains (Table 1 verbatim), each with the derivation-consistent eq. (15) "
                   f"and, for the claims about the estimates, with eq. (15) as printed. Each configuration ran "
                   f"from {rep.n_seeds} random initial states (seeds {rep.claims[0]['seeds']['first']}-"
                   f"{rep.claims[0]['seeds']['last']}); 'measured' is the run with the scenario's default seed, "
                   "which the figures show."),
        Block("h2", "Summary"),
        Block("table", ["gains", "eq. (15)", "claims passed (seed 1)", "failed"], _summary_rows(rep.claims)),
        Block("h2", "Why the paper's gains fail"),
        Block("p", f"The stability certificate of Proposition 1 needs 0 < k2 < kv (docs/paper-errata.md#e5). "
                   f"Table 1 has k2 = 10 and kv = 2: `wallslide certify --gains paper` reports "
                   f"'{paper.failures[0]}'. The (2,2) entry of M2, kv - k2 = {dp['kv_minus_k2']:g}, is negative, so -dV1/dt is indefinite for "
                   f"every k1: the proof gives no guarantee, and V2 of eq. (7) is not a Lyapunov function."),
        Block("p", f"The runs show what that costs. In `sine` with the paper's gains, mu1_hat (the position-channel "
                   f"estimate, eq. (14), driven by v_err + k2 p_err) does not settle: after the first 3 s it "
                   f"ranges over [{dp['mu1_range_after_3s'][0]:.3f}, {dp['mu1_range_after_3s'][1]:.3f}], "
                   f"sits beyond B on {100 * dp['fraction_mu1_beyond_B_after_3s']:.0f} % of the samples, and swings "
                   f"{dp['mu1_swings_between_bounds']} times from one projection bound to the other; the claim "
                   f"'within 0.05 of mu0 in 3 s' fails (settles: {_fmt(s1mu1_p['measured'], 's')}; over the seeds "
                   f"{s1mu1_p['seeds']['passed']}/{s1mu1_p['seeds']['n']} pass). With k2 = 1 the same estimate "
                   f"settles at {_fmt(s1mu1_c['measured'], 's')} ({s1mu1_c['seeds']['passed']}/"
                   f"{s1mu1_c['seeds']['n']} seeds pass), sits beyond B on "
                   f"{100 * dc['fraction_mu1_beyond_B_after_3s']:.0f} % of the samples after 3 s and swings "
                   f"{dc['mu1_swings_between_bounds']} times. Along the paper-gain run, V2 of eq. (7) increases on "
                   + ", ".join(f"{100 * v['fraction_of_intervals_increasing']:.0f} % of the output intervals for "
                               f"k1 = {v['k1']:g}" for v in dp["V2_increase_by_k1"].values())
                   + " (no k1 > 0 certifies these gains; k3 as for the certified gains); along the certified run, "
                   "with its certificate's k1 and k3, it increases on "
                   + ", ".join(f"{100 * v['fraction_of_intervals_increasing']:.0f} %"
                               for v in dc["V2_increase_by_k1"].values())
                   + " of them. The "
                   "projection still keeps every estimate within B + varsigma, which is why the tracking itself "
                   "stays acceptable: the bounded, wrong estimate acts as a bounded disturbance."),
        Block("img", "sine_mu1_presets.png", figures["sine_mu1_presets.png"]),
        Block("h2", "The printed eq. (15)"),
        Block("p", f"As printed, (15) uses theta instead of theta - theta_d and drops 1/J (docs/paper-errata.md#e1). "
                   f"Sliding at theta_d = {pc['theta_d']:g} rad with theta = theta_d, its law is "
                   f"k4 theta u1 f sin(theta) r / k_e2, not zero, so mu2_hat is pushed away from mu0: in `sine` it ends at "
                   f"{pc['final_mu2_hat']:.3f} (certified gains) and {pp['final_mu2_hat']:.3f} (paper gains) "
                   f"against mu0 = {pc['mu0']:g}, held only by the projection."),
        Block("img", "sine_mu2_forms.png", figures["sine_mu2_forms.png"]),
        Block("h2", "Claims"),
        Block("p", f"Thresholds the paper leaves open, chosen here: 'stabilized' means |y - y_d| <= {SETTLE_Y:g} m "
                   f"and |theta - theta_d| <= {SETTLE_THETA:g} rad; 'reaches the bound' means within "
                   f"{BOUND_MARGIN:g} of B + varsigma; a 'slight' surge is at most {SLIGHT_SURGE:g} m (the bound of "
                   f"simulation 1) from a loop that was settled over the {SURGE_BASELINE:g} s before the change. "
                   f"'never' means the quantity never settles within the run."),
        _claims_table(rep.claims, rep.n_seeds),
        Block("p", f"About the hover of `piecewise` (certified gains): at the velocity step into the hover "
                   f"(t = {hov['t0']:g} s) the deceleration drives mu1_hat to the lower bound ({hov['mu1_hat_min']:.2f} "
                   f"at t = {hov['t_mu1_hat_min']:.2f} s) and the vehicle overshoots the hover height by "
                   f"{100 * hov['overshoot']:.1f} cm. It then slides back down slowly (v_rel between "
                   f"{hov['v_rel_slide'][0]:.3f} and {hov['v_rel_slide'][1]:.3f} m/s): eq. (2) is steep near zero slip "
                   f"(f'(0) = C A = 19 s/m), so this slow slip is both excitation enough for mu1_hat to climb back "
                   f"(within 0.1 of mu0 by t = {_fmt(hov['t_mu1_hat_back'], 's')}; {hov['mu1_hat_end']:.3f} at the end "
                   f"of the hover against mu0 = {hov['mu0']:g}) and a large damping that makes the last centimetres of "
                   f"height error slow: max |y - y_d| over the hover after its first 3 s is "
                   f"{100 * hov['max_abs_y_error_late']:.1f} cm, {100 * hov['y_error_end']:.1f} cm at its end. This is "
                   f"what the claims 'stabilized within 3 s after each transition' and 'does not affect the flight "
                   f"control' measure."),
        Block("h2", "Stability certificates"),
        Block("pre", "$ wallslide certify --gains certified\n" + format_certificate(cert)),
        Block("pre", "$ wallslide certify --gains paper\n" + format_certificate(paper)),
        *_sampled_blocks(rep),
        Block("h2", "Figures"),
        Block("p", "Like the paper's Figs. 3-8, for each scenario and gain preset (default seed; grey lines mark the "
                   "joins of the trajectory and the change of mu0)."),
    ]
    for preset in PRESET_NAMES:
        blocks.append(Block("h3", f"{preset} gains"))
        for name in SCENARIOS:
            for kind in ("states", "estimates"):
                f = f"{name}_{preset}_{kind}.png"
                blocks.append(Block("img", f, figures[f]))
    return blocks


def _sampled_blocks(rep: Reproduction) -> list[Block]:
    """How fast the digital controller must run (wallslide.sampling), certified gains."""
    if not rep.sampled:
        return []
    rows = []
    for name, c in rep.sampled.items():
        w = c.worst
        rows.append([name, _fmt(c.min_rate, "Hz"), _fmt(c.neutral_rate, "Hz"),
                     "n/a" if w is None else f"t = {w.t:g} s, v_d = {w.v_d:.3g} m/s, theta_d = {w.theta_d:g}, "
                                             f"mu0 = {w.mu0:g}",
                     f"{c.engine_rate:g} Hz", "yes" if c.min_rate is not None and c.engine_rate >= c.min_rate else "no"])
    return [Block("h2", "How fast must the digital controller run"),
            Block("p", "The digital loop (ZOH plant, the estimators' implicit projected step, linearised inside the "
                       "bound) at every 0.05 s of the reference, frozen in time: the smallest rate at which its "
                       "spectral radius is at most exp(-0.5 sigma_c / rate), sigma_c the continuous loop's decay rate "
                       "there (`wallslide certify --scenario NAME`; docs/sampling.md). Below it the attitude "
                       "estimator limit-cycles."),
            Block("table", ["scenario", "certified minimum rate", "stability boundary", "worst operating point",
                            "engine.rate", "enough"], rows)]


def render_markdown(blocks: list[Block]) -> str:
    out: list[str] = []
    for b in blocks:
        if b.kind in ("h1", "h2", "h3"):
            out.append("#" * int(b.kind[1]) + " " + b.content)
        elif b.kind == "p":
            out.append(b.content)
        elif b.kind == "pre":
            out.append("```\n" + b.content + "\n```")
        elif b.kind == "img":
            out.append(f"![{b.extra}]({b.content})\n\n*{b.extra}*")
        elif b.kind == "table":
            header, rows = b.content, b.extra
            cell = lambda x: str(x).replace("|", "\\|")  # noqa: E731
            out.append("| " + " | ".join(map(cell, header)) + " |\n|" + "---|" * len(header) + "\n"
                       + "\n".join("| " + " | ".join(map(cell, r)) + " |" for r in rows))
        out.append("")
    return "\n".join(out)


def _inline(text: str) -> str:
    """Escape for HTML, with `code` and **bold** as in the Markdown."""
    parts = html.escape(text).split("`")
    out = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    while out.count("**") >= 2:
        out = out.replace("**", "<b>", 1).replace("**", "</b>", 1)
    return out


def render_html(blocks: list[Block], folder: Path) -> str:
    body: list[str] = []
    for b in blocks:
        if b.kind in ("h1", "h2", "h3"):
            body.append(f"<{b.kind}>{html.escape(b.content)}</{b.kind}>")
        elif b.kind == "p":
            body.append(f"<p>{_inline(b.content)}</p>")
        elif b.kind == "pre":
            body.append(f"<pre>{html.escape(b.content)}</pre>")
        elif b.kind == "img":
            data = base64.b64encode((folder / b.content).read_bytes()).decode("ascii")
            body.append(f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(b.extra)}">'
                        f"<figcaption>{html.escape(b.extra)}</figcaption></figure>")
        elif b.kind == "table":
            header, rows = b.content, b.extra
            head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
            trs = []
            for r in rows:
                tds = []
                for x in r:
                    cls = ' class="pass"' if x == "PASS" else (' class="fail"' if x == "FAIL" else "")
                    tds.append(f"<td{cls}>{html.escape(str(x))}</td>")
                trs.append("<tr>" + "".join(tds) + "</tr>")
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(trs)}</tbody></table>")
    style = ("body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;line-height:1.45}"
             "table{border-collapse:collapse;font-size:0.85em;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 6px;"
             "vertical-align:top}th{background:#f3f3f3}td.pass{background:#dff3df;font-weight:bold}"
             "td.fail{background:#f8dcdc;font-weight:bold}pre{background:#f7f7f7;padding:0.8em;overflow-x:auto;"
             "font-size:0.85em}figure{margin:1.2em 0}img{max-width:100%}figcaption{font-style:italic;color:#444}")
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>wallslide reproduction"
            f"</title><style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def write_reproduction(rep: Reproduction, folder: Path, command: str) -> None:
    """Write everything into ``folder`` (which must exist and be empty)."""
    figures = write_figures(rep, folder)
    (folder / "claims.json").write_text(dumps_json(rep.claims), encoding="utf-8")
    extra = {"certificates": {p: c.as_dict() for p, c in rep.certificates.items()},
             "diagnosis": rep.diagnosis.values, "n_seeds": rep.n_seeds, "wallslide_version": __version__,
             "backend": backend_name(), "command": command,
             "sampled_data": {name: c.as_dict() for name, c in rep.sampled.items()}}
    (folder / "summary.json").write_text(dumps_json(extra), encoding="utf-8")
    configs = folder / "configs"
    configs.mkdir()
    for (name, v), runs in rep.runs.items():
        tag = f"{name}_{v.preset}_{v.form.value}"
        (configs / f"{tag}.toml").write_text(
            dumps(runs.scenario, header=f"Configuration of the reproduction runs '{tag}' (seeds {runs.seeds[0]}-"
                                        f"{runs.seeds[-1]}; initial.seed is the one the figures show)."),
            encoding="utf-8")
    blocks = build_blocks(rep, figures, command)
    (folder / "report.md").write_text(render_markdown(blocks), encoding="utf-8")
    (folder / "report.html").write_text(render_html(blocks, folder), encoding="utf-8")
