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
from .plotting import COLORS, phase_legend_handles, plot_abs_errors, plot_estimates, plot_inputs, plot_states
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


COLUMN_TITLE = {"certified": "certified gains", "paper": "paper gains (Table 1)"}
#: the report's figures are drawn this wide (inches) at FIGURE_DPI: 1200 pixels, the page's width
FIGURE_WIDTH = 12.0
FIGURE_DPI = 100


def _side_by_side(rows: int, height: float) -> tuple[Figure, Any]:
    fig = Figure(figsize=(FIGURE_WIDTH, height), layout="constrained")
    axs = fig.subplots(rows, 2, sharex=True, sharey="row", squeeze=False)
    return fig, axs


def _preset_runs(rep: Reproduction, name: str, form: EstimatorForm = EstimatorForm.DERIVED) -> list[Any]:
    return [rep.runs[(name, Variant(p, form))].default for p in PRESET_NAMES]


def _column_title(preset: str, r: Any) -> str:
    g = r.scenario.controller.gains
    text = f"{COLUMN_TITLE[preset]}: k2 = {g.k2:g}, kv = {g.kv:g}"
    return text if r.status.ok else f"{text} (run stopped: {r.status.message})"


def _legend(fig: Figure, entries: list[tuple[Any, str]]) -> None:
    """One legend for the figure, above the axes: never over the data (and the time axis labelled
    only under the bottom row)."""
    grid = fig.axes[0].get_subplotspec().get_gridspec() if fig.axes and fig.axes[0].get_subplotspec() else None
    if grid is not None:
        for ax in fig.axes:
            spec = ax.get_subplotspec()
            if spec is not None and spec.rowspan.stop < grid.nrows:
                ax.set_xlabel("")
    fig.legend([h for h, _ in entries], [t for _, t in entries], loc="outside upper center", ncol=min(len(entries), 6),
               fontsize=9, frameon=False)


def _line(color: str, ls: str = "-") -> Any:
    from matplotlib.lines import Line2D

    return Line2D([], [], color=color, lw=1.3, ls=ls)


def figure_states(rep: Reproduction, name: str) -> Figure:
    """The states against their references, both presets side by side, hovers and joins shaded."""
    fig, axs = _side_by_side(4, 8.6)
    runs = _preset_runs(rep, name)
    for col, (preset, r) in enumerate(zip(PRESET_NAMES, runs)):
        plot_states(r, axes=axs[:, col], legend=False)
        axs[0, col].set_title(_column_title(preset, r), fontsize=10)
        if col:
            for ax in axs[:, col]:
                ax.set_ylabel("")
    _legend(fig, [(_line(COLORS["actual"]), "actual"), (_line(COLORS["desired"], "--"), "desired"),
                  *phase_legend_handles(runs[0].scenario)])
    return fig


def figure_errors_inputs(rep: Reproduction, name: str) -> Figure:
    """Tracking errors on a log scale, the inputs u1 and u2 and the normal force, both presets."""
    fig, axs = _side_by_side(5, 10.0)
    runs = _preset_runs(rep, name)
    for col, (preset, r) in enumerate(zip(PRESET_NAMES, runs)):
        plot_abs_errors(r, axes=axs[:2, col])
        plot_inputs(r, axes=axs[2:, col])
        axs[0, col].set_title(_column_title(preset, r), fontsize=10)
        if col:
            for ax in axs[:, col]:
                ax.set_ylabel("")
    _legend(fig, [(_line(COLORS["actual"]), "run (default seed)"), *phase_legend_handles(runs[0].scenario)])
    return fig


def figure_estimates(rep: Reproduction, name: str) -> Figure:
    """Each estimate against the true mu0 with the projection bound, both presets."""
    runs = _preset_runs(rep, name)
    names = runs[0].estimate_names
    fig, axs = _side_by_side(len(names), 1.4 + 2.6 * len(names))
    for col, (preset, r) in enumerate(zip(PRESET_NAMES, runs)):
        for row, est in enumerate(names):
            ax = axs[row, col]
            plot_estimates(r, ax=ax, which=(est,), legend=False)
            ax.set_ylabel(f"{est}" if col == 0 else "")
            ax.set_title(_column_title(preset, r) if row == 0 else "", fontsize=10)
            if row < len(names) - 1:
                ax.set_xlabel("")
    _legend(fig, [(_line(COLORS["mu1"]), "mu1_hat (position channel)"),
                  (_line(COLORS["mu2"]), "mu2_hat (attitude channel)"), (_line(COLORS["mu0"], "--"), "true mu0"),
                  (_line(COLORS["bound"], ":"), "bound B + varsigma"), *phase_legend_handles(runs[0].scenario)])
    return fig


