"""Accuracy of the engine on the paper's scenarios, against an independent tight reference.

For each built-in scenario and gain preset: continuous mode at its default tolerances against scipy
LSODA and Radau at rtol 1e-12 (the same right-hand side, integrated by scipy), and digital mode at
several sample rates against continuous mode. Prints a Markdown table.

    python benchmarks/accuracy.py            # about two minutes on two cores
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
    args = parser.parse_args()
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


if __name__ == "__main__":
    t0 = time.perf_counter()
    main()
    print(f"\n({time.perf_counter() - t0:.0f} s; wallslide {ws.__version__}, default rtol = 6e-7, atol = 1e-9)")
