"""Time the in-contact paper scenarios (warm kernels): simulate() of each scenario and mode, the fastest of 9.

Run it against two source trees to compare them, interleaved, e.g. (docs/flight.md)::

    git archive 37a8f76 src | tar -x -C /tmp/base-src
    for i in 1 2 3; do
        PYTHONPATH=/tmp/base-src/src WALLSLIDE_KERNEL_DIR=/tmp/k-base python benchmarks/contact_speed.py
        PYTHONPATH=src WALLSLIDE_KERNEL_DIR=/tmp/k-new python benchmarks/contact_speed.py
    done
"""
import time
import wallslide as ws
print(ws.__file__)
for name in ("sine", "piecewise", "texture"):
    for mode in ("continuous", "digital"):
        s = ws.load_scenario(name, mode=mode)
        ws.simulate(s)  # warm
        ts = []
        for _ in range(9):
            t0 = time.perf_counter(); ws.simulate(s); ts.append(time.perf_counter() - t0)
        print(name, mode, f"{min(ts)*1e3:.2f} ms (min of 9)")
