"""How fast is the wallslide engine, compared with what a scipy or python-control user would write?

One problem for every competitor: the built-in ``piecewise`` scenario (simulation 2 of the paper),
40 s, continuous mode, from the scenario's own drawn initial state ``s.draw_initial_state()``.
In one process the script times

1. scipy ``solve_ivp`` RK45 with a plain-Python right-hand side (the engine's own closed loop,
   uncompiled: ``reference_solution(..., compiled=False)``);
2. scipy LSODA, same right-hand side;
3. python-control ``nlsys`` + ``input_output_response`` (default solver RK45) on the same closed
   loop, the segment in force looked up at every call (it integrates across the discontinuities);
4. the engine, one run: ``ws.simulate(s, z0)``, with the default thread count (the baseline of
   every ratio) and with 1 thread;
5. the engine, a batch of 256 drawn initial states: ``ws.simulate(s, Z0)``, time per run, with 1
   thread, 2 threads and the default thread count;

and, as separate processes, the CLI end to end (``wallslide run piecewise --out TMP --force``) and
``python -c "import wallslide"`` (with ``import numba`` and a bare interpreter for comparison).

Accuracy is measured against a tight reference, scipy LSODA at rtol 1e-11, atol 1e-13 with the
compiled right-hand side. The scipy and python-control tolerances are not guessed: each competitor
walks down a ladder of tolerances (``TOLERANCE_LADDER``, atol = rtol * ``ATOL_PER_RTOL``) and is
timed at the loosest one whose height error is at most ``ERROR_TARGET`` = 1e-4 m. If none reaches
it (or an attempt takes longer than ``TRIAL_BUDGET_S``), the most accurate attempt is timed and
flagged in the notes.

Timing: every competitor is prepared and warmed up first (the tolerance search doubles as warm-up),
then timed in interleaved rounds (one call of each competitor per round), so that slow drifts of a
shared, noisy machine hit all competitors alike. The table shows the median wall-clock time and the
fastest repeat; ratios are medians over the engine's one-run median. Nothing is asserted: this is a
measurement, not a test.

Run it from the repository root (needs the ``bench`` extra: numba and python-control)::

    python benchmarks/engine_speed.py              # full run, about 4 minutes
    python benchmarks/engine_speed.py --quick      # fewer repeats, to check that it works
    python benchmarks/engine_speed.py --markdown   # print the results as Markdown

Progress goes to stderr, the results to stdout.
"""

from __future__ import annotations

import argparse
import gc
import os
import platform
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import wallslide as ws
from wallslide import _jit
from wallslide.engine.closed_loop import interval_at, tables_of
from wallslide.engine.inputs import pack
from wallslide.engine.kernels import Parts, python_kernels
from wallslide.engine.reference import reference_solution
from wallslide.layout import Y

SCENARIO = "piecewise"
BATCH_SIZE = 256
BATCH_SEED = 0
ERROR_TARGET = 1e-4  # m, max |y - y_ref| a competitor's tolerances must reach
TOLERANCE_LADDER = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 1e-8)
ATOL_PER_RTOL = 1e-2
TRIAL_BUDGET_S = 120.0  # an attempt slower than this ends the tolerance search
REFERENCE = {"method": "LSODA", "rtol": 1e-11, "atol": 1e-13}

Integrator = Callable[[float, float], tuple[NDArray[np.float64], int]]  # (rtol, atol) -> (y samples, RHS evals)


# --- data ---------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Problem:
    """The shared problem: scenario, initial state, output times and the tight reference."""

    scenario: ws.Scenario
    z0: NDArray[np.float64]
    t: NDArray[np.float64]
    y_ref: NDArray[np.float64]
    reference_seconds: float
    reference_rhs: int


@dataclass(frozen=True)
class Repeats:
    """How many timed repeats each kind of competitor gets."""

    slow: int  # scipy and python-control
    engine: int  # every engine competitor
    process: int  # CLI and interpreter start-up
    batch_references: int  # runs of the batch checked against their own tight reference


