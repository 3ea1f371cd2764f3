"""A run that never ends is stoppable (wallslide.engine.stop): SIGINT and SIGTERM within 1 s, whether the
kernel is busy with a legitimate long run or stuck in a plug-in that loops inside one call, with nothing
left behind; the wall-clock budget engine.max_wall_seconds; request_stop from another thread."""

from __future__ import annotations

import os
import re
import resource
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import wallslide as ws
from wallslide import config
from wallslide.engine.stop import GRACE_SECONDS
from wallslide.scenario import Mode

from .helpers import shared_files

#: a friction-blind PD controller that, from ``gains.hang_after`` (s) on, never returns from its law
HANG_PLUGIN = '''
from dataclasses import dataclass

import numpy as np

import wallslide as ws


@dataclass(frozen=True)
class HangGains:
    kp: float = 5.0
    kv: float = 2.0
    k_theta: float = 30.0
    k_omega: float = 20.0
    hang_after: float = 1e9


@ws.jitable
def hang_law(t, state, estimates, ref, model, gains):
    y, vy, theta, omega = state[0], state[1], state[2], state[3]
    x = t
    while x >= gains.hang_after:  # loops forever: x + 1e-300 == x
        x = x + 1e-300
    divisor = np.cos(theta)
    u1 = model.m * (model.g - gains.kp * (y - ref.y_d) - gains.kv * (vy - ref.v_d) + ref.a_d) / divisor
    u2 = model.J * (-gains.k_omega * omega - gains.k_theta * (theta - ref.theta_d))
    return ws.Command(u1, u2, divisor, ())


@dataclass(frozen=True)
class HangPD(ws.Controller):
    name = "hanging PD"
    Gains = HangGains
    law = staticmethod(hang_law)
'''


def sine_text(duration: float, mode: str, extra_engine: str = "", controller: str | None = None) -> str:
    """The built-in ``sine`` with another duration and mode, an output every 100 s (a 10^6-s run writes
    10^4 rows), and optionally another controller (its gains table replaced)."""
    text = (Path(ws.__file__).parent / "scenarios" / "sine.toml").read_text()
    text = re.sub(r"duration = 20\.0", f"duration = {duration!r}", text)
    text = text.replace('mode = "continuous"', f'mode = "{mode}"')
    text = text.replace("output_interval = 0.01", "output_interval = 100.0" if duration >= 1e4 else
                        "output_interval = 0.01") + extra_engine
    if controller is not None:
        text = re.sub(r'type = "adaptive".*\n', f'type = "{controller}"\n', text)
        text = re.sub(r"estimator_form = .*\n", "", text)
        text = re.sub(r"\[gains\]\n(.*\n)*?\n", "[gains]\nhang_after = 0.2\n\n", text)
        text = re.sub(r"mu[12]_hat = 0\.0.*\n", "", text)
    return text


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _lock_files(folder: Path) -> list[Path]:
    return sorted(folder.glob(".wallslide-*"))