def _pair_figure(runs: list[Any], titles: list[str], which: str, entries: list[tuple[Any, str]]) -> Figure:
    fig = Figure(figsize=(FIGURE_WIDTH, 4.0), layout="constrained")
    axs = fig.subplots(1, 2, sharey=True)
    for ax, r, title in zip(axs, runs, titles):
        plot_estimates(r, ax=ax, which=(which,), legend=False)
        ax.set_title(title, fontsize=10)
    axs[1].set_ylabel("")
    _legend(fig, entries)
    return fig


def write_figures(rep: Reproduction, out: Path) -> dict[str, str]:
    """The figures (PNG) of the report: file name -> caption."""
    figs: dict[str, tuple[Figure, str]] = {}
    for name in SCENARIOS:
        figs[f"{name}_states.png"] = (figure_states(rep, name), f"{name}: states against their references, "
                                      "certified gains (left) and the paper's gains (right)")
        figs[f"{name}_errors_inputs.png"] = (figure_errors_inputs(rep, name), f"{name}: tracking errors (log scale), "
                                             "inputs u1 and u2, and the wall's normal force")
        figs[f"{name}_estimates.png"] = (figure_estimates(rep, name), f"{name}: the estimates against mu0, with the "
                                         "projection's bound")
    runs = _preset_runs(rep, "sine")
    common = [(_line(COLORS["mu0"], "--"), "true mu0"), (_line(COLORS["bound"], ":"), "bound B + varsigma")]
    figs["sine_mu1_presets.png"] = (
        _pair_figure(runs, [f"sine, {_column_title(p, r)}" for p, r in zip(PRESET_NAMES, runs)], "mu1_hat",
                     [(_line(COLORS["mu1"]), "mu1_hat (position channel)"), *common]),
        "sine: mu1_hat with the certified gains (left) and the paper's Table 1 gains (right)")
    forms = (EstimatorForm.DERIVED, EstimatorForm.PRINTED)
    runs = [rep.runs[("sine", Variant("certified", form))].default for form in forms]
    figs["sine_mu2_forms.png"] = (
        _pair_figure(runs, [f"sine, certified gains: eq. (15) {form.value}" for form in forms], "mu2_hat",
                     [(_line(COLORS["mu2"]), "mu2_hat (attitude channel)"), *common]),
        "sine: mu2_hat with the derivation-consistent (15) (left) and the printed (15) (right)")
    for file, (fig, _) in figs.items():
        fig.savefig(out / file, dpi=FIGURE_DPI)
    return {file: caption for file, (_, caption) in figs.items()}


@dataclass(frozen=True)
class Verdict:
    """A table cell: PASS or FAIL, the measured value, and how the seeds went."""

    passed: bool | None  #: None: not measured for this variant
    text: str
    detail: str = ""

    @property
    def word(self) -> str:
        return "" if self.passed is None else "PASS" if self.passed else "FAIL"


#: the variants of the claims table, left to right, and their column titles
TABLE_VARIANTS = (("certified", "derived", "certified gains"), ("paper", "derived", "paper gains"),
                  ("certified", "printed", "certified, printed (15)"),
                  ("paper", "printed", "paper gains, printed (15)"))


def _verdict(c: dict[str, Any] | None) -> Verdict:
    if c is None:
        return Verdict(None, "-", "not about the estimates")
    s = c["seeds"]
    return Verdict(bool(c["passed"]), _fmt(c["measured"], c["unit"]),
                   f"{s['passed']}/{s['n']} seeds; median {_fmt(s['median'], c['unit'])}, worst "
                   f"{_fmt(s['worst'], c['unit'])}")


def _claims_table(claims: list[dict[str, Any]], n_seeds: int) -> Block:
    """One row per claim; the variants side by side, each cell the seed-1 verdict and the spread."""
    by = {(c["id"], c["preset"], c["estimator_form"]): c for c in claims}
    ids = list(dict.fromkeys(c["id"] for c in claims))
    first = {c["id"]: c for c in reversed(claims)}
    header = ["claim", "scenario", "the paper says", "paper", *(title for _, _, title in TABLE_VARIANTS)]
    rows = []
    for cid in ids:
        c = first[cid]
        rows.append([cid, c["scenario"], c["claim"], c["paper_value"],
                     *(_verdict(by.get((cid, preset, form))) for preset, form, _ in TABLE_VARIANTS)])
    return Block("table", header, rows)


def _criteria_table(claims: list[dict[str, Any]]) -> Block:
    first = {c["id"]: c for c in reversed(claims)}
    ids = list(dict.fromkeys(c["id"] for c in claims))
    return Block("table", ["claim", "measured as"], [[cid, first[cid]["criterion"]] for cid in ids])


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
    """The report's blocks in order: the summary, why the paper's gains fail, the printed eq. (15),
    the claims, the certificates and the figures, with a table of contents after the introduction."""
    blocks = [*_intro_blocks(rep, command), *_paper_gains_blocks(rep, figures), *_printed_form_blocks(rep, figures),
              *_claims_blocks(rep), Block("h2", "Stability certificates"),
              *(Block("pre", f"$ wallslide certify --gains {preset}\n" + format_certificate(rep.certificates[preset]))
                for preset in ("certified", "paper")),
              *_sampled_blocks(rep), *_figure_blocks(figures)]
    blocks.insert(3, Block("toc", [(b.kind, b.content) for b in blocks if b.kind in ("h2", "h3")]))
    return blocks