@dataclass(frozen=True)
class Measured:
    """What a competitor's output says about it (computed outside the timed call)."""

    n_rhs: float | None = None  # right-hand-side evaluations per run
    error: float | None = None  # max |y - y_ref| over the output samples, m
    note: str = ""


@dataclass
class Competitor:
    """A prepared, warmed-up competitor: ``run()`` is the timed call, ``measure`` reads its output."""

    name: str
    settings: str
    repeats: int
    run: Callable[[], Any]
    measure: Callable[[Any], Measured] = lambda _: Measured()
    runs_per_call: int = 1  # a batch: the table shows time per run
    note: str = ""


@dataclass
class Row:
    """One line of the results table."""

    name: str
    settings: str
    seconds: float  # median wall time per run
    fastest: float  # fastest repeat, per run
    repeats: int
    n_rhs: float | None = None
    error: float | None = None
    note: str = ""
    ratio: float | None = None  # seconds / engine one-run seconds, filled in at the end

    @property
    def seconds_per_rhs(self) -> float | None:
        return self.seconds / self.n_rhs if self.n_rhs else None


@dataclass(frozen=True)
class Attempt:
    """One integration at given tolerances, made by the tolerance search."""

    rtol: float
    atol: float
    seconds: float
    n_rhs: int
    error: float


# --- helpers ------------------------------------------------------------------------------------------------------

