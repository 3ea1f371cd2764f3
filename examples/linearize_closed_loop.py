"""Linearise the closed loop with python-control, at steady slides and along a run.

Needs the extra ``control`` (``pip install -e ".[control]"``). Run from the repository root::

    python examples/linearize_closed_loop.py            # sine and texture, certified gains
    python examples/linearize_closed_loop.py --all      # and the run sweeps of all three scenarios, both presets

1. At a steady slide (the state on the desired trajectory, the estimates at the true mu0) the
   closed loop is in equilibrium in its error coordinates; ``control.linearize`` at that state and
   time gives the local modes. The attitude channel (theta, omega, mu2_hat) then decouples, with
   characteristic polynomial ``s^3 + k_omega s^2 + (k_theta + G) s + k4 G``,
   ``G = (u1 f(v_rel) sin(theta) r)^2 / (ke2 J^2)``: the script prints both.
2. Along an engine run (every 50 ms), the fastest oscillatory pair of the linearisation: the
   ringing that docs/engine.md reports as -8 +- 120j to -8 +- 190j 1/s.
"""

from __future__ import annotations

import argparse

import control
import numpy as np

import wallslide as ws
from wallslide.interop.control import closed_loop_system


def steady_slide_state(scenario: ws.Scenario, t: float) -> np.ndarray:
    """On the desired trajectory at time t, not rotating, estimates at the true mu0."""
    ref = scenario.trajectory.reference(t)
    mu0 = float(scenario.plant.mu0(t))
    n_est = scenario.layout.n_estimates
    return np.array([float(ref.y_d), float(ref.v_d), float(ref.theta_d), 0.0] + [mu0] * n_est)


def attitude_cubic_roots(scenario: ws.Scenario, t: float, state: np.ndarray) -> np.ndarray:
    """Roots of s^3 + k_omega s^2 + (k_theta + G) s + k4 G at a steady slide."""
    ctrl, veh, gains = scenario.controller, scenario.plant.vehicle, scenario.controller.gains
    ref = scenario.trajectory.reference(t)
    cmd = ctrl.command(t, state[:4], state[4:], ref)
    f = float(scenario.plant.law(ws.relative_velocity(state[1], state[3], veh.r)))
    coupling = float(cmd.u1) * f * np.sin(state[2]) * veh.r
    big_g = coupling**2 / (gains.ke2 * veh.J**2)
    return np.roots([1.0, gains.k_omega, gains.k_theta + big_g, gains.k4 * big_g])


def show(values: np.ndarray) -> str:
    ordered = sorted(values, key=lambda z: (round(z.real, 6), z.imag))
    return ", ".join(f"{z.real:.2f}{z.imag:+.2f}j" if abs(z.imag) > 1e-9 else f"{z.real:.3f}" for z in ordered)


def fastest_pair(loop: object, scenario: ws.Scenario, every: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(imaginary parts, real parts) of the fastest oscillatory eigenvalue pair along the engine run."""
    result = ws.simulate(scenario)
    stride = max(1, int(round(every / scenario.engine.output_interval)))
    im, re = [], []
    for k in range(0, result.t.size, stride):
        eig = np.linalg.eigvals(control.linearize(loop, result.states[k], [], t=float(result.t[k])).A)
        oscillatory = eig[eig.imag > 30.0]  # the estimator-attitude ringing; the slow pairs are below 15 rad/s
        if oscillatory.size:
            z = oscillatory[np.argmax(oscillatory.imag)]
            im.append(z.imag)
            re.append(z.real)
    return np.array(im), np.array(re)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--all", action="store_true", help="sweep the runs of all three scenarios, both presets")
    args = parser.parse_args()

    print("steady slides (certified gains): eigenvalues of control.linearize (1/s)")
    for name, times in (("sine", (0.0, 0.75, 1.5, 3.0)), ("texture", (10.0, 30.0))):
        scenario = ws.load_scenario(name)
        loop = closed_loop_system(scenario)
        for t in times:
            x = steady_slide_state(scenario, t)
            eig = np.linalg.eigvals(control.linearize(loop, x, [], t=t).A)
            print(f"  {name:8s} t = {t:5.2f} s  v_d = {x[1]:+.3f} m/s  mu0 = {x[4]:.1f}:  {show(eig)}")
            print(f"  {'':8s} {'':28s} attitude cubic:  {show(attitude_cubic_roots(scenario, t, x))}")

    print("along the engine run, every 50 ms: the fastest oscillatory pair (1/s)")
    configs = [(n, g) for n in ("sine", "piecewise", "texture") for g in ("certified", "paper")] if args.all else [
        ("sine", "certified")]
    for name, gains in configs:
        scenario = ws.load_scenario(name, gains=gains)
        im, re = fastest_pair(closed_loop_system(scenario), scenario)
        lo, hi = np.percentile(im, [5, 95])
        print(f"  {name:9s} {gains:9s} {im.size:4d} points: Im {im.min():.0f} to {im.max():.0f} "
              f"(5-95 %: {lo:.0f} to {hi:.0f}), Re {re.min():.2f} to {re.max():.2f} (median {np.median(re):.2f})")


if __name__ == "__main__":
    main()
