"""How long a new combination of parts takes to compile, cold: ``ws.simulate`` of a built-in scenario in a
fresh process with a fresh, empty kernel directory (``WALLSLIDE_KERNEL_DIR``), continuous and digital mode.

Each repeat is a new process (numba imported and the package loaded before the clock starts), so nothing
is in memory or on disk: every kernel the call uses is typed, lowered and optimised by LLVM, as for a
plug-in author's first run of a new part. The child also reports where numba's time went, from numba's
own event timers (``numba.core.event``): the time inside each top-level kernel's compile (the kernels of
the generated module: ``run_continuous``, ``run_digital``, ``channels``, ...), and within it type inference
(``nopython_type_inference``), lowering to LLVM IR (``native_lowering``) and LLVM's optimisation and code
generation (the time holding numba's LLVM lock, most of it inside the lowering). A second call in the same
process (warm) and a first call in a second process over the now filled directory (the on-disk cache
load) are timed too.

Run it from the repository root::

    python benchmarks/compile_time.py                    # 3 repeats of each mode, the piecewise scenario
    python benchmarks/compile_time.py --repeats 1 --scenario sine

Progress goes to stderr, the results (medians over the repeats) to stdout. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

CHILD = r'''
import json, sys, time
from collections import defaultdict
import numba
from numba.core import event
import wallslide as ws
from wallslide.engine import kernels as K

scenario, mode, channels = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
s = ws.load_scenario(scenario, mode=mode)
kernels, passes = defaultdict(float), defaultdict(float)
depth, llvm = [0], [0.0]


class Kernels(event.Listener):  # the top-level compiles (the generated module's kernels) by name
    def on_start(self, ev):
        depth[0] += 1
        if depth[0] == 1:
            self.t0 = time.perf_counter()

    def on_end(self, ev):
        if depth[0] == 1:
            kernels[ev.data["dispatcher"].py_func.__name__] += time.perf_counter() - self.t0
        depth[0] -= 1


class Passes(event.Listener):  # each pass's own time: minus the passes nested in it (callees' compiles)
    stack = []

    def on_start(self, ev):
        self.stack.append([time.perf_counter(), 0.0])

    def on_end(self, ev):
        t0, nested = self.stack.pop()
        took = time.perf_counter() - t0
        passes[ev.data["name"].split(" [")[0]] += took - nested
        if self.stack:
            self.stack[-1][1] += took


event.register("numba:compile", Kernels())
event.register("numba:run_pass", Passes())
with event.install_timer("numba:llvm_lock", lambda d: llvm.__setitem__(0, llvm[0] + d)):
    t0 = time.perf_counter()
    r = ws.simulate(s)
    if channels:
        r.channel("u1")
    first = time.perf_counter() - t0
t0 = time.perf_counter()
r = ws.simulate(s)
if channels:
    r.channel("u1")
warm = time.perf_counter() - t0
print(json.dumps({"first": first, "warm": warm, "kernels": kernels, "llvm": llvm[0],
                  "typing": passes.get("nopython_type_inference", 0.0), "lowering": passes.get("native_lowering", 0.0),
                  "passes": dict(sorted(passes.items(), key=lambda kv: -kv[1])[:6]), "status": r.run_status[0].message}))
'''


def child(scenario: str, mode: str, kernel_dir: str, channels: bool) -> dict[str, Any]:
    env = dict(os.environ, WALLSLIDE_KERNEL_DIR=kernel_dir)
    out = subprocess.run([sys.executable, "-c", CHILD, scenario, mode, "1" if channels else "0"], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="fresh processes per mode (default 3)")
    parser.add_argument("--scenario", default="piecewise", help="a built-in scenario (default piecewise)")
    parser.add_argument("--channels", action="store_true",
                        help="also compute a derived channel (u1), which compiles the channels kernel")
    args = parser.parse_args()
    print(f"scenario {args.scenario}, {args.repeats} repeats, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} at start\n")
    print("| mode | first call, cold (s) | of it in kernels' compiles | typing | lowering | LLVM lock | "
          "cache load, new process (s) | warm call (s) | kernels compiled (s each) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for mode in ("continuous", "digital"):
        cold, loads = [], []
        for k in range(args.repeats):
            with tempfile.TemporaryDirectory(prefix="wallslide-compile-") as d:
                print(f"[{time.strftime('%H:%M:%S')}] {mode} {k + 1}/{args.repeats}", file=sys.stderr)
                cold.append(child(args.scenario, mode, d, args.channels))
                loads.append(child(args.scenario, mode, d, args.channels)["first"])
        med = {key: statistics.median(c[key] for c in cold) for key in ("first", "warm", "llvm", "typing",
                                                                          "lowering")}
        names = sorted({n for c in cold for n in c["kernels"]})
        per = {n: statistics.median(c["kernels"].get(n, 0.0) for c in cold) for n in names}
        print(f"| {mode} | {med['first']:.2f} | {sum(per.values()):.2f} | {med['typing']:.2f} | "
              f"{med['lowering']:.2f} | {med['llvm']:.2f} | {statistics.median(loads):.2f} | {med['warm']:.3f} | "
              + ", ".join(f"{n} {v:.2f}" for n, v in per.items()) + " |")
    print("\nmedians over the repeats; typing, lowering: numba's passes, each's own time (without the compiles "
          "of the callees nested in it) summed over every function compiled; "
          "LLVM lock: time holding numba's LLVM lock (optimisation, code generation, much of it inside lowering)")


if __name__ == "__main__":
    main()