def progress(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def height_error(y: NDArray[np.float64], y_ref: NDArray[np.float64]) -> float:
    """max |y - y_ref| in m; infinite if the competitor failed to produce every sample."""
    if y.shape != y_ref.shape or not np.all(np.isfinite(y)):
        return float("inf")
    return float(np.max(np.abs(y - y_ref)))


def format_seconds(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    if seconds >= 1.0:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.3g} ms"
    return f"{seconds * 1e6:.3g} us"


def build_problem() -> Problem:
    scenario = ws.load_scenario(SCENARIO)
    z0 = scenario.draw_initial_state()
    start = time.perf_counter()
    ref = reference_solution(scenario, z0, **REFERENCE)
    seconds = time.perf_counter() - start
    return Problem(scenario, z0, scenario.output_times(), ref.states[:, Y], seconds, ref.n_rhs)


def numba_threads() -> int:
    """The engine's default thread count (batches run as chunks on threads of GIL-free kernels)."""
    return _jit.threads()


# --- tolerance search, shared by the scipy and python-control competitors -----------------------------------------

def search_tolerances(integrate: Integrator, y_ref: NDArray[np.float64]) -> tuple[Attempt, bool, list[Attempt]]:
    """Walk down ``TOLERANCE_LADDER`` until ``integrate`` meets ``ERROR_TARGET``.

    Returns the attempt to time, whether it met the target, and every attempt made.
    """
    attempts = []
    for rtol in TOLERANCE_LADDER:
        atol = rtol * ATOL_PER_RTOL
        start = time.perf_counter()
        y, n_rhs = integrate(rtol, atol)
        attempt = Attempt(rtol, atol, time.perf_counter() - start, n_rhs, height_error(y, y_ref))
        attempts.append(attempt)
        if attempt.error <= ERROR_TARGET:
            return attempt, True, attempts
        if attempt.seconds > TRIAL_BUDGET_S:
            break
    return min(attempts, key=lambda a: a.error), False, attempts


def tolerance_competitor(name: str, integrate: Integrator, problem: Problem, repeats: int) -> Competitor:
    """A competitor timed at the loosest tolerances of the ladder that meet the accuracy target."""
    chosen, met, attempts = search_tolerances(integrate, problem.y_ref)
    tried = ", ".join(f"{a.rtol:.0e}: {a.error:.1e} m" for a in attempts)
    note = f"tolerance search (rtol: error) {tried}"
    if not met:
        note = f"TARGET {ERROR_TARGET:g} m NOT REACHED; {note}"

    def measure(out: tuple[NDArray[np.float64], int]) -> Measured:
        y, n_rhs = out
        return Measured(n_rhs, height_error(y, problem.y_ref))

    return Competitor(name, f"rtol {chosen.rtol:.0e}, atol {chosen.atol:.0e}", repeats,
                      lambda: integrate(chosen.rtol, chosen.atol), measure, note=note)


# --- the competitors ----------------------------------------------------------------------------------------------

def scipy_competitor(method: str, problem: Problem, repeats: int) -> Competitor:
    """scipy ``solve_ivp`` with the plain-Python right-hand side, interval by interval between breakpoints."""

    def integrate(rtol: float, atol: float) -> tuple[NDArray[np.float64], int]:
        sol = reference_solution(problem.scenario, problem.z0, method=method, rtol=rtol, atol=atol, compiled=False)
        return sol.states[:, Y], sol.n_rhs

    return tolerance_competitor(f"scipy solve_ivp {method}, Python RHS", integrate, problem, repeats)


def python_control_competitor(problem: Problem, repeats: int) -> Competitor:
    """python-control ``nlsys`` / ``input_output_response`` (RK45) on the same closed loop, in one sweep."""
    import control

    s = problem.scenario
    n = s.layout.size
    rhs = python_kernels(Parts.of(s)).rhs  # the engine's closed loop as plain Python
    batch = pack([s], problem.z0.reshape(1, n), compiled=False)
    tables = tables_of(batch, 0)
    calls = [0]

    def updfcn(t: float, x: NDArray[np.float64], u: NDArray[np.float64], params: dict[str, Any]) -> NDArray[np.float64]:
        calls[0] += 1
        iv = interval_at(tables, t)
        return rhs(batch, 0, t, x, iv.row, float(iv.mu0_plant), float(iv.mu0_model))

    system = control.nlsys(updfcn, None, states=n, inputs=0, outputs=n, name="wallslide")

    def integrate(rtol: float, atol: float) -> tuple[NDArray[np.float64], int]:
        calls[0] = 0
        response = control.input_output_response(system, problem.t, 0, problem.z0, solve_ivp_method="RK45",
                                                 solve_ivp_kwargs={"rtol": rtol, "atol": atol})
        return np.asarray(response.states)[Y], calls[0]

    competitor = tolerance_competitor("python-control input_output_response RK45", integrate, problem, repeats)
    competitor.note += "; RHS evals counted inside updfcn"
    return competitor


def engine_single_competitors(problem: Problem, repeats: int) -> list[Competitor]:
    """``ws.simulate(s, z0)`` with the default thread count (the baseline of every ratio) and with 1 thread.

    One run still goes through the parallel batch kernel, so the idle worker threads of the thread pool
    may compete with it for the CPU: hence the 1-thread row.
    """
    s, z0 = problem.scenario, problem.z0
    default = numba_threads()
    start = time.perf_counter()
    ws.simulate(s, z0)  # warm-up: loads the numba cache (compiles on a fresh install)
    first = time.perf_counter() - start
    eng = s.engine
    competitors = []
    for threads in sorted({default, 1}, reverse=True):
        kernel: list[float] = []

        def run(threads: int = threads, kernel: list[float] = kernel) -> ws.SimulationResult:
            _jit.set_threads(threads)
            result = ws.simulate(s, z0)
            kernel.append(result.compute_seconds)
            return result

        def measure(result: ws.SimulationResult, kernel: list[float] = kernel) -> Measured:
            return Measured(float(result.solver_stats(0)["rhs_evaluations"]), height_error(result.y, problem.y_ref),
                            f"kernel alone {format_seconds(statistics.median(kernel))} (median)")

        label = f"{threads} thread{'s' if threads > 1 else ''}{' (default)' if threads == default else ''}"
        note = f"first call in this process {format_seconds(first)} (kernel cache load; numba already imported)" if threads == default else ""
        competitors.append(Competitor(f"wallslide engine, one run, {label}",
                                      f"Radau IIA, rtol {eng.rtol:.0e}, atol {eng.atol:.0e}", repeats, run, measure,
                                      note=note))
    _jit.set_threads(default)
    return competitors


def engine_batch_competitors(problem: Problem, repeats: int, n_references: int) -> list[Competitor]:
    """``ws.simulate(s, Z0)`` for ``BATCH_SIZE`` drawn initial states, with 1 thread, 2 threads, the default count."""
    s = problem.scenario
    z0 = s.initial.draw(s.reference0(), np.random.default_rng(BATCH_SEED), s.controller, size=BATCH_SIZE)
    # accuracy: the first few runs of the batch against their own tight references
    y_refs = [reference_solution(s, z, **REFERENCE).states[:, Y] for z in z0[:n_references]]
    default = numba_threads()

    def measure(result: ws.SimulationResult) -> Measured:
        error = max(height_error(result.y[:, i], y_ref) for i, y_ref in enumerate(y_refs))
        completed = sum(st.message == "completed" for st in result.run_status)
        return Measured(float(result.stats["rhs_evaluations"].mean()), error,
                        f"{completed}/{BATCH_SIZE} runs completed; error over runs 0-{n_references - 1} "
                        "vs their own references; RHS evals: mean per run")

    competitors = []
    for threads in sorted({1, 2, default}):
        def run(threads: int = threads) -> ws.SimulationResult:
            _jit.set_threads(threads)
            return ws.simulate(s, z0)

        run()  # warm-up (thread pool start-up)
        label = f"{threads} thread{'s' if threads > 1 else ''}{' (default)' if threads == default else ''}"
        competitors.append(Competitor(f"wallslide engine, batch of {BATCH_SIZE}, {label}", "as one run", repeats,
                                      run, measure, runs_per_call=BATCH_SIZE))
    _jit.set_threads(default)
    return competitors


# --- a baseline: the engine of another commit, timed in the same rounds -----------------------------------------

def load_baseline(src: Path) -> Any:
    """Import another commit's ``src/wallslide`` as the package ``wallslide_baseline``.

    The tree is copied once to ``~/.cache/wallslide/baseline-<digest>/`` (so numba caches its kernels
    there between benchmark runs), and its absolute references to its own package (the built-in
    scenario files, the built-in parts' specs such as ``"wallslide.friction.magic_formula:MagicFormula"``,
    the generated kernel modules' imports) are pointed at the copy.
    """
    import hashlib
    import importlib
    import re

    files = sorted(p for p in src.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in files)).hexdigest()[:16]
    root = Path.home() / ".cache" / "wallslide" / f"baseline2-{digest}"
    pkg = root / "wallslide_baseline"
    if not pkg.exists():
        shutil.copytree(src, pkg, ignore=shutil.ignore_patterns("__pycache__"))
        for path in pkg.rglob("*.py"):
            text = path.read_text()
            new = re.sub(r"\bwallslide\.(?=[a-z_])", "wallslide_baseline.", text)
            new = re.sub(r"\b(from|import) wallslide\b(?![_.])", r"\1 wallslide_baseline", new)
            if new != text:
                path.write_text(new)
    sys.path.insert(0, str(root))
    return importlib.import_module("wallslide_baseline")


