"""Monte Carlo on a Dask cluster: the local run's files byte for byte, plug-ins on the workers, the
kernel cache warmed once, and one line for every bad cluster option."""

from __future__ import annotations

import importlib.util
import os
import pty
import re
import shlex
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wallslide import config
from wallslide.cli import main
from wallslide.cluster import environment, environment_problem, warm_up_plan
from wallslide.metrics import metric_names
from wallslide.montecarlo import map_chunks_here, parse_vary, run_montecarlo

from .test_cli import wallslide

HAVE_DASK = importlib.util.find_spec("distributed") is not None
needs_dask = pytest.mark.skipif(not HAVE_DASK, reason='dask.distributed is not installed: '
                                'python -m pip install -e ".[dask]" runs these tests')
ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
FILES = ("runs.csv", "summary.json", "envelope.csv", "base_config.toml", "envelope.png", "histograms.png")
VARY = ("--vary", "mu0=uniform(0.15,0.45)", "--vary", "controller.model.m=normal(1.0,0.05)")


def short_sine(folder: Path, duration: float = 2.0) -> Path:
    path = folder / "short.toml"
    path.write_text(config.builtin_text("sine").replace("duration = 20.0 ", f"duration = {duration!r} "))
    assert config.load(path).duration == duration
    return path


def same_files(a: Path, b: Path) -> None:
    for name in FILES:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    try:
        code = main([str(a) for a in args])
    except SystemExit as err:
        code = int(err.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


# --- the numbers do not depend on the batches -------------------------------------------------------------
def test_batches_of_any_size_and_order_give_the_same_numbers(tmp_path: Path) -> None:
    import io

    from wallslide.outputs import RunsCsv

    base = config.load(short_sine(tmp_path))
    doc = config.scenario_to_dict(base)
    varies = [parse_vary(VARY[1], doc), parse_vary(VARY[3], doc)]
    sizes: dict[str, list[int]] = {}
    starts: dict[str, list[int]] = {}
    csv: dict[str, str] = {}

    def recording(name: str, reverse: bool = False):  # type: ignore[no-untyped-def]
        def run(chunks):  # type: ignore[no-untyped-def]
            sizes[name] = [len(c) for c in chunks]
            pairs = list(map_chunks_here(chunks))
            return reversed(pairs) if reverse else pairs
        return run

    def study(name: str, size: int, reverse: bool):  # type: ignore[no-untyped-def]
        fh = io.StringIO()
        rows = RunsCsv(fh, varies, metric_names(type(base.controller).estimates))

        def on_batch(batch):  # type: ignore[no-untyped-def]
            starts.setdefault(name, []).append(batch.start)
            rows(batch)
        mc = run_montecarlo(base, 20, 3, varies, map_chunks=recording(name, reverse), chunk=size, on_batch=on_batch)
        csv[name] = fh.getvalue()
        return mc

    results = {name: study(name, size, rev)
               for name, size, rev in (("64", 64, False), ("7", 7, False), ("1", 1, False), ("7-reversed", 7, True))}
    assert sizes == {"64": [20], "7": [7, 7, 6], "1": [1] * 20, "7-reversed": [7, 7, 6]}
    # the rows go out in run order, whatever order the batches come back in
    assert starts == {"64": [0], "7": [0, 7, 14], "1": list(range(20)), "7-reversed": [0, 7, 14]}
    ref = results["64"]
    lines = csv["64"].splitlines()
    assert len(lines) == 21 and [line.split(",")[0] for line in lines[1:]] == [str(k) for k in range(20)]
    assert len({line.split(",")[2] for line in lines[1:]}) == 20  # the runs drew 20 different mu0
    assert len(set(ref.metric("mu2_hat_final_error"))) == 20  # the runs differ
    assert ref.sketch.count.min() == 20 and np.all(ref.sketch.high - ref.sketch.low > 0)
    for name, mc in results.items():
        assert csv[name] == csv["64"], name
        assert mc.metric_values.tobytes() == ref.metric_values.tobytes(), name
        assert mc.status_counts == ref.status_counts == {"completed": 20}, name
        for part in ("counts", "count", "low", "high"):
            assert getattr(mc.sketch, part).tobytes() == getattr(ref.sketch, part).tobytes(), (name, part)
        assert all(np.array_equal(mc.envelope()[k], ref.envelope()[k], equal_nan=True) for k in ref.envelope()), name


# --- the plan and the checks of each worker ------------------------------------------------------------
def test_one_worker_per_host_warms_up_at_a_time_then_the_rest_together() -> None:
    hosts = {"tcp://10.0.0.2:4001": "b", "tcp://10.0.0.1:4002": "a", "tcp://10.0.0.1:4001": "a",
             "tcp://10.0.0.1:4003": "a", "tcp://10.0.0.3:4001": "c"}
    assert warm_up_plan(hosts) == (["tcp://10.0.0.1:4001", "tcp://10.0.0.2:4001", "tcp://10.0.0.3:4001"],
                                   ["tcp://10.0.0.1:4002", "tcp://10.0.0.1:4003"])
    assert warm_up_plan({"tcp://127.0.0.1:1": "127.0.0.1"}) == (["tcp://127.0.0.1:1"], [])


def test_a_worker_without_the_plugin_file_or_with_another_copy_is_named(tmp_path: Path) -> None:
    plugin = tmp_path / "mine.py"
    plugin.write_text("X = 1\n")
    expected = environment([str(plugin)])
    assert environment_problem(expected, environment([str(plugin)])) is None
    plugin.write_text("X = 2\n")
    assert environment_problem(expected, environment([str(plugin)])) == (
        f"the plug-in file {plugin} differs from this machine's copy")
    plugin.unlink()
    assert environment_problem(expected, environment([str(plugin)])) == (
        f"the plug-in file {plugin} is not there: every worker must reach it at the same path (docs/cluster.md)")
    other = dict(expected, numpy="1.0.0")
    assert environment_problem(expected, other) == (
        f"it runs numpy 1.0.0, this machine {np.__version__}: install the same on every worker")


# --- bad options: one line, exit 2, nothing written (no dask needed) ---------------------------------------
CORES = os.cpu_count() or 1


@pytest.mark.parametrize("extra,message", [
    (["--cluster", "local:0"], "--cluster = 'local:0': N in local:N must be a positive integer"),
    (["--cluster", "local:x"], "--cluster = 'local:x': N in local:N must be a positive integer"),
    (["--cluster", "local:-2"], "--cluster = 'local:-2': N in local:N must be a positive integer"),
    (["--cluster", "remote:3"], "--cluster = 'remote:3': expected local:N (N worker processes on this machine); "
                                "for several machines start a dask scheduler and give --scheduler ADDRESS"),
    (["--cluster", f"local:{4 * CORES + 1}"], f"--cluster = 'local:{4 * CORES + 1}': this machine has {CORES} "
                                              f"cores; local:N takes at most {4 * CORES} worker processes"),
    (["--scheduler", "tcp://127.0.0.1:8786", "--workers", "2"],
     "--scheduler and --workers cannot be used together: the cluster's workers use their own cores (set "
     "NUMBA_NUM_THREADS where they start)"),
    (["--scheduler", "tcp://127.0.0.1:8786", "--cluster", "local:2"],
     "--scheduler and --cluster cannot be used together: --scheduler uses a running Dask cluster, --cluster "
     "local:N starts one"),
    (["--cluster", "local:2", "--replay", "1"], "--replay runs one run, here: it takes no --scheduler or --cluster"),
    (["--scheduler-timeout", "3"], "--scheduler-timeout applies only with --scheduler or --cluster"),
    (["--cluster", "local:2", "--scheduler-timeout", "0"], "argument --scheduler-timeout: --scheduler-timeout = "
                                                           "'0': must be a positive integer"),
])
def test_bad_cluster_options_are_one_line(extra: list[str], message: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = cli(capsys, "montecarlo", "sine", "--runs", "4", *extra)
    assert code == 2
    assert err.splitlines() == [f"wallslide: error: {message}"] and out == ""
    assert list(tmp_path.iterdir()) == []


def test_without_dask_the_cluster_options_say_how_to_install_it(tmp_path: Path) -> None:
    code = ("import sys; sys.modules['distributed'] = None; from wallslide.cli import main; "
            "raise SystemExit(main(['montecarlo', 'sine', '--runs', '4', '--cluster', 'local:2']))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert r.returncode == 2
    assert r.stderr.splitlines() == ['wallslide: error: --scheduler and --cluster need dask.distributed, which is '
                                     'not installed: python -m pip install "wallslide[dask]"']
    assert list(tmp_path.iterdir()) == []


# --- on a cluster -------------------------------------------------------------------------------------
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@needs_dask
def test_a_scheduler_that_does_not_answer_is_one_line_naming_it(tmp_path: Path) -> None:
    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    r = wallslide("montecarlo", "sine", "--runs", "4", "--scheduler", address, "--scheduler-timeout", "2",
                  cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.splitlines() == [f"wallslide: error: --scheduler = '{address}': no dask scheduler answered "
                                     "within 2 s"]
    assert list(tmp_path.iterdir()) == []
    r = wallslide("montecarlo", "sine", "--runs", "4", "--scheduler", "foo://127.0.0.1:1", cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1
    assert r.stderr.startswith("wallslide: error: --scheduler = 'foo://127.0.0.1:1': not a scheduler address "
                               "(unknown address scheme 'foo'")
    assert list(tmp_path.iterdir()) == []


@needs_dask
def test_a_scheduler_without_workers_is_one_line(tmp_path: Path) -> None:
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None) as cluster:
        r = wallslide("montecarlo", "sine", "--runs", "4", "--scheduler", cluster.scheduler_address,
                      "--scheduler-timeout", "1", "--out", tmp_path / "mc")
    assert r.returncode == 2
    assert r.stderr.splitlines() == [f"wallslide: error: --scheduler = '{cluster.scheduler_address}': the scheduler "
                                     "has no workers (waited 1 s)"]
    assert list(tmp_path.iterdir()) == []


@needs_dask
def test_a_worker_that_cannot_run_the_study_is_named_before_any_batch(tmp_path: Path) -> None:
    import pickle

    from distributed import Client, LocalCluster

    from wallslide.cluster import ClusterError, DaskChunks, prepare_worker

    missing = tmp_path / "gone" / "mine.py"
    specs = (f"{missing}:Mine", "magic_formula", "magic_formula")
    scenario = config.load("sine")
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster, set_as_default=False) as client:
        chunks = DaskChunks(client, None, "a test cluster")
        with pytest.raises(ClusterError) as err:
            chunks.prepare(specs, scenario)
        (worker,) = client.nthreads()
    assert str(err.value) == (f"worker {worker} cannot run this study: the plug-in file {missing} is not there: "
                              "every worker must reach it at the same path (docs/cluster.md)")
    assert chunks.workers == []  # no batch would have been sent
    # a plug-in that fails to import there is named too (the check runs before the scenarios are unpickled)
    bad = tmp_path / "bad.py"
    bad.write_text("raise RuntimeError('no GPU here')\n")
    from wallslide.cluster import environment

    report = prepare_worker(environment([str(bad)]), (f"{bad}:Mine", "magic_formula", "magic_formula"),
                            pickle.dumps([scenario]), None)
    assert report["problem"] == f"PluginError: importing '{bad}' failed: RuntimeError: no GPU here"


def documented_example() -> list[str]:
    text = (ROOT / "docs" / "cluster.md").read_text()
    block = re.search(r"<!-- cluster-example -->\n```sh\n(.*?)```", text, flags=re.S)
    assert block is not None, "docs/cluster.md has the example"
    return [line for line in block.group(1).splitlines() if line.strip()]


@needs_dask
def test_the_documented_local_cluster_example_writes_the_local_runs_files(tmp_path: Path) -> None:
    raw = documented_example()
    lines = [shlex.split(line) for line in raw]
    assert [line[0] for line in lines] == ["wallslide", "wallslide", "cmp"]
    assert "--cluster" in lines[0] and "local:2" in lines[0] and "--workers" in lines[1]
    outs = []
    for line in lines[:2]:
        r = wallslide(*line[1:], cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        assert "20 runs of sine" in r.stdout
        outs.append(r.stdout)
    assert re.search(r"on a local Dask cluster: 2 workers; kernels compiled on [01], loaded from the cache on [12]",
                     outs[0])
    assert "Dask" not in outs[1]
    cluster, here = tmp_path / lines[0][-1], tmp_path / lines[1][-1]
    same_files(cluster, here)
    assert subprocess.run(["bash", "-c", raw[2]], cwd=tmp_path).returncode == 0  # the documented check
    rows = (here / "runs.csv").read_text().splitlines()
    assert len(rows) == 21 and len({r.split(",")[2] for r in rows[1:]}) == 20  # 20 runs, 20 drawn mu0


@needs_dask
def test_a_running_scheduler_gives_the_local_runs_files(tmp_path: Path) -> None:
    from distributed import LocalCluster

    src = short_sine(tmp_path)
    args = ["montecarlo", src, "--runs", "20", "--seed", "5", *VARY]
    assert wallslide(*args, "--out", tmp_path / "here").returncode == 0
    with LocalCluster(n_workers=2, threads_per_worker=2, host="127.0.0.1", dashboard_address=None) as cluster:
        r = wallslide(*args, "--scheduler", cluster.scheduler_address, "--out", tmp_path / "there")
    assert r.returncode == 0, r.stderr
    assert f"on the Dask cluster at {cluster.scheduler_address}: 2 workers; kernels" in r.stdout
    same_files(tmp_path / "here", tmp_path / "there")


@needs_dask
def test_a_plugin_from_a_users_file_runs_on_the_workers_compiled_once(tmp_path: Path) -> None:
    study = tmp_path / "study"  # outside the package, in a folder the kernel cache has never seen
    (study / "controllers").mkdir(parents=True)
    for f in (EXAMPLES / "controllers").glob("*.py"):
        (study / "controllers" / f.name).write_text(f.read_text())
    src = study / "sigma.toml"
    src.write_text((EXAMPLES / "sigma_sine.toml").read_text().replace("duration = 20.0", "duration = 2.0"))
    args = ["montecarlo", src, "--runs", "20", "--seed", "2", *VARY]
    r = wallslide(*args, "--cluster", "local:2", "--out", tmp_path / "cluster")
    assert r.returncode == 0, r.stderr
    # a new plug-in file: new kernels, compiled by one worker while the other waited, then loaded by it
    assert "on a local Dask cluster: 2 workers; kernels compiled on 1, loaded from the cache on 1" in r.stdout
    assert "notice" not in r.stderr
    here = wallslide(*args, "--out", tmp_path / "here")
    assert here.returncode == 0, here.stderr
    same_files(tmp_path / "cluster", tmp_path / "here")
    summary = (tmp_path / "here" / "summary.json").read_text()
    assert '"completed": 20' in summary


@needs_dask
def test_a_law_numba_cannot_compile_runs_as_plain_python_on_the_workers_with_one_notice_here(tmp_path: Path) -> None:
    from dataclasses import replace

    from .test_plugins import PLAIN

    (tmp_path / "plain.py").write_text(PLAIN)
    path = tmp_path / "plain.toml"
    path.write_text(config.dumps(replace(config.load("sine", controller=f"{tmp_path / 'plain.py'}:PlainKnown"),
                                         duration=0.5)))
    args = ["montecarlo", path, "--runs", "6", "--vary", "mu0=uniform(0.15,0.45)"]
    r = wallslide(*args, "--cluster", "local:2", "--out", tmp_path / "cluster")
    assert r.returncode == 0, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wallslide: notice: ") and "plain Python" in lines[0], lines
    here = wallslide(*args, "--out", tmp_path / "here")
    def unaddressed(text: str) -> str:
        return re.sub(r"0x[0-9a-f]+", "0x", text)

    # the same notice as a local run, but for the addresses of objects in numba's text; the local run
    # comes second, so it says the rejection is remembered from the workers' processes
    remembered = " [remembered from an earlier process: edit the file to compile it again]"
    assert here.returncode == 0 and here.stderr.strip().endswith(remembered), here.stderr
    assert unaddressed(here.stderr.strip()) == unaddressed(lines[0].removesuffix(remembered)) + remembered
    same_files(tmp_path / "cluster", tmp_path / "here")


@needs_dask
def test_the_progress_bar_follows_the_batches_as_they_come_back(tmp_path: Path) -> None:
    src = short_sine(tmp_path)
    primary, secondary = pty.openpty()  # stderr on a terminal: the bar is drawn
    proc = subprocess.Popen([sys.executable, "-m", "wallslide", "montecarlo", str(src), "--runs", "150",
                             "--cluster", "local:2", "--out", str(tmp_path / "mc")], stdout=subprocess.PIPE,
                            stderr=secondary, env=dict(os.environ, PYTHONWARNINGS="ignore"))
    os.close(secondary)
    chunks = []
    while True:
        try:
            data = os.read(primary, 4096)
        except OSError:  # the other end closed
            break
        if not data:
            break
        chunks.append(data)
    os.close(primary)
    assert proc.wait(timeout=600) == 0
    proc.stdout.close()  # type: ignore[union-attr]
    screen = b"".join(chunks).decode()
    done = [int(n) for n in re.findall(r"montecarlo: \[#*\s*\] (\d+)/150 runs", screen)]
    # batches of 64, 64 and 22 runs, in the order they finish
    assert len(done) == 3 and done[-1] == 150
    assert sorted(np.diff([0, *done]).tolist()) == [22, 64, 64]
    assert screen.rstrip().endswith("150/150 runs")
    assert (tmp_path / "mc" / "runs.csv").read_text().count("\n") == 151


def test_the_readme_points_to_the_cluster_docs() -> None:
    assert "docs/cluster.md" in (ROOT / "README.md").read_text()
