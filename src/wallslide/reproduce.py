"""``wallslide reproduce``: run Section 5 with both gain presets and measure every claim.

Data flow: variants x scenarios -> batch simulations over seeds -> claim measurements ->
:class:`Reproduction` -> files (claims.json, figures, report.md, report.html; see
:mod:`wallslide.report`). Every number in the report comes from these runs; the only numbers typed
in are the paper's own values, quoted as such in :mod:`wallslide.claims`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .certify import Certificate, certify, lyapunov_matrices, lyapunov_v1
from .claims import CLAIMS, Claim, bound_episodes, hover_window
from .config import load
from .controllers import EstimatorForm
from .engine import simulate_runs
from .gains import PRESETS
from .result import SimulationResult
from .scenario import Scenario

SCENARIOS = ("sine", "piecewise", "texture")
PRESET_NAMES = ("certified", "paper")
#: memory kept per run and output sample, for :func:`estimate_memory`: the states (6 float64) and
#: the channels derived from them for the claims (measured: about 90 bytes in all)
BYTES_PER_SAMPLE = 128
BYTES_FIXED = 256 * 2**20  # the interpreter, the kernels, the figures


@dataclass(frozen=True)
class Variant:
    preset: str
    form: EstimatorForm

    @property
    def label(self) -> str:
        return self.preset if self.form is EstimatorForm.DERIVED else f"{self.preset}, printed (15)"


VARIANTS = tuple(Variant(p, f) for f in (EstimatorForm.DERIVED, EstimatorForm.PRINTED) for p in PRESET_NAMES)


def variant_scenario(name: str, v: Variant) -> Scenario:
    s = load(name, gains=v.preset)
    return replace(s, controller=replace(s.controller, estimator_form=v.form))


@dataclass
class VariantRuns:
    """All runs of one scenario with one variant: ``results[k]`` used seed ``seeds[k]``."""

    scenario: Scenario
    variant: Variant
    seeds: list[int]
    results: list[SimulationResult]

    @property
    def default(self) -> SimulationResult:
        """The run with the scenario's own seed (the one the figures show)."""
        return self.results[self.seeds.index(self.scenario.initial.seed)]


def run_variant(name: str, v: Variant, n_seeds: int) -> VariantRuns:
    s = variant_scenario(name, v)
    seeds = list(range(s.initial.seed, s.initial.seed + n_seeds))
    runs = [s.with_seed(k) for k in seeds]
    z0 = np.stack([r.draw_initial_state() for r in runs])
    batch = simulate_runs(runs, z0)
    return VariantRuns(s, v, seeds, [batch.run(i) for i in range(len(seeds))])


def _spread(values: list[float | None], badness: Callable[[float | None], float]) -> tuple[float | None, float | None]:
    """(median, worst) over seeds, ranked by the claim's badness; None (e.g. "never settles", or the run
    stopped before the part the claim is about) ranks as the worst."""
    ranked = sorted(values, key=badness)
    worst = ranked[-1]
    med_pos = (len(ranked) - 1) / 2
    lo, hi = ranked[math.floor(med_pos)], ranked[math.ceil(med_pos)]
    med = None if lo is None or hi is None else 0.5 * (lo + hi)
    return med, worst


def claim_record(c: Claim, runs: VariantRuns) -> dict[str, Any]:
    measured = [c.measure(r) for r in runs.results]
    first = measured[runs.seeds.index(runs.scenario.initial.seed)]
    med, worst = _spread([m.value for m in measured], c.badness)
    return {
        "id": c.id, "scenario": c.scenario, "claim": c.claim, "paper_value": c.paper_value,
        "measured": first.value, "passed": first.passed, "preset": runs.variant.preset,
        "estimator_form": runs.variant.form.value, "unit": c.unit, "criterion": c.criterion,
        "seed": runs.scenario.initial.seed,
        "seeds": {"n": len(measured), "first": runs.seeds[0], "last": runs.seeds[-1], "median": med, "worst": worst,
                  "passed": sum(m.passed for m in measured)},
    }


@dataclass
class Diagnosis:
    """Numbers that explain how each preset behaves (all measured on the default-seed runs)."""

    values: dict[str, Any] = field(default_factory=dict)


def _swings(mu: np.ndarray, level: float) -> int:
    """Number of passages from one side (beyond +level or below -level) to the other."""
    side = np.where(mu >= level, 1, np.where(mu <= -level, -1, 0))
    side = side[side != 0]
    return int(np.count_nonzero(np.diff(side) != 0))


