"""The numbers of docs/controllers.md: the built-in adaptive controller against the two plug-in examples.

Run from the repository root: ``python examples/measure_controllers.py`` (about a minute the first
time, which compiles the plug-ins' kernels). Each configuration runs the `sine` scenario (simulation 1)
from the initial states of seeds 1 to 20, in both modes.
"""
from pathlib import Path
import numpy as np, wallslide as ws
from dataclasses import replace
from wallslide import config

HERE = Path(__file__).resolve().parent
def summarize(label, s, seeds=range(1, 21)):
    rows = []
    for seed in seeds:
        r = ws.simulate(s, seed=seed)
        m = ws.run_metrics(r)
        st = r.status
        late = (r.t >= 3) & r.valid
        rows.append(dict(status=st.status.value, t_first=st.time, end=st.end_time,
                         y=m.max_abs_y_error_settled, th=m.max_abs_theta_error_settled,
                         e1=(m.final_error("mu1_hat") if m.estimates else None),
                         e2=(m.final_error("mu2_hat") if m.estimates else None),
                         s1=(m.settle_time("mu1_hat") if m.estimates else None),
                         mx=m.max_abs_estimate))
    st = [r["status"] for r in rows]
    print(f"--- {label} ({s.engine.mode.value}): statuses {dict((k, st.count(k)) for k in set(st))}")
    r1 = rows[0]
    print(f"  seed 1: status {r1['status']} first event {r1['t_first']} end {r1['end']:.3f}; max|y-y_d| after 3 s {r1['y']}; max|th err| {r1['th']}; final mu0-mu_hat {r1['e1']}, {r1['e2']}; mu1 settle {r1['s1']}; max|mu_hat| {r1['mx']}")
    ys = [r["y"] for r in rows if r["y"] is not None and r["status"] == "completed"]
    if ys: print(f"  completed runs: max|y-y_d| median {np.median(ys):.4g} worst {max(ys):.4g} m")
    e1 = [abs(r["e1"]) for r in rows if r["e1"] is not None and r["status"] == "completed"]
    if e1: print(f"  |mu0 - mu1_hat| at 20 s: median {np.median(e1):.3g} worst {max(e1):.3g}; |mu0-mu2_hat| median {np.median([abs(r['e2']) for r in rows if r['e2'] is not None]):.3g}; max|mu_hat| worst {max(r['mx'] for r in rows):.4g}")
for mode in ("continuous", "digital"):
    summarize("adaptive (built-in)", ws.load_scenario("sine", mode=mode))
    summarize("friction-blind PD", ws.load_scenario(HERE / "pd_sine.toml", mode=mode))
    s = ws.load_scenario(HERE / "pd_sine.toml", mode=mode)
    s = replace(s, controller=replace(s.controller, gains=replace(s.controller.gains, k_theta=300.0, k_omega=40.0)))
    summarize("friction-blind PD, k_theta = 300, k_omega = 40", s)
    summarize("sigma-modification (0.1 1/s)", ws.load_scenario(HERE / "sigma_sine.toml", mode=mode))
