"""The package's exceptions, by what went wrong.

::

    WallslideError                      anything this package raises on purpose
    +-- InputError (ValueError)         the user's input: a file, a setting, an argument
    |   +-- ParameterError              a model parameter out of its range (key, value, reason)
    |   +-- ConfigError                 a scenario or gains file, a command-line setting
    |       (CompareError, ClusterError, AnimationError: a request of one command)
    +-- PluginError (ValueError)        a plug-in that cannot be found, imported, or breaks its protocol
    +-- OutputError                     the disk: an output directory that cannot be, or was not, written
    |   +-- OutputBusy, OutputExists
    +-- SolverError (RuntimeError)      the engine: a kernel that did not stop when asked (KernelStuck)

Numerical trouble inside a run (a NaN, a step size under ``min_step``, a broken assumption of the
model) is not raised: it is the run's ``status`` (:mod:`wallslide.layout`), so a batch of runs
goes on past one bad run.

The input and plug-in errors subclass ``ValueError``, as they did before this module gathered
them, so ``except ValueError`` still catches a bad file. An :class:`OutputError` is no
``ValueError``: a directory that cannot be written is not a bad value. On the command line each is
one line, ``wallslide: error: ...``, with exit status 2 (:mod:`wallslide.cli`); a
:class:`SolverError` exits with status 1.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ConfigError", "ConfigWarning", "InputError", "KernelStuck", "OutputBusy", "OutputError", "OutputExists",
           "ParameterError", "PluginError", "SolverError", "WallslideError"]


class WallslideError(Exception):
    """Base of every exception this package raises on purpose; ``str(err)`` is one line."""


class InputError(WallslideError, ValueError):
    """An input that cannot be used: a file, a setting, an argument (the user can fix it)."""


class ParameterError(InputError):
    """A parameter with a value the model cannot accept.

    ``key`` is the parameter's name (the configuration layer prefixes its section, e.g.
    ``vehicle.m``), ``value`` the rejected value and ``reason`` a short explanation.
    """

    def __init__(self, key: str, value: Any, reason: str) -> None:
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"{key} = {value!r}: {reason}")

    def with_prefix(self, prefix: str) -> "ParameterError":
        """The same error with ``prefix.`` in front of the key."""
        return ParameterError(f"{prefix}.{self.key}" if prefix else self.key, self.value, self.reason)


class ConfigError(InputError):
    """A scenario file or setting that cannot be used. ``str(err)`` is the one-line explanation."""


class ConfigWarning(UserWarning):
    """A key of a scenario file that is ignored (it belongs to another part than the one the file names)."""


class PluginError(WallslideError, ValueError):
    """A plug-in that cannot be found, imported, or does not follow its protocol (one line)."""


class OutputError(WallslideError):
    """An output directory that cannot be, or could not be, written. ``str(err)`` is one line."""


class OutputBusy(OutputError):
    """Another process is writing the same output directory (it holds the lock beside it)."""


class OutputExists(OutputError):
    """The output directory exists and is not empty, and ``force`` was not given."""


class SolverError(WallslideError, RuntimeError):
    """The engine could not carry a run through (not a numerical status: those are the run's ``status``)."""


class KernelStuck(SolverError):
    """A compiled kernel did not return after its stop flag was set: a part loops inside one call."""