def diagnose(runs: dict[tuple[str, Variant], VariantRuns], certificates: dict[str, Certificate]) -> Diagnosis:
    d: dict[str, Any] = {}
    for preset in PRESET_NAMES:
        r = runs[("sine", Variant(preset, EstimatorForm.DERIVED))].default
        B = r.scenario.controller.projection.B
        g = r.scenario.controller.gains
        mu1 = r.mu1_hat[r.valid]
        late = r.t[r.valid] >= 3.0
        entry: dict[str, Any] = {
            "fraction_mu1_beyond_B": float(np.mean(np.abs(mu1) >= B)),
            "fraction_mu1_beyond_B_after_3s": float(np.mean(np.abs(mu1[late]) >= B)),
            "mu1_swings_between_bounds": _swings(mu1, B),
            "mu1_range_after_3s": [float(mu1[late].min()), float(mu1[late].max())],
            "bound_episodes": bound_episodes(r),
            "kv_minus_k2": g.kv - g.k2,
        }
        # dV2/dt along the run: with the certificate's (k1, k3) when there is one, else for several k1
        # (k3 from the certified preset: both presets share the attitude gains)
        own = certificates[preset]
        k3 = own.k3 if own.k3 is not None else (certificates["certified"].k3 or 1.0)
        k1_values = (own.k1,) if own.k1 is not None else (0.1, 1.0, 10.0)
        err = np.column_stack([r.y - r.y_d, r.vy - r.vy_d, r.theta - r.theta_d, r.omega])[r.valid]
        mu0 = r.mu0[r.valid]
        inc = {}
        for k1 in k1_values:
            m1, _ = lyapunov_matrices(g, k1, k3)
            v2 = (lyapunov_v1(err, m1) + 0.5 * g.ke1 * (mu0 - r.mu1_hat[r.valid]) ** 2
                  + 0.5 * g.ke2 * (mu0 - r.mu2_hat[r.valid]) ** 2)
            dv = np.diff(v2)
            inc[f"{k1:.6g}"] = {"k1": float(k1), "k3": float(k3),
                                "fraction_of_intervals_increasing": float(np.mean(dv > 1e-9 * v2[0])),
                                "largest_increase": float(dv.max()), "V2_start": float(v2[0]), "V2_end": float(v2[-1])}
        entry["V2_increase_by_k1"] = inc
        d[preset] = entry
    # the printed form of (15) in sine, both presets
    for preset in PRESET_NAMES:
        r = runs[("sine", Variant(preset, EstimatorForm.PRINTED))].default
        k = np.flatnonzero(r.valid)[-1]
        d[f"printed_{preset}"] = {"final_mu2_hat": float(r.mu2_hat[k]), "final_mu1_hat": float(r.mu1_hat[k]),
                                  "mu0": float(r.mu0[k]), "theta_d": float(r.theta_d[k])}
    # hover in piecewise, certified: the position estimate and the creep it causes
    r = runs[("piecewise", Variant("certified", EstimatorForm.DERIVED))].default
    t0, t1 = hover_window(r)
    k = int(np.searchsorted(r.t, t1 - 1e-9)) - 1
    w = (r.t >= t0 + 3.0) & (r.t < t1)
    first = (r.t >= t0) & (r.t < t0 + 1.0)
    slide = (r.t >= t0 + 0.5) & (r.t < t1)
    k_min = int(np.argmin(np.where(first, r.mu1_hat, np.inf)))
    k_back = int(np.argmax(slide & (r.mu1_hat >= r.mu0 - 0.1)))  # mu1_hat back within 0.1 of mu0
    d["hover_certified"] = {"t0": t0, "t1": t1, "mu1_hat_end": float(r.mu1_hat[k]), "mu0": float(r.mu0[k]),
                            "max_abs_y_error_late": float(np.max(np.abs(r.y - r.y_d)[w])),
                            "mean_vy_late": float(np.mean(r.vy[w])),
                            "overshoot": float(np.max((r.y - r.y_d)[first])),
                            "mu1_hat_min": float(r.mu1_hat[k_min]), "t_mu1_hat_min": float(r.t[k_min]),
                            "t_mu1_hat_back": float(r.t[k_back]) if slide[k_back] else None,
                            "v_rel_slide": [float(np.min(r.v_rel[slide])), float(np.max(r.v_rel[slide]))],
                            "y_error_end": float((r.y - r.y_d)[k])}
    return Diagnosis(d)


@dataclass
class Reproduction:
    n_seeds: int
    runs: dict[tuple[str, Variant], VariantRuns]
    claims: list[dict[str, Any]]
    certificates: dict[str, Certificate]
    diagnosis: Diagnosis
    #: the sampled-data answer (wallslide.sampling) of each scenario with the certified gains
    sampled: dict[str, Any] = field(default_factory=dict)


def estimate_memory(n_seeds: int) -> int:
    """Bytes that :func:`reproduce` keeps at the end, about: every run of every variant and
    scenario is kept, seeds x variants x output samples x BYTES_PER_SAMPLE."""
    samples = sum(load(name).output_times().size for name in SCENARIOS)
    return n_seeds * len(VARIANTS) * samples * BYTES_PER_SAMPLE + BYTES_FIXED


def reproduce(n_seeds: int = 20) -> Reproduction:
    """Run everything and measure every claim (no files written)."""
    runs: dict[tuple[str, Variant], VariantRuns] = {}
    for v in VARIANTS:
        for name in SCENARIOS:
            runs[(name, v)] = run_variant(name, v, n_seeds)
    records = []
    for c in CLAIMS:
        for v in VARIANTS:
            if v.form is EstimatorForm.PRINTED and not c.about_estimates:
                continue
            records.append(claim_record(c, runs[(c.scenario, v)]))
    certificates = {p: certify(PRESETS[p][0]) for p in PRESET_NAMES}
    from .sampling import sampled_certificate

    sampled = {name: sampled_certificate(variant_scenario(name, Variant("certified", EstimatorForm.DERIVED)))
               for name in SCENARIOS}
    return Reproduction(n_seeds, runs, records, certificates, diagnose(runs, certificates), sampled)


__all__ = ["reproduce", "Reproduction", "VARIANTS", "Variant"]