def _intro_blocks(rep: Reproduction, command: str) -> list[Block]:
    return [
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
    ]


def _paper_gains_blocks(rep: Reproduction, figures: dict[str, str]) -> list[Block]:
    d = rep.diagnosis.values
    paper = rep.certificates["paper"]
    dc, dp = d["certified"], d["paper"]
    by = {(c["id"], c["preset"], c["estimator_form"]): c for c in rep.claims}
    s1mu1_c, s1mu1_p = by[("S1-mu1", "certified", "derived")], by[("S1-mu1", "paper", "derived")]
    return [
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
    ]


def _printed_form_blocks(rep: Reproduction, figures: dict[str, str]) -> list[Block]:
    pc, pp = rep.diagnosis.values["printed_certified"], rep.diagnosis.values["printed_paper"]
    return [
        Block("h2", "The printed eq. (15)"),
        Block("p", f"As printed, (15) uses theta instead of theta - theta_d and drops 1/J (docs/paper-errata.md#e1). "
                   f"Sliding at theta_d = {pc['theta_d']:g} rad with theta = theta_d, its law is "
                   f"k4 theta u1 f sin(theta) r / k_e2, not zero, so mu2_hat is pushed away from mu0: in `sine` it ends at "
                   f"{pc['final_mu2_hat']:.3f} (certified gains) and {pp['final_mu2_hat']:.3f} (paper gains) "
                   f"against mu0 = {pc['mu0']:g}, held only by the projection."),
        Block("img", "sine_mu2_forms.png", figures["sine_mu2_forms.png"]),
    ]


def _claims_blocks(rep: Reproduction) -> list[Block]:
    hov = rep.diagnosis.values["hover_certified"]
    return [
        Block("h2", "Claims"),
        Block("p", f"Thresholds the paper leaves open, chosen here: 'stabilized' means |y - y_d| <= {SETTLE_Y:g} m "
                   f"and |theta - theta_d| <= {SETTLE_THETA:g} rad; 'reaches the bound' means within "
                   f"{BOUND_MARGIN:g} of B + varsigma; a 'slight' surge is at most {SLIGHT_SURGE:g} m (the bound of "
                   f"simulation 1) from a loop that was settled over the {SURGE_BASELINE:g} s before the change. "
                   f"'never' means the quantity never settles within the run."),
        _claims_table(rep.claims, rep.n_seeds),
        Block("p", f"Each cell: the verdict and the value measured on the run with the default seed, then how many "
                   f"of the {rep.n_seeds} initial states pass, with the median and the worst value over them. "
                   "The printed (15) changes only the estimators, so only the claims about the estimates are "
                   "measured with it."),
        Block("h3", "How each claim is measured"),
        _criteria_table(rep.claims),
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
    ]


def _figure_blocks(figures: dict[str, str]) -> list[Block]:
    blocks = [
        Block("h2", "Figures"),
        Block("p", "Like the paper's Figs. 3-8, for each scenario: the certified gains on the left, the paper's on "
                   "the right (default seed, derivation-consistent eq. (15)). Hovers are shaded; dashed grey lines "
                   "mark the joins of the desired trajectory and the change of mu0. Tracking errors are on a log "
                   "scale: the runs' errors span several decades."),
    ]
    for name in SCENARIOS:
        blocks.append(Block("h3", f"Simulation {SCENARIOS.index(name) + 1}: {name}"))
        for kind in ("states", "errors_inputs", "estimates"):
            f = f"{name}_{kind}.png"
            blocks.append(Block("img", f, figures[f]))
    return blocks


def slug(text: str) -> str:
    """A heading's anchor, as GitHub makes them: lower case, punctuation dropped, spaces to '-'."""
    import re

    return re.sub(r"[^\w\- ]", "", text.lower()).strip().replace(" ", "-")


def _md_cell(x: Any) -> str:
    if isinstance(x, Verdict):
        text = f"**{x.word}** {x.text}" if x.word else x.text
        return f"{text}; {x.detail}" if x.detail else text
    return str(x)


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
        elif b.kind == "toc":
            out.append("**Contents**\n\n" + "\n".join(("  " if kind == "h3" else "") + f"- [{text}](#{slug(text)})"
                                                     for kind, text in b.content))
        elif b.kind == "p":
            out.append(b.content)
        elif b.kind == "pre":
            out.append("```\n" + b.content + "\n```")
        elif b.kind == "img":
            out.append(f"![{b.extra}]({b.content})\n\n*{b.extra}*")
        elif b.kind == "table":
            header, rows = b.content, b.extra
            cell = lambda x: _md_cell(x).replace("|", "\\|")  # noqa: E731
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


