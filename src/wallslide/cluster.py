"""Monte Carlo beyond one machine: the batches of a study run on a Dask cluster.

``wallslide montecarlo ... --scheduler tcp://host:8786`` uses a running ``dask.distributed``
scheduler and its workers; ``--cluster local:N`` starts a ``LocalCluster`` of N worker processes on
this machine for the study and closes it at the end (the extra ``dask``). The runs are the same
(:func:`wallslide.montecarlo.simulate_chunk` on the same validated scenarios, only in another
process), so the files are byte for byte those of the local run. See docs/cluster.md.

Before any batch is submitted, :meth:`DaskChunks.prepare` checks every worker (the same wallslide,
Python, numpy and numba; each plug-in file at the same path with the same contents) and warms the
kernel cache: one worker per host at a time simulates the study's first run, compiling its kernels
or loading them from the cache, then the other workers load them, together. numba's on-disk cache
is not safe under concurrent writes; this way no two workers compile the same kernel at once. The
batches then go only to the workers so prepared.

Nothing here prints; dask is imported only when a cluster is used.
"""

from __future__ import annotations

import hashlib
import logging
import os
import pickle
import re
import sys
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .config import ConfigError
from .montecarlo import ChunkResult, simulate_chunk
from .scenario import Scenario

CONNECT_TIMEOUT = 10  #: s, default of --scheduler-timeout: the scheduler must answer (and have a worker) by then
MAX_LOCAL_PER_CORE = 4  #: --cluster local:N takes at most this many worker processes per core
WINDOW_PER_THREAD = 4  #: batches in flight per worker thread (enough to keep workers busy, few held at once)
AHEAD_PER_WINDOW = 4  #: batches submitted at most this many windows past the first batch not yet back
_LOCAL = re.compile(r"local:(.*)", re.S)
_DIGITS = re.compile(r"[0-9]+")


class ClusterError(ConfigError):
    """A cluster that cannot be used as asked (one line; the CLI exits with status 2)."""


@dataclass(frozen=True)
class ClusterOptions:
    """Where the study's batches run: a running scheduler, or N local worker processes."""

    scheduler: str | None = None
    local_workers: int | None = None
    threads: int | None = None  #: engine threads per batch on a worker (None: the worker's default)
    timeout: float = CONNECT_TIMEOUT


def parse_local(text: str) -> int:
    """``local:N`` -> N (a positive integer, at most MAX_LOCAL_PER_CORE per core)."""
    m = _LOCAL.fullmatch(text)
    if m is None:
        raise ClusterError(f"--cluster = {text!r}: expected local:N (N worker processes on this machine); for "
                           "several machines start a dask scheduler and give --scheduler ADDRESS")
    if not _DIGITS.fullmatch(m.group(1)) or int(m.group(1)) == 0:
        raise ClusterError(f"--cluster = {text!r}: N in local:N must be a positive integer")
    n = int(m.group(1))
    cores = os.cpu_count() or 1
    if n > MAX_LOCAL_PER_CORE * cores:
        raise ClusterError(f"--cluster = {text!r}: this machine has {cores} cores; local:N takes at most "
                           f"{MAX_LOCAL_PER_CORE * cores} worker processes")
    return n


