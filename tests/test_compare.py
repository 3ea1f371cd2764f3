"""`wallslide compare` and `wallslide.compare.compare_runs`: labels from the config differences, the
metrics side by side exactly as each summary.json has them, the figures, and bad input."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import wallslide as ws
from wallslide import compare, config
from wallslide.cli import main
from wallslide.outputs import write_run
from wallslide.rundir import read_run_dir

from .test_safety import cli, entries, one_error


def _short(text: str) -> str:
    return text.replace("duration = 20.0", "duration = 3.0", 1)


@pytest.fixture(scope="module")
def dirs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Three short runs of sine written by `wallslide run`: k2 = 1.0 (the certified preset),
    k2 = 10.0 in the scenario file, and the known-friction controller."""
    base = tmp_path_factory.mktemp("cmp")
    text = _short(config.builtin_text("sine"))
    (base / "base.toml").write_text(text)
    (base / "k2.toml").write_text(text.replace('preset = "certified"', 'preset = "certified"\nk2 = 10.0', 1))
    out = {}
    for name, file, extra in (("base", "base.toml", ()), ("k2", "k2.toml", ()),
                              ("known", "base.toml", ("--controller", "known"))):
        out[name] = base / name
        assert main(["run", str(base / file), "--out", str(out[name]), "--no-figures", *extra]) == 0
    return out


def summary_metrics(folder: Path) -> dict[str, object]:
    return json.loads((folder / "summary.json").read_text())["metrics"]


def test_default_labels_are_exactly_the_config_differences(dirs: dict[str, Path]) -> None:
    runs = [read_run_dir(dirs["base"]), read_run_dir(dirs["k2"])]
    assert compare.config_differences([r.config for r in runs]) == ["gains.k2"]
    assert compare.default_labels(runs) == ["gains.k2 = 1.0", "gains.k2 = 10.0"]
    runs.append(read_run_dir(dirs["known"]))
    # the known-friction controller has no projection and no estimates: those keys follow
    # from controller.type and are left out of the labels
    assert compare.default_labels(runs) == ["controller.type = adaptive, gains.k2 = 1.0",
                                            "controller.type = adaptive, gains.k2 = 10.0",
                                            "controller.type = known, gains.k2 = 1.0"]
    assert {"controller.type", "gains.k2", "projection.B", "initial.mu1_hat"} <= set(
        compare.config_differences([r.config for r in runs]))


def test_labels_of_many_differences_and_of_equal_configs() -> None:
    docs = [{"a": {"x": 1.0, "y": "p", "z": [1, 2], "w": True}, "b": {"s": [{"v": 0.5}]}},
            {"a": {"x": 2.0, "y": "q", "z": [1, 3], "w": False}, "b": {"s": [{"v": 0.7}]}}]
    assert compare.config_differences(docs) == ["a.x", "a.y", "a.z", "a.w", "b.s[0].v"]

    class Fake:
        def __init__(self, doc: dict, path: Path | None) -> None:
            self.config, self.path = doc, path
    # more than three keys differ: the fewest that tell the runs apart, then how many more
    assert compare.default_labels([Fake(d, None) for d in docs]) == ["a.x = 1.0 (+4 more)", "a.x = 2.0 (+4 more)"]
    # the same configuration twice: the directory names tell them apart
    same = [Fake(docs[0], Path("/x/first")), Fake(docs[0], Path("/y/second"))]
    assert compare.default_labels(same) == ["first", "second"]
    assert compare.default_labels([Fake(docs[0], Path("/x/run")), Fake(docs[0], Path("/y/run"))]) == ["/x/run",
                                                                                                      "/y/run"]
    assert compare.value_text([0.1, "a", False]) == "[0.1, a, false]"


