"""The exceptions by what went wrong (wallslide.errors): input, plug-in, output, solver."""

from __future__ import annotations

from pathlib import Path

import pytest

import wallslide as ws
from wallslide import cli, config, errors
from wallslide.outputs import OutputExists, reserve_output


def test_the_hierarchy_says_what_went_wrong() -> None:
    # input: still a ValueError, as users catch it
    for cls in (errors.ConfigError, errors.ParameterError, errors.PluginError):
        assert issubclass(cls, ValueError) and issubclass(cls, errors.WallslideError), cls
    assert issubclass(errors.ConfigError, errors.InputError)
    assert issubclass(errors.ParameterError, errors.InputError)
    # output: the disk, not a bad value
    for cls in (errors.OutputError, errors.OutputBusy, errors.OutputExists):
        assert not issubclass(cls, ValueError) and not issubclass(cls, errors.ConfigError), cls
        assert issubclass(cls, errors.OutputError) and issubclass(cls, errors.WallslideError)
    # solver: the engine
    assert issubclass(errors.KernelStuck, errors.SolverError) and issubclass(errors.SolverError, RuntimeError)
    assert not issubclass(errors.SolverError, ValueError)


def test_every_module_raises_the_one_class() -> None:
    from wallslide import _outdir, _validate, plugins
    from wallslide.engine import stop

    assert config.ConfigError is ws.ConfigError is errors.ConfigError
    assert config.ConfigWarning is errors.ConfigWarning
    assert _validate.ParameterError is ws.ParameterError is errors.ParameterError
    assert plugins.PluginError is ws.PluginError is errors.PluginError
    assert _outdir.OutputError is ws.OutputError is errors.OutputError
    assert stop.KernelStuck is errors.KernelStuck
    from wallslide.animate import AnimationError
    from wallslide.cluster import ClusterError
    from wallslide.compare import CompareError

    for cls in (AnimationError, ClusterError, CompareError):  # a command's request: input
        assert issubclass(cls, errors.ConfigError), cls


def test_an_output_error_is_not_caught_as_a_bad_value(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "precious").write_text("keep", encoding="utf-8")
    with pytest.raises(OutputExists) as info:
        with reserve_output(out, force=False):
            pass  # pragma: no cover - refused before
    assert not isinstance(info.value, ValueError)
    assert (out / "precious").read_text(encoding="utf-8") == "keep"


def test_the_command_line_gives_one_line_and_status_2_for_input_and_output(tmp_path: Path,
                                                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "precious").write_text("keep", encoding="utf-8")
    with pytest.raises(SystemExit) as info:  # the disk: refused before any work
        cli.main(["run", "sine", "--out", str(out)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.startswith("wallslide: error: ") and err.count("\n") == 1, err
    assert "precious" not in err and (out / "precious").read_text(encoding="utf-8") == "keep"
    bad = tmp_path / "bad.toml"
    bad.write_text(config.builtin_text("sine").replace("m = 1.0", "m = -1.0", 1), encoding="utf-8")
    with pytest.raises(SystemExit) as info:  # the input
        cli.main(["run", str(bad), "--out", str(tmp_path / "o2")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err == "wallslide: error: vehicle.m = -1.0: must lie in [1e-06, 1e+06] kg\n", err
    assert not (tmp_path / "o2").exists()
