"""Accuracy of the engine on the paper's scenarios, against an independent tight reference.

For each built-in scenario and gain preset: continuous mode at its default tolerances against scipy
LSODA and Radau at rtol 1e-12 (the same right-hand side, integrated by scipy), and digital mode at
several sample rates against continuous mode. Prints a Markdown table.

    python benchmarks/accuracy.py            # about four minutes on two cores
    python benchmarks/accuracy.py --seeds 20 # worst height error over 20 initial states per case,
                                             # at several tolerances (about ten minutes)
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

import wallslide as ws
from wallslide.config import with_overrides
from wallslide.engine.reference import reference_solution


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="LSODA reference only, fewer rates")
    parser.add_argument("--seeds", type=int, default=0, help="instead: the worst error over this many seeds")
    args = parser.parse_args()
    if args.seeds:
        seed_sweep(args.seeds)
        return
    methods = ("LSODA",) if args.quick else ("LSODA", "Radau")
    rates = (1000.0,) if args.quick else (500.0, 1000.0, 2000.0)
    print("| scenario | gains | max \\|y - y_ref\\| (m) | max \\|mu_hat - ref\\| | LSODA vs Radau (m) | engine rhs evals |"
          + "".join(f" digital {r:g} Hz: max \\|y - y_cont\\| (m) |" for r in rates))
    print("|---|---|---|---|---|---|" + "---|" * len(rates))
    for name in ("sine", "piecewise", "texture"):
        for preset in ("certified", "paper"):
            s = with_overrides(ws.load_scenario(name), gains=preset)
            z0 = s.draw_initial_state()
            r = ws.simulate(s, z0)
            refs = {m: reference_solution(s, z0, method=m, rtol=1e-12, atol=1e-14) for m in methods}
            ref = refs["LSODA"].states
            dy = np.max(np.abs(r.y - ref[:, 0]))
            dmu = np.max(np.abs(r.states[:, 4:] - ref[:, 4:]))
            cross = (np.max(np.abs(refs["LSODA"].states[:, 0] - refs["Radau"].states[:, 0]))
                     if "Radau" in refs else float("nan"))
            gaps = []
            for rate in rates:
                d = ws.simulate(replace(s, engine=replace(s.engine, mode=ws.Mode.DIGITAL, rate=rate)), z0)
                gaps.append(np.max(np.abs(d.y - r.y)))
            print(f"| {name} | {preset} | {dy:.1e} | {dmu:.1e} | {cross:.1e} | {int(r.counters[0, 2])} |"
                  + "".join(f" {g:.1e} |" for g in gaps), flush=True)


SWEEP_CASES = (("sine", "paper"), ("piecewise", "paper"), ("texture", "paper"), ("sine", "certified"))
SWEEP_TOLERANCES = ((1e-6, 1e-8), (1e-6, 1e-9), (6e-7, 1e-9), (3e-7, 1e-9))


def seed_sweep(n_seeds: int) -> None:
    """Worst max |y - y_ref| over seeds 1..n for each case and tolerance (reference: LSODA rtol 1e-11)."""
    print("| scenario | gains | " + " | ".join(f"rtol {r:g}, atol {a:g}" for r, a in SWEEP_TOLERANCES) + " |")
    print("|---|---|" + "---|" * len(SWEEP_TOLERANCES))
    for name, preset in SWEEP_CASES:
        s = with_overrides(ws.load_scenario(name), gains=preset)
        worst = [0.0] * len(SWEEP_TOLERANCES)
        for seed in range(1, n_seeds + 1):
            z0 = s.draw_initial_state(seed)
            ref = reference_solution(s, z0, method="LSODA", rtol=1e-11, atol=1e-13).states
            for i, (rtol, atol) in enumerate(SWEEP_TOLERANCES):
                r = ws.simulate(replace(s, engine=replace(s.engine, rtol=rtol, atol=atol)), z0)
                worst[i] = max(worst[i], float(np.max(np.abs(r.y - ref[:, 0]))))
        print(f"| {name} | {preset} | " + " | ".join(f"{w:.1e}" for w in worst) + " |", flush=True)


if __name__ == "__main__":
    t0 = time.perf_counter()
    main()
    print(f"\n({time.perf_counter() - t0:.0f} s; wallslide {ws.__version__}, default rtol = 6e-7, atol = 1e-9)")