def test_cli_writes_figures_and_a_table_equal_to_each_summary(dirs: dict[str, Path], tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cmp"
    code, stdout, err = cli(capsys, "compare", dirs["base"], dirs["k2"], dirs["known"], "--out", out)
    assert code == 0, err
    assert entries(out) == ["comparison.json", "errors.png", "estimates.png", "metrics.csv", "metrics.md",
                            "states.png"]
    labels = ["controller.type = adaptive, gains.k2 = 1.0", "controller.type = adaptive, gains.k2 = 10.0",
              "controller.type = known, gains.k2 = 1.0"]
    with open(out / "metrics.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["metric", *labels]
    table = {row[0]: row[1:] for row in rows[1:]}
    assert table["status"] == ["completed"] * 3
    for j, name in enumerate(("base", "k2", "known")):
        metrics = summary_metrics(dirs[name])
        for key, value in metrics.items():  # every metric of every run, exactly
            assert table[key][j] == ("" if value is None else repr(value)), (name, key)
        assert all(table[key][j] == "" for key in table if key != "status" and key not in metrics)
    assert set(table) == {"status"} | set(summary_metrics(dirs["base"]))
    doc = json.loads((out / "comparison.json").read_text())
    assert [r["label"] for r in doc["runs"]] == labels and doc["runs"][2]["dir"] == str(dirs["known"])
    md = (out / "metrics.md").read_text().splitlines()
    assert md[0] == "| metric | " + " | ".join(labels) + " |"
    first = stdout.splitlines()[0].split()
    assert first[0] == "metric" and stdout.strip().splitlines()[-1] == f"written to {out}"
    for line in stdout.splitlines():
        if line.startswith("max_abs_y_error_settled"):
            assert line.split()[1:] == [f"{summary_metrics(dirs[n])['max_abs_y_error_settled']:.4g}"
                                        for n in ("base", "k2", "known")]


def test_labels_given_replace_the_defaults(dirs: dict[str, Path], tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "lab"
    code, _, err = cli(capsys, "compare", dirs["base"], dirs["k2"], "--label", "certified", "--label", "k2, ten",
                       "--out", out)
    assert code == 0, err
    with open(out / "metrics.csv", newline="") as fh:
        assert next(csv.reader(fh)) == ["metric", "certified", "k2, ten"]


def test_default_out_is_a_new_compare_directory(dirs: dict[str, Path], tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str],
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        code, _, err = cli(capsys, "compare", dirs["base"], dirs["k2"])
        assert code == 0, err
    assert entries(tmp_path / "out") == ["compare", "compare-2"]


def test_figures_overlay_the_runs_with_log_errors_and_the_legend_outside(dirs: dict[str, Path]) -> None:
    runs = [read_run_dir(dirs[n]) for n in ("base", "k2", "known")]
    cmp = compare.compare_runs(runs)
    assert set(cmp.figures) == {"states", "errors", "estimates"}
    err_axes = cmp.figures["errors"].axes
    assert [ax.get_yscale() for ax in err_axes] == ["log", "log"]
    for ax, (name, ref) in zip(err_axes, (("y", "y_d"), ("theta", "theta_d"))):
        lines = ax.get_lines()
        assert len(lines) == 3
        for line, run in zip(lines, runs):
            want = np.abs(run.channel(name) - run.channel(ref))
            np.testing.assert_array_equal(line.get_ydata(), np.where(want > 0, want, np.nan))
    colours = [line.get_color() for line in err_axes[0].get_lines()]
    assert len(set(colours)) == 3
    est = cmp.figures["estimates"].axes
    assert [ax.get_ylabel() for ax in est] == ["mu1_hat", "mu2_hat"]
    assert len([ln for ln in est[0].get_lines() if ln.get_color() in colours]) == 2  # known has no estimates
    for fig in cmp.figures.values():
        fig.canvas.draw()
        (legend,) = fig.legends
        box = legend.get_window_extent()
        assert [t.get_text() for t in legend.get_texts()][:3] == cmp.labels
        for ax in fig.axes:
            assert not box.overlaps(ax.get_window_extent()), "the legend covers data"


def test_from_results_as_from_their_directories(dirs: dict[str, Path]) -> None:
    results = [ws.simulate(config.load(dirs[n] / "config.toml")) for n in ("base", "k2")]
    from_results = compare.compare_runs(results, figures=False)
    from_dirs = compare.compare_runs([dirs["base"], dirs["k2"]], figures=False)
    assert from_results.labels == from_dirs.labels == ["gains.k2 = 1.0", "gains.k2 = 10.0"]
    assert from_results.table == from_dirs.table
    assert from_dirs.table.value("max_abs_y_error_settled", "gains.k2 = 10.0") == summary_metrics(dirs["k2"])[
        "max_abs_y_error_settled"]


def test_a_run_that_stopped_is_marked_in_the_legend(dirs: dict[str, Path], tmp_path: Path) -> None:
    from .test_edges import stopping_scenario

    write_run(tmp_path / "stopped", ws.simulate(stopping_scenario()), figures=False)
    cmp = compare.compare_runs([dirs["base"], tmp_path / "stopped"])
    texts = [t.get_text() for t in cmp.figures["errors"].legends[0].get_texts()]
    assert texts[1].endswith("[contact_lost]")
    assert cmp.table.value("status", cmp.labels[1]) == "contact_lost"


def test_bad_input_exits_2_in_one_line_and_writes_nothing(dirs: dict[str, Path], tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str],
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    not_out = tmp_path / "empty"
    not_out.mkdir()
    b, k = str(dirs["base"]), str(dirs["k2"])
    cases = [((b,), "compare needs at least 2 output directories, got 1"),
             ((), "compare needs at least 2 output directories, got 0"),
             ((b, str(not_out)), f"DIR = '{not_out}': not a wallslide run output"),
             ((b, str(tmp_path / "missing")), "no such directory"),
             ((b, k, "--label", "one"), "--label is given 1 times for 2 directories"),
             ((b, k, "--label", "x", "--label", "x"), "--label = 'x' is given twice"),
             ((b, k, "--out", str(dirs["known"])), "directory exists and is not empty (use --force"),
             ((b, k, "--out", str(dirs["base"]), "--force"), "holds the input")]
    for args, message in cases:
        code, stdout, err = cli(capsys, "compare", *args)
        assert code == 2 and stdout == "", args
        one_error(err, message)
    assert entries(tmp_path) == ["empty"]  # no out/compare
    assert entries(dirs["base"]) == ["config.toml", "summary.json", "trajectory.csv"]
    with pytest.raises(compare.CompareError, match="at least 2"):
        compare.compare_runs([dirs["base"]])
    with pytest.raises(compare.CompareError, match="at most 20"):
        compare.compare_runs([dirs["base"]] * 21)


def test_the_same_directory_twice_is_told_apart(dirs: dict[str, Path], tmp_path: Path) -> None:
    copy = tmp_path / "again"
    shutil.copytree(dirs["base"], copy)
    assert compare.compare_runs([dirs["base"], copy], figures=False).labels == ["base", "again"]
    assert compare.compare_runs([dirs["base"], dirs["base"]], figures=False).labels == ["run 1", "run 2"]


def test_plotting_functions_draw_on_given_axes(dirs: dict[str, Path]) -> None:
    from matplotlib.figure import Figure

    fig = Figure()
    axs = fig.subplots(2, 1)
    got_fig, got = compare.plot_tracking_errors([dirs["base"], dirs["k2"]], ["a", "b"], axes=axs)
    assert got_fig is fig and list(got) == list(axs) and not fig.legends
    assert compare.plot_estimates([dirs["known"]] * 2, ["a", "b"]) is None
    with pytest.raises(ValueError, match="draws on 4 axes"):
        compare.plot_states([dirs["base"], dirs["k2"]], axes=axs)

