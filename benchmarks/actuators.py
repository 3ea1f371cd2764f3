"""What rotor limits and motor lag do to the paper's piecewise run (docs/actuators.md's table).

The `rotor-limits` scenario (`piecewise`, certified gains, seed 1) on the ideal vehicle, on rotors
with the realistic limits (0 to 9.81 N, l = 0.17 m) without lag and with tau_m from 2 to 20 ms, in
continuous and digital mode, and the realistic vehicle with the paper's gains. Prints a Markdown
table; about a minute on two cores with warm kernel caches (each new combination of parts compiles
once, about 20 s).

    python benchmarks/actuators.py
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

import wallslide as ws
from wallslide.actuators import Ideal, LaggedRotors, Rotors

LIMITS = {"f_min": 0.0, "f_max": 9.81, "l": 0.17}


def row(label: str, s: ws.Scenario) -> str:
    t0 = time.perf_counter()
    r = ws.simulate(s)
    seconds = time.perf_counter() - t0
    m = ws.run_metrics(r)
    late = r.t >= 30.0
    swing = float(np.nanmax(r.u1[late]) - np.nanmin(r.u1[late]))
    forces = np.concatenate([r.f1[r.valid], r.f2[r.valid]])
    cells = [label, s.engine.mode.value, s.controller.preset or "", r.status.status.value,
             f"{m.time_rotor_saturated:.2f} s", f"{m.max_abs_y_error_settled:.4f} m",
             f"{m.max_abs_theta_error_settled:.2g} rad", f"{m.final_error('mu2_hat'):.3g}", f"{swing:.2f} N",
             f"{forces.min():.2f} to {forces.max():.3f} N", f"{r.solver_stats()['rhs_evaluations']:,}",
             f"{seconds * 1e3:.0f} ms"]
    return "| " + " | ".join(cells) + " |"


def main() -> None:
    base = ws.load_scenario("rotor-limits")
    print("| vehicle | mode | gains | status | time saturated | max \\|y - y_d\\| settled | max \\|theta - theta_d\\| "
          "settled | final mu0 - mu2_hat | u1 peak-to-peak after 30 s | rotor forces (applied) | RHS evaluations "
          "| run time |")
    print("|" + "---|" * 12)
    for mode in ("continuous", "digital"):
        cases = [("ideal", Ideal()), ("rotors, no lag", Rotors(**LIMITS))]
        cases += [(f"rotors, tau_m = {tau * 1e3:g} ms", LaggedRotors(**LIMITS, tau_m=tau)) for tau in (0.002, 0.005, 0.01)]
        cases += [("realistic (tau_m = 20 ms)", LaggedRotors(**LIMITS, tau_m=0.02))]
        for label, act in cases:
            s = replace(base, plant=replace(base.plant, actuator=act), engine=replace(base.engine, mode=ws.Mode(mode)))
            ws.simulate(s)  # compile or load the kernels outside the timing
            print(row(label, s), flush=True)
    for mode in ("continuous", "digital"):
        s = ws.load_scenario("rotor-limits", gains="paper", mode=mode)
        print(row("realistic (tau_m = 20 ms)", s), flush=True)


if __name__ == "__main__":
    main()
