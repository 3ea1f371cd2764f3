"""The tilt-guard scenario with and without the tilt saturation, for both paper controllers and both modes.

Prints a Markdown table: status and events, the tilt's range, the time theta spends within 10 mrad
of theta_max, the height error after 3 s, the largest torque::

    python benchmarks/tilt_guard.py      # about a minute with warm kernels
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

import wallslide as ws
from wallslide import config


def row(label: str, s: ws.Scenario) -> str:
    r = ws.simulate(s)
    v = r.valid
    g = config.load("tilt-guard").controller.tilt_guard
    events = ", ".join(f"{k} at {t:.3f} s" for k, t in r.status.events.items() if t is not None) or "none"
    th = r.theta[v]
    dt = s.engine.output_interval
    late = v & (r.t >= 3.0 - 1e-9)
    y_err = f"{np.max(np.abs(r.y - r.y_d)[late]):.3f}" if late.any() else "-"
    return (f"| {label} | {r.status.status.value} | {events} | {th.min():.4f} .. {th.max():.4f} | "
            f"{np.count_nonzero(th >= g.theta_max - 1e-2) * dt:.2f} | {y_err} | {np.max(np.abs(r.u2[v])):.3g} |")


def main() -> None:
    base = config.load("tilt-guard")
    print("| run | status | events | theta min .. max (rad) | time within 10 mrad of theta_max (s) | "
          "max \\|y - y_d\\| after 3 s (m) | max \\|u2\\| (N m) |")
    print("|---|---|---|---|---|---|---|")
    for controller in ("known", "adaptive"):
        s = base if controller == "known" else config.load("tilt-guard", controller="adaptive")
        for mode in ("continuous", "digital"):
            sm = s if mode == "continuous" else replace(s, engine=replace(s.engine, mode=ws.Mode.DIGITAL))
            for guard in (True, False):
                sg = sm if guard else replace(sm, controller=replace(sm.controller, tilt_guard=None))
                label = f"{controller}, {mode}, {'saturated' if guard else 'unsaturated'}"
                print(row(label, sg), flush=True)


if __name__ == "__main__":
    main()
