"""What smooth joins (``[trajectory] blend``) do to the estimates and the tracking at the joins of `piecewise`.

For each gain preset and blend time (0 = the paper's non-smooth joins), simulates `piecewise` from
the initial states of seeds 1..N (continuous mode) and measures, at each join t_j (10, 15, 25 s),
over the window from the blend's start ``t_j - blend/2`` to the next one (or the end of the run):

- at bound: the time some estimate spends within 0.005 of the projection bound B + varsigma (s),
  and the number of separate episodes (as the claims of simulation 2 count them);
- re-convergence: the time after t_j from which both |mu_i_hat - mu0| <= 0.05 hold up to the end of
  the window (s; "never" in the hover, where f(v_rel) = 0 leaves the estimates unobservable);
- the peak |y - y_d| (m) and |theta - theta_d| (rad) in the window, and the peak thrust u1 (N).

Prints a Markdown table of medians over the seeds (and the worst peak error)::

    python benchmarks/joins.py               # 20 seeds, blends 0, 0.25, 0.5, 1, 2 s; about a minute
    python benchmarks/joins.py --seeds 5 --blends 0 0.5
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

import wallslide as ws
from wallslide.claims import BOUND_MARGIN
from wallslide.config import with_overrides
from wallslide.metrics import ESTIMATE_TOLERANCE


def join_metrics(r: ws.SimulationResult, blend: float) -> list[dict[str, float | None]]:
    """The measures above for each join of one run."""
    s = r.scenario
    joins = list(s.trajectory.joins())
    bound = s.controller.projection.bound
    t = r.t
    dt = s.engine.output_interval
    est = r.estimates
    mu0 = r.mu0
    out = []
    for k, tj in enumerate(joins):
        t0 = tj - 0.5 * blend
        t1 = joins[k + 1] - 0.5 * blend if k + 1 < len(joins) else s.duration
        w = (t >= t0 - 1e-9) & (t < t1 - 1e-9) & r.valid
        at = np.max(np.abs(est[w]), axis=1) >= bound - BOUND_MARGIN
        episodes = int(np.count_nonzero(at[1:] & ~at[:-1]) + int(at[0])) if at.size else 0
        ok = np.all(np.abs(est[w] - mu0[w][:, None]) <= ESTIMATE_TOLERANCE, axis=1)
        after = t[w] >= tj - 1e-9
        ok_after, t_after = ok[after], t[w][after]
        if ok_after.size == 0 or not ok_after[-1]:
            reconv = None
        else:
            bad = np.flatnonzero(~ok_after)
            reconv = float(t_after[bad[-1] + 1] - tj) if bad.size else 0.0
        out.append({"join": tj, "at_bound": float(np.count_nonzero(at) * dt), "episodes": float(episodes),
                    "reconv": reconv, "y_err": float(np.max(np.abs(r.y[w] - r.y_d[w]))),
                    "theta_err": float(np.max(np.abs(r.theta[w] - r.theta_d[w]))),
                    "u1": float(np.max(np.abs(r.u1[w]))), "est": float(np.max(np.abs(est[w])))})
    return out


def _median(values: list[float | None]) -> str:
    if any(v is None for v in values):
        n = sum(v is None for v in values)
        return "never" if n == len(values) else f"{np.median([v for v in values if v is not None]):.2f} ({n} never)"
    return f"{np.median(values):.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--blends", type=float, nargs="+", default=[0.0, 0.25, 0.5, 1.0, 2.0])
    parser.add_argument("--presets", nargs="+", default=["certified", "paper"])
    args = parser.parse_args()
    print("| gains | blend (s) | join (s) | at bound (s) | bound episodes | re-convergence after t_j (s) | "
          "peak \\|y - y_d\\| (mm), median / worst | peak \\|theta - theta_d\\| (rad) | peak u1 (N) | max \\|mu_hat\\| |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for preset in args.presets:
        base = with_overrides(ws.load_scenario("piecewise"), gains=preset)
        z0 = np.stack([base.draw_initial_state(seed) for seed in range(1, args.seeds + 1)])
        for blend in args.blends:
            s = replace(base, trajectory=replace(base.trajectory, blend=blend))
            r = ws.simulate(s, z0)
            rows = [join_metrics(r.run(i), blend) for i in range(args.seeds) if r.run(i).status.status.value == "completed"]
            for k, tj in enumerate(s.trajectory.joins()):
                m = [row[k] for row in rows]
                y = [x["y_err"] for x in m]
                print(f"| {preset} | {blend:g} | {tj:g} | {np.median([x['at_bound'] for x in m]):.2f} | "
                      f"{np.median([x['episodes'] for x in m]):g} | {_median([x['reconv'] for x in m])} | "
                      f"{1e3 * np.median(y):.3g} / {1e3 * np.max(y):.3g} | {np.median([x['theta_err'] for x in m]):.3f} | "
                      f"{np.median([x['u1'] for x in m]):.1f} | {np.median([x['est'] for x in m]):.3f} |")
            if len(rows) < args.seeds:
                print(f"| {preset} | {blend:g} | - | {args.seeds - len(rows)} of {args.seeds} runs did not complete | | | | | | |")


if __name__ == "__main__":
    main()
