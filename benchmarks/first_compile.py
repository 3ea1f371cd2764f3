"""How long a new combination of kernel parts takes to compile, and a later process to load it.

Each measurement is a fresh Python process with an empty kernel cache (a temporary
``WALLSLIDE_KERNEL_DIR``) that runs one short scenario (``sine``, 1 s) in continuous and in digital
mode: the first process compiles the kernels, a second process with the same cache only loads
them. The times are wall-clock seconds of ``ws.simulate`` alone (numba's import excluded), and the
CPU seconds of the process, which on a loaded machine say more than the wall clock.

    python benchmarks/first_compile.py            # both modes
    python benchmarks/first_compile.py --mode digital

Nothing here asserts a timing (benchmarks/README.md); the docs quote its output (docs/engine.md).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, resource, time
import numba  # noqa: F401 - imported before the clock starts
import wallslide as ws
from wallslide.config import with_overrides
import dataclasses
s = with_overrides(ws.load_scenario("sine"), mode=MODE)
s = dataclasses.replace(s, duration=1.0)
start = time.perf_counter()
r = ws.simulate(s)
wall = time.perf_counter() - start
u = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"wall": wall, "cpu": u.ru_utime + u.ru_stime, "status": r.status.status.value}))
"""


def measure(mode: str, cache: str) -> dict[str, float]:
    env = {**os.environ, "WALLSLIDE_KERNEL_DIR": cache}
    done = subprocess.run([sys.executable, "-c", CHILD.replace("MODE", repr(mode))], env=env, capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=("continuous", "digital"), action="append")
    args = parser.parse_args()
    for mode in args.mode or ("continuous", "digital"):
        with tempfile.TemporaryDirectory(prefix="wallslide-kernels-") as cache:
            first = measure(mode, cache)
            again = measure(mode, cache)
        print(f"{mode:10s}  first process (compiles): {first['wall']:6.1f} s wall, {first['cpu']:6.1f} s CPU;  "
              f"next process (loads the cache): {again['wall']:5.2f} s wall  [{first['status']}]")


if __name__ == "__main__":
    main()