def _cpu_seconds(pid: int) -> float:
    """CPU time (user + system) a process has used so far, s (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _warm(tmp_path: Path, mode: str, plugin: bool) -> tuple[Path, float]:
    """The scenario file of the case, after one short run of the same parts and mode (so that the
    signalled process loads its kernel from the cache instead of compiling it), and the CPU time that
    short run took (the interpreter's start, the imports, loading the kernel: what the long run spends
    before its kernel computes)."""
    if plugin:  # one file for every case: its kernels compiled once in the session (helpers.shared_files)
        spec = f"{shared_files({'hang.py': HANG_PLUGIN}) / 'hang.py'}:HangPD"
        warm = sine_text(0.1, mode, controller=spec)  # stops before hang_after
        path = sine_text(2e4, mode, controller=spec)  # digital mode's most samples: 2e7
    else:
        warm = sine_text(0.1, mode)
        path = sine_text(1e6, mode)
    args = [sys.executable, "-m", "wallslide", "run", str(_write(tmp_path, "warm.toml", warm)), "--no-figures"]
    done = subprocess.run(args + ["--out", str(tmp_path / "warm")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(args + ["--out", str(tmp_path / "warm2")], capture_output=True, text=True, timeout=600)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert done.returncode == 0, done.stderr
    startup = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return _write(tmp_path, "long.toml", path), startup


@pytest.mark.parametrize("plugin", [False, True], ids=["long-run", "looping-plugin"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_run_within_a_second_and_leaves_nothing(tmp_path: Path, plugin: bool,
                                                                    sig: signal.Signals) -> None:
    """The 10^6-s ``sine`` (continuous mode, busy in the integrator) and a controller plug-in that never
    returns from its law after 0.2 s (digital mode, a 2*10^4-s run): the signal ends the command within 1 s (measured:
    about 0.05 s for the long run, GRACE_SECONDS + ~0.05 s for the stuck plug-in), with exit status
    130 or 143, one line, no output directory and no lock or temporary beside it."""
    mode = "digital" if plugin else "continuous"
    scenario, startup = _warm(tmp_path, mode, plugin)
    out = tmp_path / "out"
    # SIGINT as a terminal's Ctrl-C reaches a command: at its default disposition (a shell starting the suite in the
    # background ignores it, and the child would inherit that; Python then installs no KeyboardInterrupt)
    proc = subprocess.Popen([sys.executable, "-m", "wallslide", "run", str(scenario), "--out", str(out),
                             "--no-figures"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while not _lock_files(tmp_path) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)  # the output is reserved just before the simulation starts
        assert proc.poll() is None and _lock_files(tmp_path), proc.stderr.read() if proc.stderr else ""
        while _cpu_seconds(proc.pid) < startup + 1.5 and time.monotonic() < deadline:
            time.sleep(0.05)  # well inside the kernel: 1.5 s of CPU beyond what a short run needs in all
        assert proc.poll() is None and time.monotonic() < deadline
        sent = time.monotonic()
        proc.send_signal(sig)
        proc.wait(timeout=10)
        latency = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
    stderr = proc.stderr.read() if proc.stderr else ""
    expected = 130 if sig == signal.SIGINT else 143
    assert proc.returncode == expected, stderr
    assert latency < 1.0, f"stopped {latency:.3f} s after the signal"
    assert stderr.strip().splitlines()[-1] in ("wallslide: interrupted", "wallslide: terminated (SIGTERM)"), stderr
    assert "Traceback" not in stderr
    assert not out.exists() and _lock_files(tmp_path) == []
    if not plugin:  # a responsive kernel answers in a few milliseconds, well before the grace period
        assert latency < GRACE_SECONDS, latency


def test_the_wall_clock_budget_stops_a_long_run_with_its_status() -> None:
    """engine.max_wall_seconds: a 2*10^4-s run (digital mode) stops after about the budget, with status
    wall_time_exceeded at the simulated time it reached (between 0 and the duration), earlier samples kept."""
    base = config.load("sine")
    scenario = replace(base, duration=2e4, engine=replace(base.engine, mode=Mode.DIGITAL, output_interval=100.0,
                                                           max_wall_seconds=0.5))
    ws.simulate(replace(scenario, duration=0.1, engine=replace(scenario.engine, output_interval=0.1)))  # warm
    start = time.perf_counter()
    r = ws.simulate(scenario)
    elapsed = time.perf_counter() - start
    assert r.status.status is ws.Status.WALL_TIME_EXCEEDED
    assert 0.5 <= elapsed < 0.5 + GRACE_SECONDS
    assert 0.0 < r.status.time < 2e4 and r.status.end_time == r.status.time
    kept = np.isfinite(r.y)
    assert kept[0] and not kept[-1] and np.all(r.t[kept] <= r.status.time)


def test_request_stop_from_another_thread_ends_runs_as_interrupted() -> None:
    base = config.load("sine")
    scenario = replace(base, duration=1e6, engine=replace(base.engine, output_interval=100.0))
    ws.simulate(replace(scenario, duration=0.1, engine=replace(scenario.engine, output_interval=0.1)))  # warm
    timer = threading.Timer(0.3, ws.engine.request_stop)
    timer.start()
    start = time.perf_counter()
    r = ws.simulate(scenario)
    elapsed = time.perf_counter() - start
    timer.join()
    assert r.status.status is ws.Status.INTERRUPTED
    assert 0.3 <= elapsed < 0.6, elapsed
    assert 0.0 < r.status.time < 1e6


def test_max_wall_seconds_is_validated() -> None:
    for bad in (0.0, -1.0, float("nan"), float("inf"), 1e8):
        with pytest.raises(ws.ParameterError, match="max_wall_seconds"):
            ws.EngineSettings(max_wall_seconds=bad)
    assert ws.EngineSettings().max_wall_seconds == 86400.0


def test_a_plugin_that_loops_past_the_budget_is_reported_in_one_line(tmp_path: Path) -> None:
    """The looping plug-in with max_wall_seconds = 1: the run cannot stop (its law never returns), so the
    command says so in one line and ends (exit 1) within the budget plus GRACE_SECONDS, nothing left behind."""
    scenario, _ = _warm(tmp_path, "digital", True)
    text = scenario.read_text().replace("[engine]\n", "[engine]\nmax_wall_seconds = 1.0\n")
    scenario.write_text(text)
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "wallslide", "run", str(scenario), "--out", str(tmp_path / "o"),
                           "--no-figures"], capture_output=True, text=True, timeout=120)
    elapsed = time.monotonic() - start
    assert done.returncode == 1, done.stderr
    line = done.stderr.strip().splitlines()[-1]
    assert line.startswith("wallslide: error: controller ") and "hang.py:HangPD" in line
    assert "engine.max_wall_seconds = 1 s" in line and "loops inside one call" in line
    assert elapsed < 30  # the interpreter's start and the kernel's load from the cache, then 1 + 0.5 s
    assert not (tmp_path / "o").exists() and _lock_files(tmp_path) == []



def test_kernel_calls_reuse_the_pooled_worker_threads_and_a_stuck_one_is_replaced() -> None:
    """run_supervised hands its calls to worker threads kept from call to call (not the caller's, not a
    new one per call); a worker stuck in a call past the budget is never handed another call."""
    from wallslide.engine.stop import KernelStuck, new_flag, run_supervised, stuck_kernels

    def where(out: list[int]) -> None:
        out.append(threading.get_ident())

    def pool_threads() -> set[int]:
        return {t.ident for t in threading.enumerate() if t.name == "wallslide-kernel" and t.ident is not None}

    seen: list[int] = []
    run_supervised([[lambda: where(seen)]], 1, new_flag(), 10.0, "probe")  # at least one pooled worker now
    pool = pool_threads()
    for _ in range(5):  # (earlier tests in this process may have left more than one idle)
        run_supervised([[lambda: where(seen)]], 1, new_flag(), 10.0, "probe")
    assert pool_threads() == pool and set(seen) <= pool and threading.get_ident() not in seen
    release = threading.Event()
    stuck: list[int] = []
    with pytest.raises(KernelStuck, match="stuck probe: the run did not stop"):
        run_supervised([[lambda: (where(stuck), release.wait(30.0))]], 1, new_flag(), 0.05, "stuck probe")
    assert "stuck probe" in stuck_kernels()
    after: list[int] = []
    run_supervised([[lambda: where(after)], [lambda: where(after), lambda: where(after)]], 2, new_flag(), 10.0,
                   "probe")
    release.set()
    assert stuck and stuck[0] not in after and len(after) == 3
    for _ in range(1000):  # the stuck call returns at last: it is no longer named (a command run later in
        if "stuck probe" not in stuck_kernels():  # this process must not take itself for one with a kernel
            break  # left running, and end itself)
        time.sleep(0.01)
    assert "stuck probe" not in stuck_kernels()


LOCK_PROBE = '''
import functools, sys, time
import numpy as np
from numba import njit
from wallslide.engine.kernels import _first_call


@njit(cache=True)
def kernel(x, start, stop):
    s = 0.0
    for i in range(start, stop):
        s += np.sin(x[i]) * np.cos(x[i]) ** 2 + np.exp(-x[i] * x[i]) / (1.0 + x[i] * x[i])
    x[0] = s


if __name__ == "__main__":
    x = np.linspace(0.0, 1.0, 100)
    time.sleep(max(0.0, float(sys.argv[1]) - time.time()))  # all processes at the same moment, imports done
    call = functools.partial(kernel, x, 0, 100)
    _first_call(kernel, call) if sys.argv[2] == "locked" else call()
    print(sum(kernel.stats.cache_misses.values()), sum(kernel.stats.cache_hits.values()))
'''


@pytest.mark.skipif(not ws._jit.HAVE_NUMBA, reason="numba's cache")
def test_processes_needing_the_same_new_kernel_compile_it_once(tmp_path: Path) -> None:
    """Three processes start a kernel numba has never compiled at the same moment: one compiles it under
    the lock file beside its module, the two others wait and load it from numba's cache."""
    (tmp_path / "probe.py").write_text(LOCK_PROBE)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path]))
    start = str(time.time() + 8.0)  # after every process's imports, even on a loaded machine
    procs = [subprocess.Popen([sys.executable, str(tmp_path / "probe.py"), start, "locked"], cwd=tmp_path, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(3)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err for _, err in outs]
    counts = sorted(tuple(int(v) for v in out.split()) for out, _ in outs)
    assert counts == [(0, 1), (0, 1), (1, 0)]  # (compiled, loaded from the cache) per process
    assert (tmp_path / ".probe.kernel.lock").exists()