def _draw(ws_: Any, s: Any, size: int) -> NDArray[np.float64]:
    rng = np.random.default_rng(BATCH_SEED)
    try:
        return s.initial.draw(s.reference0(), rng, s.controller, size=size)  # type: ignore[no-any-return]
    except TypeError:  # before the open core: no controller argument
        return s.initial.draw(s.reference0(), rng, size=size)  # type: ignore[no-any-return]


def _rhs_count(result: Any) -> float:
    if hasattr(result, "stats"):
        return float(np.mean(result.stats["rhs_evaluations"]))
    return float(np.mean(result.counters[:, 2]))  # before the open core: column 2 of the counters


def baseline_competitors(base: Any, problem: Problem, repeats: int) -> tuple[list[Competitor], list[Competitor]]:
    """(baseline, current) engine competitors on the same problem: one run with the default thread count
    and with 1 thread, and the batch of BATCH_SIZE with the default count, both packages alike."""
    pairs: tuple[list[Competitor], list[Competitor]] = ([], [])
    default = numba_threads()
    for k, (pkg, label) in enumerate(((base, "baseline"), (ws, "current"))):
        s = pkg.load_scenario(SCENARIO)
        z0 = problem.z0[: s.draw_initial_state().shape[0]]
        z_batch = _draw(pkg, s, BATCH_SIZE)
        pkg.simulate(s, z0)
        pkg.simulate(s, z_batch)

        def one(threads: int, pkg: Any = pkg, s: Any = s, z0: Any = z0) -> Any:
            pkg._jit.set_threads(threads)
            out = pkg.simulate(s, z0)
            pkg._jit.set_threads(default)
            return out

        def measure(result: Any) -> Measured:
            return Measured(_rhs_count(result), height_error(np.asarray(result.y), problem.y_ref))

        pairs[k].append(Competitor(f"{label} engine, one run, {default} threads", pkg.__version__, repeats,
                                   lambda one=one: one(default), measure))
        pairs[k].append(Competitor(f"{label} engine, one run, 1 thread", pkg.__version__, repeats,
                                   lambda one=one: one(1), measure))
        pairs[k].append(Competitor(f"{label} engine, batch of {BATCH_SIZE}, {default} threads", pkg.__version__,
                                   repeats, lambda pkg=pkg, s=s, z=z_batch: pkg.simulate(s, z),
                                   lambda r: Measured(_rhs_count(r)), runs_per_call=BATCH_SIZE))
    return pairs