def _html_cell(x: Any, label: str = "") -> str:
    """One table cell; ``label`` (its column's header) is what a narrow page shows before it (see NARROW)."""
    tag = f' data-label="{html.escape(label)}"' if label else ""
    if isinstance(x, Verdict):
        cls = {True: "pass", False: "fail", None: "na"}[x.passed]
        word = f'<span class="verdict">{x.word}</span> ' if x.word else ""
        detail = f'<span class="seeds">{html.escape(x.detail)}</span>' if x.detail else ""
        return f'<td class="{cls}"{tag}>{word}{html.escape(x.text)}{detail}</td>'
    return f"<td{tag}>{html.escape(str(x))}</td>"


STYLE = ("body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;line-height:1.45;"
         "overflow-wrap:break-word}"
         "h2,h3{scroll-margin-top:0.5em}nav.toc{background:#f7f7f7;padding:0.6em 1.2em;margin:1em 0}"
         "nav.toc ul{margin:0.2em 0;padding-left:1.2em}nav.toc>ul>li{margin:0.15em 0}"
         ".scroll{overflow-x:auto;max-width:100%}"
         "table{border-collapse:collapse;font-size:0.85em;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 6px;"
         "vertical-align:top;text-align:left}th{background:#f3f3f3}td.pass{background:#dff3df}"
         "td.fail{background:#f8dcdc}td.na{color:#777}.verdict{font-weight:bold}"
         ".seeds{display:block;font-size:0.9em;color:#444}"
         "pre{background:#f7f7f7;padding:0.8em;overflow-x:auto;font-size:0.85em}code{overflow-wrap:anywhere}"
         "figure{margin:1.2em 0}img{display:block;width:100%;height:auto}figcaption{font-style:italic;color:#444}")
#: below NARROW_WIDTH px (a phone, 420 px) a table reflows: each row a block, each cell a line led by its
#: column's header (data-label), so no column is off-screen; a figure keeps FIGURE_MIN_WIDTH px (its text
#: at 3/4 of its size: 12-in figures at 100 dpi, 8-10 pt text) and scrolls sideways inside its frame
NARROW_WIDTH = 640
FIGURE_MIN_WIDTH = 900
NARROW = (f"@media (max-width:{NARROW_WIDTH}px){{"
          ".scroll table,.scroll thead,.scroll tbody,.scroll tr,.scroll th,.scroll td{display:block}"
          ".scroll thead tr{position:absolute;left:-9999px;top:-9999px}"
          ".scroll tr{border:1px solid #ccc;margin:0 0 0.8em 0}.scroll td{border:none;border-bottom:1px solid #eee}"
          '.scroll td[data-label]::before{content:attr(data-label);display:block;font-weight:bold;color:#333}'
          f"figure{{overflow-x:auto}}figure img{{width:{FIGURE_MIN_WIDTH}px;max-width:none}}"
          "figcaption{position:sticky;left:0}}")
STYLE += NARROW


def _html_toc(headings: list[tuple[str, str]]) -> str:
    """Nested lists of links: the h2 headings, each with its h3 headings inside."""
    parts = ['<nav class="toc"><b>Contents</b><ul>']
    in_h2, in_sub = False, False
    for kind, text in headings:
        link = f'<a href="#{slug(text)}">{html.escape(text)}</a>'
        if kind == "h3" and in_h2:
            if not in_sub:
                parts.append("<ul>")
                in_sub = True
            parts.append(f"<li>{link}</li>")
            continue
        if in_sub:
            parts.append("</ul>")
            in_sub = False
        if in_h2:
            parts.append("</li>")
        parts.append(f"<li>{link}")
        in_h2 = True
    parts.append(("</ul>" if in_sub else "") + ("</li>" if in_h2 else "") + "</ul></nav>")
    return "".join(parts)


def render_html(blocks: list[Block], folder: Path) -> str:
    body: list[str] = []
    for b in blocks:
        if b.kind in ("h1", "h2", "h3"):
            body.append(f'<{b.kind} id="{slug(b.content)}">{html.escape(b.content)}</{b.kind}>')
        elif b.kind == "toc":
            body.append(_html_toc(b.content))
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
            trs = ["<tr>" + "".join(_html_cell(x, h) for x, h in zip(r, header)) + "</tr>" for r in rows]
            body.append(f'<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>{"".join(trs)}</tbody>'
                        "</table></div>")
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" "
            f"content=\"width=device-width, initial-scale=1\"><title>wallslide reproduction</title>"
            f"<style>{STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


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