def cluster_options(scheduler: str | None, cluster: str | None, workers: int | None = None,
                    timeout: int | None = None, replay: int | None = None) -> ClusterOptions | None:
    """The cluster the command line asks for (None: run here), or one line saying what is wrong.

    ``workers`` (``--workers``) is the number of engine threads per worker process with ``--cluster``
    (default: the cores shared out among the N workers); with ``--scheduler`` the workers keep their
    own setting and ``--workers`` is refused."""
    if scheduler is not None and cluster is not None:
        raise ClusterError("--scheduler and --cluster cannot be used together: --scheduler uses a running Dask "
                           "cluster, --cluster local:N starts one")
    if scheduler is not None and workers is not None:
        raise ClusterError("--scheduler and --workers cannot be used together: the cluster's workers use their own "
                           "cores (set NUMBA_NUM_THREADS where they start)")
    if scheduler is None and cluster is None:
        if timeout is not None:
            raise ClusterError("--scheduler-timeout applies only with --scheduler or --cluster")
        return None
    if replay is not None:
        raise ClusterError("--replay runs one run, here: it takes no --scheduler or --cluster")
    wait = CONNECT_TIMEOUT if timeout is None else timeout
    if scheduler is not None:
        if not scheduler.strip():
            raise ClusterError("--scheduler = '': expected a scheduler address, e.g. tcp://host:8786")
        return ClusterOptions(scheduler=scheduler.strip(), timeout=wait)
    n = parse_local(cluster)  # type: ignore[arg-type]
    threads = workers if workers is not None else max(1, (os.cpu_count() or 1) // n)
    return ClusterOptions(local_workers=n, threads=threads, timeout=wait)


def require_distributed() -> Any:
    """The ``distributed`` module, or one line saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise ClusterError('--scheduler and --cluster need dask.distributed, which is not installed: '
                           'python -m pip install "wallslide[dask]"') from None
    return distributed


@contextmanager
def connect(options: ClusterOptions) -> Iterator["DaskChunks"]:
    """A client of the cluster ``options`` name (started here for ``local:N``), closed at the end."""
    distributed = require_distributed()
    cluster = None
    what = f"--scheduler = {options.scheduler!r}" if options.scheduler else f"--cluster = 'local:{options.local_workers}'"
    client = None
    try:
        if options.local_workers is not None:
            try:
                cluster = distributed.LocalCluster(
                    n_workers=options.local_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address=None, silence_logs=logging.ERROR)
            except Exception as err:
                raise ClusterError(f"{what}: could not start the local cluster ({type(err).__name__}: "
                                   f"{_first_line(err)})") from None
            address = cluster.scheduler_address
        else:
            address = options.scheduler
            _check_address(address, what)
        try:
            client = distributed.Client(address, timeout=options.timeout, set_as_default=False)
        except OSError:
            raise ClusterError(f"{what}: no dask scheduler answered within {options.timeout:g} s") from None
        except Exception as err:  # a malformed address: unknown scheme, missing port, ...
            raise ClusterError(f"{what}: not a scheduler address ({_first_line(err)})") from None
        try:
            client.wait_for_workers(1, timeout=options.timeout)
        except Exception:
            raise ClusterError(f"{what}: the scheduler has no workers (waited {options.timeout:g} s)") from None
        label = "a local Dask cluster" if cluster is not None else (
            f"the Dask cluster at {address}")
        yield DaskChunks(client, options.threads, label)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def _check_address(address: str, what: str) -> None:
    """Refuse a malformed address before a client is made for it (a client that fails on one hangs
    for 20 s when it is collected)."""
    from distributed.comm import parse_address, parse_host_port
    from distributed.comm.registry import get_backend

    try:
        scheme, loc = parse_address(address)
        get_backend(scheme)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(loc)
    except (ValueError, TypeError) as err:
        raise ClusterError(f"{what}: not a scheduler address ({_first_line(err)})") from None


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0][:200] if text else type(err).__name__


# --- what runs on the workers ---------------------------------------------------------------------------
_LOCK = threading.Lock()  #: one batch at a time per worker process (each batch already uses the worker's threads)


def _load_parts(specs: Sequence[str]) -> None:
    """Import the study's parts by their canonical specs (plug-in files by absolute path), so that
    the pickled scenarios find their classes under the same module names as on the client."""
    from .engine.kernels import load_part

    load_part(specs[0], "controller")
    for spec in specs[1:3]:
        load_part(spec, "friction law")
    for spec in specs[3:]:
        load_part(spec, "actuator")


def run_chunk(specs: Sequence[str], payload: bytes, threads: int | None) -> ChunkResult:
    """One batch of a study, on a worker: ``payload`` is the pickled list of its scenarios."""
    with _LOCK:
        return _run_chunk(specs, payload, threads)


def _run_chunk(specs: Sequence[str], payload: bytes, threads: int | None) -> ChunkResult:
    from ._jit import set_threads

    _load_parts(specs)
    scenarios = pickle.loads(payload)
    if threads is not None:
        set_threads(threads)  # the engine's threads for this worker's batches
    return simulate_chunk(scenarios)


def environment(files: Sequence[str] = ()) -> dict[str, Any]:
    """What must be equal on the client and every worker for the same numbers: the package, the
    interpreter, numpy, the kernel backend, and the plug-in files (digest, or None if missing)."""
    import numpy as np

    from ._jit import backend_name, package_digest
    from ._version import __version__

    digests: dict[str, str | None] = {}
    for f in files:
        try:
            digests[f] = hashlib.sha256(Path(f).read_bytes()).hexdigest()
        except OSError:
            digests[f] = None
    return {"wallslide": f"{__version__} (sources {package_digest()[:12]})", "python": sys.version.split()[0],
            "numpy": np.__version__, "backend": backend_name(), "files": digests}


def environment_problem(expected: dict[str, Any], here: dict[str, Any]) -> str | None:
    """What differs between the client's environment and a worker's (None: nothing)."""
    for key in ("wallslide", "python", "numpy", "backend"):
        if here[key] != expected[key]:
            return f"it runs {key} {here[key]}, this machine {expected[key]}: install the same on every worker"
    for f, digest in expected["files"].items():
        if here["files"].get(f) is None:
            return (f"the plug-in file {f} is not there: every worker must reach it at the same path "
                    "(docs/cluster.md)")
        if here["files"][f] != digest:
            return f"the plug-in file {f} differs from this machine's copy"
    return None


def kernel_cache_counts(scenario: Scenario) -> tuple[int, int]:
    """(loaded from numba's cache, compiled) kernel signatures of ``scenario``'s parts in this process."""
    from .engine.kernels import Parts, kernels_for

    ks = kernels_for(Parts.of(scenario))
    hits = misses = 0
    for f in (ks.run_continuous, ks.run_digital, ks.channels, getattr(ks, "run_flight", None),
              getattr(ks, "run_flight_continuous", None)):
        stats = getattr(f, "stats", None)
        if stats is not None:
            hits += sum(stats.cache_hits.values())
            misses += sum(stats.cache_misses.values())
    return hits, misses


def prepare_worker(expected: dict[str, Any], specs: Sequence[str], payload: bytes,
                   threads: int | None) -> dict[str, Any]:
    """On a worker, before the study: check its environment, then simulate the study's first run
    (compiling or loading its kernels). Returns the problem (or None), how many kernels were
    loaded and compiled, the plain-Python notices raised, and the time span it took."""
    from .engine import PythonFallbackWarning

    start = time.time()
    problem = environment_problem(expected, environment(list(expected["files"])))
    out: dict[str, Any] = {"problem": problem, "loaded": 0, "compiled": 0, "notices": [], "span": (start, start)}
    if problem is not None:
        return out
    with _LOCK:
        try:
            _load_parts(specs)
            scenarios = pickle.loads(payload)
        except Exception as err:  # a plug-in that does not import there
            out["problem"] = f"{type(err).__name__}: {_first_line(err)}"
            return out
        hits0, misses0 = kernel_cache_counts(scenarios[0])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", PythonFallbackWarning)
            _run_chunk(specs, payload, threads)
        hits1, misses1 = kernel_cache_counts(scenarios[0])
    out.update(loaded=hits1 - hits0, compiled=misses1 - misses0, span=(start, time.time()),
               notices=[str(w.message) for w in caught if issubclass(w.category, PythonFallbackWarning)])
    return out


def warm_up_plan(hosts: dict[str, str]) -> tuple[list[str], list[str]]:
    """(workers prepared one after the other: the first of each host; then the others, together)
    from ``{worker address: host}``. Workers of one host share its kernel cache: its first worker
    compiles into it alone, the others only read it."""
    first: dict[str, str] = {}
    rest = []
    for addr in sorted(hosts):
        if hosts[addr] in first:
            rest.append(addr)
        else:
            first[hosts[addr]] = addr
    return list(first.values()), rest


# --- the client side ------------------------------------------------------------------------------------
def _plugin_files(specs: Sequence[str]) -> list[str]:
    return sorted({s.rsplit(":", 1)[0] for s in specs if s.rsplit(":", 1)[0].endswith(".py")})


class DaskChunks:
    """Runs a study's batches on a Dask cluster (a ``map_chunks`` of :func:`~wallslide.montecarlo.run_montecarlo`)."""

    def __init__(self, client: Any, threads: int | None, label: str) -> None:
        self.client = client
        self.threads = threads
        self.label = label
        self.workers: list[str] = []
        self.nthreads = 0  #: task threads of the prepared workers
        self.reports: dict[str, dict[str, Any]] = {}

    def prepare(self, specs: Sequence[str], first: Scenario) -> None:
        """Check every worker and warm its kernels (see :func:`warm_up_plan`); raise
        :class:`ClusterError` naming the first worker that cannot run the study."""
        expected = environment(_plugin_files(specs))
        payload = pickle.dumps([first], protocol=pickle.HIGHEST_PROTOCOL)
        from distributed.comm import get_address_host

        nthreads = self.client.nthreads()  # {worker address: its task threads}
        hosts = {addr: get_address_host(addr) for addr in nthreads}
        one_by_one, together = warm_up_plan(hosts)

        def submit(addr: str) -> Any:
            return self.client.submit(prepare_worker, expected, tuple(specs), payload, self.threads,
                                      workers=[addr], allow_other_workers=False, pure=False)

        reports = {addr: submit(addr).result() for addr in one_by_one}
        futures = {addr: submit(addr) for addr in together}
        reports.update({addr: f.result() for addr, f in futures.items()})
        for addr in sorted(reports):
            if reports[addr]["problem"] is not None:
                raise ClusterError(f"worker {addr} cannot run this study: {reports[addr]['problem']}")
        from .engine import PythonFallbackWarning

        # every worker runs the same parts and says the same (but for addresses in numba's text): the first one's
        for notice in next((r["notices"] for r in reports.values() if r["notices"]), []):
            warnings.warn(notice, PythonFallbackWarning, stacklevel=2)
        self.reports = reports
        self.workers = sorted(reports)
        self.nthreads = sum(int(nthreads[a]) for a in self.workers)

    def __call__(self, chunks: Sequence[Sequence[Scenario]]) -> Iterator[tuple[int, ChunkResult]]:
        from distributed import as_completed

        from .engine.kernels import Parts

        specs = Parts.of(chunks[0][0]).specs()
        self.prepare(specs, chunks[0][0])
        window = max(2, WINDOW_PER_THREAD * self.nthreads)
        index: dict[Any, int] = {}
        state = {"next": 0, "lowest": 0}  # the next batch to submit; the first not yet back
        back: set[int] = set()

        def submit_more() -> list[Any]:
            """Batches up to the window, and never more than AHEAD_PER_WINDOW windows past the first
            batch not yet back: the study holds the batches that came back early until it can write
            them in run order, so this bounds what it holds whatever the cluster."""
            out = []
            while (state["next"] < len(chunks) and len(index) < window
                   and state["next"] < state["lowest"] + AHEAD_PER_WINDOW * window):
                i = state["next"]
                payload = pickle.dumps(list(chunks[i]), protocol=pickle.HIGHEST_PROTOCOL)
                future = self.client.submit(run_chunk, specs, payload, self.threads, workers=self.workers, pure=False)
                index[future] = i
                state["next"] += 1
                out.append(future)
            return out

        done = as_completed(submit_more(), loop=self.client.loop, with_results=True)
        try:
            for future, result in done:
                i = index.pop(future)
                back.add(i)
                while state["lowest"] in back:
                    back.remove(state["lowest"])
                    state["lowest"] += 1
                for more in submit_more():
                    done.add(more)
                yield i, result
        finally:
            for future in list(index):
                future.cancel()

    def describe(self) -> str:
        """One line: where the study ran and what the warm-up did."""
        compiled = sum(1 for r in self.reports.values() if r["compiled"])
        loaded = sum(1 for r in self.reports.values() if r["loaded"] and not r["compiled"])
        kept = len(self.reports) - compiled - loaded  # loaded by an earlier study (or plain Python)
        return (f"{self.label}: {len(self.workers)} workers; kernels compiled on {compiled}, loaded from the "
                f"cache on {loaded}" + (f", already loaded on {kept}" if kept else ""))