def process_competitors(out_dir: str, repeats: int) -> list[Competitor]:
    """Start-up as a user sees it: separate processes, timed end to end."""
    cli = Path(sys.executable).parent / "wallslide"
    cli_cmd = str(cli) if cli.exists() else (shutil.which("wallslide") or "wallslide")
    commands = [
        ("CLI: wallslide run piecewise", [cli_cmd, "run", SCENARIO, "--out", out_dir, "--force"],
         f"end to end (load, simulate, write CSV, JSON and figures); {cli_cmd}"),
        ("process: python -c 'import wallslide'", [sys.executable, "-c", "import wallslide"], ""),
        ("process: python -c 'import numba'", [sys.executable, "-c", "import numba"],
         "the largest import inside wallslide, for comparison"),
        ("process: python -c 'pass'", [sys.executable, "-c", "pass"], "bare interpreter, for comparison"),
    ]
    competitors = []
    for name, cmd, note in commands:
        def run(cmd: list[str] = cmd) -> None:
            subprocess.run(cmd, check=True, capture_output=True)

        run()  # warm-up (and a check that the command works)
        shown = shlex.join([Path(cmd[0]).name, *cmd[1:]]).replace(out_dir, "TMP")
        competitors.append(Competitor(name, shown, repeats, run, note=note))
    return competitors


# --- timing -------------------------------------------------------------------------------------------------------

def time_interleaved(competitors: list[Competitor]) -> list[Row]:
    """Time every competitor in rounds, one call of each per round, and summarize each as a Row."""
    times: list[list[float]] = [[] for _ in competitors]
    outputs: list[Any] = [None] * len(competitors)
    rounds = max(c.repeats for c in competitors)
    for r in range(rounds):
        progress(f"round {r + 1}/{rounds}")
        for i, competitor in enumerate(competitors):
            if r >= competitor.repeats:
                continue
            gc.collect()
            start = time.perf_counter()
            outputs[i] = competitor.run()
            times[i].append(time.perf_counter() - start)
    rows = []
    for competitor, samples, output in zip(competitors, times, outputs):
        measured = competitor.measure(output)
        n = competitor.runs_per_call
        notes = [competitor.note, measured.note]
        if n > 1:
            notes.insert(0, f"time per run; whole batch {format_seconds(statistics.median(samples))} (median)")
        rows.append(Row(competitor.name, competitor.settings, statistics.median(samples) / n, min(samples) / n,
                        len(samples), measured.n_rhs, measured.error, "; ".join(x for x in notes if x)))
    return rows


