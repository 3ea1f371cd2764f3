"""Nothing lost, nothing silent: concurrent writers, hostile output places and input files, huge
counts, signals, a full standard output. Most run the command line in this process
(``wallslide.cli.main``); the few that need a second process or a real file descriptor use one."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wallslide import config
from wallslide.certify import certify
from wallslide.cli import build_parser, main
from wallslide.config import ConfigError
from wallslide.gains import Gains
from wallslide._outdir import _key
from wallslide.outputs import OutputExists, atomic_dir, dumps_json, reserve_output

from .test_edges import stopping_scenario


def cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    """``wallslide ARGS`` in this process: (exit status, stdout, stderr)."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:
        code = exc.code  # type: ignore[assignment]
    out, err = capsys.readouterr()
    return code, out, err


def one_error(err: str, *needles: str) -> str:
    """The single stderr line, checked to be a wallslide error containing each of ``needles``."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("wallslide: error: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def dead_pid() -> int:
    """The pid of a process that has ended (and been reaped)."""
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def strict_json(text: str) -> object:
    def refuse(token: str) -> None:
        raise AssertionError(f"non-standard JSON token {token}")
    return json.loads(text, parse_constant=refuse)


# --- 1. one writer per output directory ------------------------------------------------------------

@pytest.mark.parametrize("force", [False, True])
def test_a_second_writer_of_the_same_out_fails_at_once(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                       force: bool) -> None:
    out = tmp_path / "same"
    with reserve_output(out) as res:  # another writer, mid-run
        assert res.lock.exists() and res.lock.read_text().strip() == str(os.getpid())
        code, stdout, err = cli(capsys, "run", "piecewise", "--seed", "2", "--out", out, "--no-figures",
                                *(["--force"] if force else []))
        assert code == 2 and stdout == ""
        one_error(err, f"--out = '{out}'", "another wallslide process", f"(pid {os.getpid()})")
        assert entries(tmp_path) == [res.lock.name]  # only the first writer's lock: nothing of the second
    assert entries(tmp_path) == []  # the lock goes with the reservation


def test_concurrent_writers_in_two_processes_and_sigterm_cleans_up(tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    lock = tmp_path / f".wallslide-{_key('same')}.lock"
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    first = subprocess.Popen([sys.executable, "-m", "wallslide", "montecarlo", "sine", "--runs", "5000", "--out",
                              "same"], cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(1200):  # the lock is taken before the first simulation
            if lock.exists() or first.poll() is not None:
                break
            time.sleep(0.05)
        assert first.poll() is None and lock.exists()
        code, stdout, err = cli(capsys, "run", "piecewise", "--seed", "2", "--out", tmp_path / "same", "--force",
                                "--no-figures")
        assert code == 2 and stdout == ""
        one_error(err, "same", f"another wallslide process (pid {first.pid}) is writing it")
    finally:
        first.send_signal(signal.SIGTERM)
        stdout, stderr = first.communicate(timeout=120)
    assert first.returncode == 143, stderr
    assert stderr.strip().splitlines()[-1] == "wallslide: terminated (SIGTERM)"
    assert entries(tmp_path) == []  # no output, no lock, no temporary


def test_the_final_rename_never_replaces_a_directory_that_appeared(tmp_path: Path) -> None:
    out = tmp_path / "o"
    with reserve_output(out) as res:
        with pytest.raises(OutputExists, match="appeared while this run was going"):
            with atomic_dir(out, reservation=res) as tmp:
                (tmp / "result.txt").write_text("mine")
                out.mkdir()  # someone else's, meanwhile
                (out / "theirs.txt").write_text("theirs")
    assert entries(out) == ["theirs.txt"] and (out / "theirs.txt").read_text() == "theirs"
    assert entries(tmp_path) == ["o"]  # no temporary, no lock


def test_a_lock_left_by_a_killed_writer_is_taken_over(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lock = tmp_path / f".wallslide-{_key('o')}.lock"
    lock.write_text(f"{dead_pid()}\n")  # the file stays when its process is killed; the lock does not
    code, _, err = cli(capsys, "run", "sine", "--out", tmp_path / "o", "--no-figures")
    assert code == 0, err
    assert entries(tmp_path) == ["o"] and (tmp_path / "o" / "trajectory.csv").exists()


def test_default_output_names_skip_one_being_written(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with reserve_output(Path("out") / "sine"):
        code, stdout, err = cli(capsys, "run", "sine", "--no-figures")
        assert code == 0, err
    assert re.search(r"written to\s+out/sine-2\n", stdout)
    assert entries(tmp_path / "out") == ["sine-2"]


# --- 2. --force through a symbolic link --------------------------------------------------------------

def test_force_through_a_symlink_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    real = tmp_path / "real"
    real.mkdir()
    (real / "data.txt").write_text("precious")
    link = tmp_path / "link"
    link.symlink_to(real)
    code, stdout, err = cli(capsys, "run", "sine", "--out", link, "--force", "--no-figures")
    assert code == 2 and stdout == ""
    one_error(err, f"--out = '{link}'", "symbolic link", f"'{real}'")
    assert entries(real) == ["data.txt"] and link.is_symlink()
    assert entries(tmp_path) == ["link", "real"]


# --- 4. no certificate from non-finite numbers; strict JSON everywhere -------------------------------------

@pytest.mark.parametrize("gains,why", [
    ("kp = 1e-308\nk2 = 1e-308\nkv = 1e-300", "math error (math domain error)"),
])
def test_certify_gives_no_certificate_from_non_finite_numbers(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                              gains: str, why: str) -> None:
    f = tmp_path / "g.toml"
    f.write_text(f"[gains]\n{gains}\n")
    code, stdout, err = cli(capsys, "certify", "--gains", f)
    assert code == 1 and err == ""
    assert "NOT CERTIFIED" in stdout and "CERTIFIED:" not in stdout.replace("NOT CERTIFIED:", "")
    assert why in stdout and "nan 1/s" not in stdout
    code, stdout, err = cli(capsys, "certify", "--gains", f, "--json")
    assert code == 1 and err == ""
    d = strict_json(stdout)
    assert isinstance(d, dict)
    assert d["certified"] is False and d["k1"] is None and d["rate"] is None
    assert any(why in f for f in d["failures"])


@pytest.mark.parametrize("gains,message", [
    ("kp = 1e308\nk_theta = 1e308", "gains.kp = 1e+308: must lie in [0, 1e+06]"),
    ("kv = 1e308\nk2 = 1e307", "gains.k2 = 1e+307: must lie in [0, 1e+06]"),
])
def test_certify_refuses_gains_outside_their_range(tmp_path: Path, capsys: pytest.CaptureFixture[str], gains: str,
                                                   message: str) -> None:
    """Gains where the certificate's arithmetic overflows are outside every gain's valid range [0, 1e6]:
    refused up front, naming the gain."""
    f = tmp_path / "g.toml"
    f.write_text(f"[gains]\n{gains}\n")
    code, stdout, err = cli(capsys, "certify", "--gains", f)
    assert code == 2 and stdout == ""
    one_error(err, message)


def test_a_certificate_is_one_whose_matrices_are_positive_definite() -> None:
    import numpy as np

    c = certify(Gains())
    assert c.certified and c.M1 is not None and c.M2 is not None
    assert np.linalg.eigvalsh(c.M1).min() > 0 and np.linalg.eigvalsh(c.M2).min() > 0
    assert c.rate == pytest.approx(0.131895, rel=1e-5)
    assert not certify(Gains(kp=1e-308, k2=1e-308, kv=1e-300)).certified


def test_json_is_strict_and_runs_csv_has_no_nan_tokens(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert dumps_json({"a": float("nan"), "b": [float("inf"), 1.5], "c": -float("inf")}) == (
        '{\n  "a": null,\n  "b": [\n    null,\n    1.5\n  ],\n  "c": null\n}\n')
    src = tmp_path / "fast.toml"
    src.write_text(config.dumps(stopping_scenario()))  # contact is lost mid-run: NaN after the stop
    code, _, err = cli(capsys, "montecarlo", src, "--runs", "2", "--out", tmp_path / "mc")
    assert code == 0, err
    summary = strict_json((tmp_path / "mc" / "summary.json").read_text())
    assert isinstance(summary, dict) and summary["status_counts"] == {"contact_lost": 2}
    rows = (tmp_path / "mc" / "runs.csv").read_text().splitlines()
    header = rows[0].split(",")
    cells = [c for line in rows[1:] for c in line.split(",")]
    assert len(rows) == 3 and not {c.lower().lstrip("+-") for c in cells} & {"nan", "inf", "infinity"}
    for line in rows[1:]:  # the run stopped early: no settle time, as an empty cell
        row = dict(zip(header, line.split(",")))
        assert row["status"] == "contact_lost" and row["mu1_hat_settle_time"] == "" and float(row["status_time"]) < 3.0


# --- 6. an --out that cannot be replaced -----------------------------------------------------------------

def _chattr(flag: str, path: Path) -> bool:
    return shutil.which("chattr") is not None and subprocess.run(["chattr", flag, str(path)],
                                                                 capture_output=True).returncode == 0


def test_force_onto_files_that_cannot_be_deleted_is_refused_before_the_run(tmp_path: Path,
                                                                           capsys: pytest.CaptureFixture[str]) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "keep.txt").write_text("old")
    if not _chattr("+i", ro / "keep.txt"):
        pytest.skip("chattr +i is not available here")
    try:
        code, stdout, err = cli(capsys, "run", "sine", "--out", ro, "--force", "--no-figures")
    finally:
        _chattr("-i", ro / "keep.txt")
    assert code == 2 and stdout == ""
    one_error(err, f"--out = '{ro}'", "cannot be replaced", f"'{ro / 'keep.txt'}' is immutable")
    assert entries(tmp_path) == ["ro"] and entries(ro) == ["keep.txt"]


def test_an_immutable_out_is_refused_before_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    if not _chattr("+i", ro):
        pytest.skip("chattr +i is not available here")
    try:
        code, _, err = cli(capsys, "run", "sine", "--out", ro, "--no-figures")  # empty: would be replaced
    finally:
        _chattr("-i", ro)
    assert code == 2
    one_error(err, f"--out = '{ro}'", f"'{ro}' is immutable or append-only")
    assert entries(tmp_path) == ["ro"]


def test_a_mount_point_out_is_refused_before_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src, mnt = tmp_path / "src", tmp_path / "mnt"
    src.mkdir()
    mnt.mkdir()
    (src / "old.txt").write_text("old")
    if shutil.which("mount") is None or subprocess.run(["mount", "--bind", str(src), str(mnt)],
                                                       capture_output=True).returncode != 0:
        pytest.skip("cannot bind-mount here")
    try:
        code, _, err = cli(capsys, "run", "sine", "--out", mnt, "--force", "--no-figures")
    finally:
        subprocess.run(["umount", str(mnt)], check=True)
    assert code == 2
    one_error(err, f"--out = '{mnt}'", "is a mount point")
    assert entries(tmp_path) == ["mnt", "src"] and entries(src) == ["old.txt"]


def test_a_final_rename_that_fails_leaves_nothing_and_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import errno

    from wallslide import _outdir

    out = tmp_path / "o"
    out.mkdir()
    (out / "old.txt").write_text("old")
    real_rename = os.rename

    def rename(src: object, dst: object) -> None:
        if ".tmp-" in str(src):
            raise OSError(errno.EBUSY, "Device or resource busy")
        real_rename(src, dst)  # type: ignore[arg-type]
    monkeypatch.setattr(_outdir.os, "rename", rename)
    code, stdout, err = cli(capsys, "run", "sine", "--out", out, "--force", "--no-figures")
    assert code == 2 and stdout == ""
    one_error(err, f"--out = '{out}'", "cannot put the outputs in place (Device or resource busy)")
    assert entries(tmp_path) == ["o"] and entries(out) == ["old.txt"]  # the old one put back, no temporary


# --- 7. long names ------------------------------------------------------------------------------------

def test_out_names_up_to_255_bytes_work_and_longer_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                              ) -> None:
    long = tmp_path / ("a" * 250)
    code, _, err = cli(capsys, "run", "sine", "--out", long, "--no-figures")
    assert code == 0, err
    assert entries(tmp_path) == ["a" * 250] and (long / "summary.json").exists()
    too_long = tmp_path / "x" / ("b" * 256)
    code, _, err = cli(capsys, "run", "sine", "--out", too_long, "--no-figures")
    assert code == 2
    one_error(err, "--out = ", "is 256 bytes long; a file name has at most 255")
    assert entries(tmp_path) == ["a" * 250]


def test_a_long_scenario_name_gives_a_truncated_default_out(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(config.builtin_text("sine").replace('name = "sine"', f'name = "{"n" * 300}"'))
    code, _, err = cli(capsys, "run", "s.toml", "--no-figures")
    assert code == 0, err
    assert entries(tmp_path / "out") == ["n" * 100]
    code, _, err = cli(capsys, "montecarlo", "s.toml", "--runs", "2")
    assert code == 0, err
    assert entries(tmp_path / "out") == ["n" * 100, "n" * 100 + "-montecarlo"]


# --- 9. deep nesting ----------------------------------------------------------------------------------

@pytest.mark.parametrize("value", ["[" * 3000 + "0.3" + "]" * 3000, "{a = " * 500 + "1" + "}" * 500])
def test_deeply_nested_toml_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str) -> None:
    text = config.builtin_text("sine").replace("mu0 = 0.3 ", f"mu0 = {value} ")
    src = tmp_path / "deep.toml"
    src.write_text(text)
    code, stdout, err = cli(capsys, "run", src, "--out", tmp_path / "o")
    assert code == 2 and stdout == ""
    one_error(err, str(src), "nested too deeply")
    gains = tmp_path / "g.toml"
    gains.write_text(f"[gains]\nkp = {value}\n")
    code, _, err = cli(capsys, "certify", "--gains", gains)
    assert code == 2
    one_error(err, str(gains), "nested too deeply")
    assert entries(tmp_path) == ["deep.toml", "g.toml"]


def test_a_nested_value_in_a_message_is_cut_short() -> None:
    text = config.builtin_text("sine").replace("m = 1.0 ", "m = " + "[" * 200 + "1.0" + "]" * 200 + " ")
    with pytest.raises(ConfigError) as info:
        config.loads(text)
    assert str(info.value) == "vehicle.m = [[[[...]]]]: must be a number"


# --- 10. input files that are not small regular files; a full or closed stdout --------------------------

def test_devices_fifos_and_huge_files_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)  # nobody writes it: reading it would block forever
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (2**20))
    for path, why in (("/dev/zero", "'/dev/zero' is not a regular file (a character device)"),
                      (fifo, f"'{fifo}' is not a regular file (a FIFO)"),
                      (big, f"'{big}' is {2**20 + 2} bytes; a scenario or gains file may be at most 1048576")):
        code, stdout, err = cli(capsys, "run", path, "--out", tmp_path / "o")
        assert code == 2 and stdout == ""
        one_error(err, why)
        code, stdout, err = cli(capsys, "certify", "--gains", path)
        assert code == 2 and stdout == ""
        one_error(err, "--gains: " + why)
    assert entries(tmp_path) == ["big.toml", "fifo.toml"]


def test_a_full_stdout_is_not_a_crash(tmp_path: Path) -> None:
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "wallslide", "run", "sine", "--out", tmp_path / "o", "--no-figures"],
                           stdout=full, stderr=subprocess.PIPE, text=True, timeout=600,
                           env=dict(os.environ, PYTHONWARNINGS="ignore"))
    assert r.returncode == 0
    assert r.stderr.strip().splitlines() == [
        "wallslide: warning: could not write to standard output (No space left on device); the outputs are written"]
    summary = strict_json((tmp_path / "o" / "summary.json").read_text())
    assert isinstance(summary, dict) and summary["status"] == "completed"
    assert entries(tmp_path) == ["o"]


def test_a_failing_stdout_in_process_keeps_the_status(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    import errno

    class Full:
        def write(self, text: str) -> int:
            raise OSError(errno.ENOSPC, "No space left on device")

        def flush(self) -> None:
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(sys, "stdout", Full())
    assert main(["show", "sine"]) == 0
    assert main(["certify", "--gains", "paper"]) == 1  # the command's own status
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["wallslide: warning: could not write to standard output (No space left on device)"] * 2


# --- 11. refuse, from an estimate, what would not fit in memory or on the disk --------------------------

@pytest.mark.parametrize("args,flag", [
    (("montecarlo", "sine", "--runs", "1000000000"), "--runs = 1000000000"),
    (("montecarlo", "sine", "--runs", str(10**10), "--mode", "digital"), f"--runs = {10**10}"),
    (("montecarlo", "approach", "--runs", "1000000000"), "--runs = 1000000000"),  # a flight study
    (("reproduce", "--seeds", "1000000"), "--seeds = 1000000"),
    (("reproduce", "--seeds", str(10**12)), f"--seeds = {10**12}"),
])
def test_studies_too_big_for_memory_are_refused_up_front(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                         monkeypatch: pytest.MonkeyPatch, args: tuple[str, ...],
                                                         flag: str) -> None:
    import time

    monkeypatch.chdir(tmp_path)
    start = time.perf_counter()
    code, stdout, err = cli(capsys, *args)
    assert time.perf_counter() - start < 5.0  # from the counts alone (1 s on a quiet machine, with the imports)
    assert code == 2 and stdout == ""
    line = one_error(err, flag, "would need about", "of memory; the limit is", "half of this machine's")
    assert "TiB" in line or "GiB" in line
    assert entries(tmp_path) == []


def test_a_study_whose_runs_csv_would_not_fit_on_the_disk_is_refused_up_front(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    from wallslide import _resources

    monkeypatch.chdir(tmp_path)
    seen = []

    def free(folder: Path) -> int:
        seen.append(Path(folder))
        return 10 * 2**20
    monkeypatch.setattr(_resources, "free_disk", free)
    code, stdout, err = cli(capsys, "montecarlo", "sine", "--runs", "100000", "--out", tmp_path / "a" / "b")
    assert code == 2 and stdout == ""
    # 100000 rows of 2 + 2 + 13 cells (run, seed, status, status_time, the metrics) of at most 25 bytes
    one_error(err, "--runs = 100000", "would write about 40.5 MiB (runs.csv, a row per run)", "10 MiB free")
    assert seen == [tmp_path / "a" / "b"] and entries(tmp_path) == []
    code, stdout, err = cli(capsys, "montecarlo", "approach", "--runs", "100000")  # flights too
    assert code == 2 and "--runs = 100000: would write about" in err and seen[-1] == tmp_path
    assert entries(tmp_path) == []


def test_memory_estimates_count_what_is_kept() -> None:
    from wallslide import montecarlo, reproduce
    from wallslide.montecarlo import EnvelopeSketch

    s = config.load("sine")  # 2001 output samples, 13 metrics
    per_run = montecarlo.estimate_memory(s, 200_000) - montecarlo.estimate_memory(s, 100_000)
    assert per_run == 100_000 * 13 * montecarlo.BYTES_PER_METRIC  # a study keeps only the metrics of a run
    fixed = montecarlo.estimate_memory(s, 100_000) - 100_000 * 13 * 8
    assert fixed == (64 * 2001 * (montecarlo.BYTES_PER_SAMPLE_CHUNK + 4) + 2001 * (EnvelopeSketch.N_BINS * 4 + 24)
                     + EnvelopeSketch.BLOCK * EnvelopeSketch.N_BINS * 16
                     + montecarlo.PREBUILT * montecarlo.BYTES_PER_SCENARIO + montecarlo.BYTES_FIXED)
    assert 0.3 * 2**30 < fixed < 0.45 * 2**30
    flight = config.load("approach")  # 2501 samples, 16 metrics: a flight study keeps what a slide study keeps
    per_flight = montecarlo.estimate_memory(flight, 4000) - montecarlo.estimate_memory(flight, 3000)
    assert per_flight == 1000 * 16 * montecarlo.BYTES_PER_METRIC
    per_seed = reproduce.estimate_memory(2) - reproduce.estimate_memory(1)
    assert per_seed == 4 * (2001 + 4001 + 4001) * reproduce.BYTES_PER_SAMPLE  # 4 variants x 3 scenarios


# --- 13. signals and stale temporaries ---------------------------------------------------------------------

def test_sigterm_while_writing_leaves_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    from wallslide import outputs

    real = outputs.write_csv

    def write_then_terminated(path: Path, result: object) -> None:
        real(path, result)  # type: ignore[arg-type]
        assert path.parent.name.startswith(f".wallslide-{_key('r')}.tmp-{os.getpid()}-")
        signal.raise_signal(signal.SIGTERM)
    monkeypatch.setattr(outputs, "write_csv", write_then_terminated)
    before = signal.getsignal(signal.SIGTERM)
    code, stdout, err = cli(capsys, "run", "sine", "--out", tmp_path / "new" / "r", "--no-figures")
    assert code == 143 and stdout == ""
    assert err.strip().splitlines() == ["wallslide: terminated (SIGTERM)"]
    assert entries(tmp_path) == []  # no temporary, no lock, and not the folder made for it either
    assert signal.getsignal(signal.SIGTERM) is before  # main() puts the handler back


def test_stale_temporaries_of_gone_writers_are_removed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gone = dead_pid()
    own = tmp_path / f".wallslide-{_key('r')}.tmp-{gone}-abc123"
    other = tmp_path / f".wallslide-{_key('ro')}.old-{gone}-xyz_9"
    other_lock = tmp_path / f".wallslide-{_key('ro')}.lock"
    live = tmp_path / f".wallslide-{_key('busy')}.tmp-{os.getpid()}-live"
    for d in (own, other, live):
        d.mkdir()
        (d / "trajectory.csv").write_text("t\n0\n")
    other_lock.write_text(f"{gone}\n")
    (tmp_path / ".r.tmp-notours").mkdir()  # not of our naming: left alone
    code, _, err = cli(capsys, "run", "sine", "--out", tmp_path / "r", "--no-figures")
    assert code == 0, err
    assert entries(tmp_path) == [".r.tmp-notours", live.name, "r"]


# --- 15. seeds and counts: ASCII digits, seeds in [0, 2**63) -------------------------------------------------

@pytest.mark.parametrize("text", [" 7 ", "1_000", "+5", "\u0663", "7\n", "0x10", ""])
@pytest.mark.parametrize("flag", ["--seed", "--runs"])
def test_counts_and_seeds_are_plain_decimal_digits(capsys: pytest.CaptureFixture[str], flag: str, text: str) -> None:
    with pytest.raises(SystemExit) as info:
        build_parser().parse_args(["montecarlo", "sine", "--runs", "2", flag, text])
    assert info.value.code == 2
    one_error(capsys.readouterr().err, f"{flag} = {text!r}: must be a ")


def test_seed_range(capsys: pytest.CaptureFixture[str]) -> None:
    p = build_parser()
    assert p.parse_args(["run", "sine", "--seed", str(2**63 - 1)]).seed == 2**63 - 1
    assert p.parse_args(["run", "sine", "--seed", "007"]).seed == 7
    for flag, value in (("--seed", 2**63), ("--seed", 10**40), ("--seeds", 2**64)):
        command = ["reproduce"] if flag == "--seeds" else ["run", "sine"]
        with pytest.raises(SystemExit):
            p.parse_args([*command, flag, str(value)])
        one_error(capsys.readouterr().err, f"{flag} = ", "must be below 2**63")
    text = config.builtin_text("sine")
    assert "seed = 1 " in text
    with pytest.raises(ConfigError, match=r"^initial.seed = 9223372036854775808: must be an integer in \[0, 2\*\*63\)$"):
        config.loads(text.replace("seed = 1 ", f"seed = {2**63} "))
    assert config.loads(text.replace("seed = 1 ", f"seed = {2**63 - 1} ")).initial.seed == 2**63 - 1


def test_a_seed_in_range_round_trips_through_config_toml() -> None:
    s = config.loads(config.builtin_text("sine"), seed=2**63 - 1)
    again = config.loads(config.dumps(s))
    assert again.initial.seed == 2**63 - 1 and again == s


def test_a_replaced_directory_stranded_by_a_killed_writer_is_put_back(tmp_path: Path,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """Killed (SIGKILL, power loss) between moving the old output aside and renaming the new one
    into place: the next writer puts the old one back instead of deleting it."""
    gone = dead_pid()
    old = tmp_path / f".wallslide-{_key('r')}.old-{gone}-abc123"
    old.mkdir()
    (old / "keep.txt").write_text("previous results")
    (tmp_path / f".wallslide-{_key('r')}.tmp-{gone}-abc123").mkdir()  # the new output, never renamed
    code, _, err = cli(capsys, "run", "sine", "--out", tmp_path / "r", "--no-figures")
    assert code == 2
    one_error(err, f"--out = '{tmp_path / 'r'}': directory exists and is not empty")
    assert entries(tmp_path) == ["r"] and (tmp_path / "r" / "keep.txt").read_text() == "previous results"


# --- 16. the errata the code cites are in the repository ---------------------------------------------------

def test_citations_of_the_errata_resolve() -> None:
    import re

    root = Path(__file__).resolve().parents[1]
    errata = (root / "docs" / "paper-errata.md").read_text()
    anchors = set(re.findall(r'<a id="([\w-]+)"></a>', errata))
    assert {"conventions", "unspecified", *(f"e{k}" for k in range(1, 8))} <= anchors
    cited: set[str] = set()
    for f in [*root.glob("src/wallslide/**/*.py"), *root.glob("tests/*.py"), *root.glob("docs/*.md"),
              root / "README.md"]:
        text = f.read_text(encoding="utf-8")
        if f.name != "test_safety.py":
            assert "NOTES.md" not in text, f  # a file outside the repository
        cited |= set(re.findall(r"paper-errata\.md#([\w-]+)", text))
    assert {"e1", "e4", "e5"} <= cited and cited <= anchors