# --- machine description and output -------------------------------------------------------------------------------

def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def threading_layer() -> str:
    import numba

    try:
        return str(numba.threading_layer())
    except ValueError:  # no parallel kernel has run yet
        return "(not started)"


def source_revision() -> str:
    """The git commit of the wallslide sources, and whether they differ from it ("unknown" outside git)."""
    src = Path(ws.__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=src, capture_output=True, text=True,
                                check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=src, capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return f"{commit}{' with uncommitted changes' if dirty else ''}"


def machine_description() -> list[tuple[str, str]]:
    import control
    import numba
    import scipy

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count() or 0
    return [
        ("CPU", cpu_model()),
        ("cores", f"{os.cpu_count()} logical, {usable} usable by this process"),
        ("engine threads", f"{_jit.threads()} by default (Python threads running GIL-free kernels)"),
        ("OS", platform.platform()),
        ("python", platform.python_version()),
        ("numpy", np.__version__),
        ("scipy", scipy.__version__),
        ("numba", numba.__version__),
        ("control", control.__version__),
        ("wallslide", f"{ws.__version__}, commit {source_revision()}"),
    ]


HEADER = ["competitor", "settings", "median time", "vs engine", "fastest", "RHS evals", "time / RHS evals",
          "max abs(y - y_ref) (m)", "repeats"]


def format_row(row: Row) -> list[str]:
    ratio = "-" if row.ratio is None else (f"{row.ratio:.0f}x" if row.ratio >= 10 else f"{row.ratio:.2f}x")
    return [
        row.name, row.settings, format_seconds(row.seconds), ratio, format_seconds(row.fastest),
        "-" if row.n_rhs is None else f"{row.n_rhs:.0f}",
        format_seconds(row.seconds_per_rhs),
        "-" if row.error is None else f"{row.error:.1e}",
        str(row.repeats),
    ]


def render(rows: list[Row], problem: Problem, markdown: bool, quick: bool) -> str:
    s = problem.scenario
    context = [
        ("date", datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")),
        ("problem", f"scenario '{s.name}', {s.duration:g} s, {s.engine.mode.value} mode, "
                    f"{problem.t.size} output samples, z0 = {np.array2string(problem.z0, precision=4)}"),
        ("reference", f"solve_ivp {REFERENCE['method']} rtol {REFERENCE['rtol']:g} atol {REFERENCE['atol']:g}, "
                      f"compiled RHS: {format_seconds(problem.reference_seconds)}, {problem.reference_rhs} RHS evals"),
        ("accuracy target", f"max |y - y_ref| <= {ERROR_TARGET:g} m for the scipy and python-control tolerances"),
        ("timing", "wall clock, competitors interleaved in rounds; median and fastest repeat; "
                   "vs engine = median / engine one-run median"),
    ]
    if quick:
        context.append(("mode", "--quick: few repeats, indicative only"))
    context += machine_description()
    table = [format_row(r) for r in rows]
    notes = [(r.name, r.note) for r in rows if r.note]
    lines = []
    if markdown:
        lines += [f"- **{k}**: {v}" for k, v in context]
        lines += ["", "| " + " | ".join(HEADER) + " |", "|" + "|".join("---" for _ in HEADER) + "|"]
        lines += ["| " + " | ".join(cells) + " |" for cells in table]
        lines += ["", "Notes:", ""] + [f"- *{name}*: {note}" for name, note in notes]
    else:
        width = max(len(k) for k, _ in context)
        lines += [f"{k:<{width}}  {v}" for k, v in context]
        widths = [max(len(c) for c in col) for col in zip(HEADER, *table)]

        def fmt(cells: list[str]) -> str:
            return "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()

        lines += ["", fmt(HEADER), fmt(["-" * w for w in widths])] + [fmt(cells) for cells in table]
        lines += ["", "notes:"] + [f"  {name}: {note}" for name, note in notes]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few repeats, to check that the script works")
    parser.add_argument("--markdown", action="store_true", help="print the results as Markdown")
    parser.add_argument("--baseline", type=Path, metavar="SRC",
                        help="another commit's src/wallslide directory: time its engine against this one, in the "
                             "same rounds, and print before/after ratios (e.g. from `git worktree add /tmp/base "
                             "COMMIT`, then --baseline /tmp/base/src/wallslide)")
    parser.add_argument("--engine-only", action="store_true",
                        help="only the engine rows (and the baseline's): no scipy, python-control or processes")
    args = parser.parse_args(argv)
    if args.quick:
        repeats = Repeats(slow=1, engine=3, process=1, batch_references=2)
    else:
        repeats = Repeats(slow=5, engine=20, process=3, batch_references=8)

    # the explicit RK trial steps of this stiff loop overflow before being rejected: silence numpy about it
    with np.errstate(all="ignore"), tempfile.TemporaryDirectory(prefix="wallslide-bench-") as out_dir:
        progress("tight reference")
        problem = build_problem()
        progress("preparing the engine (warm-up, batch references)")
        engine, *engine_1 = engine_single_competitors(problem, repeats.engine)
        batch = engine_batch_competitors(problem, repeats.engine, repeats.batch_references)
        others: list[Competitor] = []
        if not args.engine_only:
            progress("preparing scipy RK45 (tolerance search)")
            others.append(scipy_competitor("RK45", problem, repeats.slow))
            progress("preparing scipy LSODA (tolerance search)")
            others.append(scipy_competitor("LSODA", problem, repeats.slow))
            progress("preparing python-control (tolerance search)")
            others.append(python_control_competitor(problem, repeats.slow))
        pairs: tuple[list[Competitor], list[Competitor]] = ([], [])
        if args.baseline is not None:
            progress(f"preparing the baseline engine from {args.baseline} (compiles it once)")
            pairs = baseline_competitors(load_baseline(args.baseline), problem, repeats.engine)
        processes = [] if args.engine_only else process_competitors(out_dir, repeats.process)
        competitors = [*others, engine, *engine_1, *batch, *pairs[0], *pairs[1], *processes]
        rows = time_interleaved(competitors)

    engine_seconds = rows[competitors.index(engine)].seconds
    for row in rows:
        row.ratio = row.seconds / engine_seconds
    print(render(rows, problem, args.markdown, args.quick))
    if args.baseline is not None:
        print(render_comparison(rows, competitors, pairs, args.markdown))
    return 0


def render_comparison(rows: list[Row], competitors: list[Competitor],
                      pairs: tuple[list[Competitor], list[Competitor]], markdown: bool) -> str:
    """Before/after: each current engine row over the same baseline row, medians of the same rounds."""
    by_name = {c.name: rows[i] for i, c in enumerate(competitors)}
    lines = ["", "Before/after (same process, same rounds; medians):", ""]
    if markdown:
        lines += ["| case | baseline | current | current / baseline |", "|---|---|---|---|"]
    for old, new in zip(*pairs):
        a, b = by_name[old.name], by_name[new.name]
        case = old.name.removeprefix("baseline engine, ")
        cells = [case, format_seconds(a.seconds), format_seconds(b.seconds), f"{b.seconds / a.seconds:.3f}"]
        lines.append("| " + " | ".join(cells) + " |" if markdown else "  ".join(cells))
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
