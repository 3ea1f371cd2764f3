"""The ``wallslide`` command line.

Every bad input ends with one line ``wallslide: error: ...`` naming the key and the value, exit
status 2, no traceback, and no output directory created or changed. SIGTERM is handled as Ctrl-C
(clean up, one line, exit status 143; 130 for Ctrl-C). A closed or full standard output is not an
error of the work: it is reported in one line and the exit status is the command's.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import re
import signal
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from ._validate import one_line
from .config import ALL_BUILTIN, BUILTIN, FLIGHT_BUILTIN, ConfigError
from .errors import InputError, OutputError, PluginError, SolverError

EXIT_FAILED = 1  #: the work failed (a run that did not stop within its wall-clock budget)
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM
SEED_LIMIT = 2**63  #: seeds are in [0, 2**63): a TOML integer, and what config.toml records


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"wallslide: error: {message}\n")


_DIGITS = re.compile(r"[0-9]+")


def _integer(name: str, minimum: int, limit: int | None = None) -> Callable[[str], int]:
    """An argparse type: plain ASCII decimal digits (no sign, spaces, underscores or other
    scripts' digits) of a value in [``minimum``, ``limit``), refused in one line naming ``name``."""
    kind = ("a positive integer" if minimum == 1 else "a non-negative integer" if minimum == 0
            else f"an integer of at least {minimum}")

    def parse(text: str) -> int:
        if not _DIGITS.fullmatch(text):
            hint = ""
            try:
                int(text, 10)  # what Python would take: ' 7 ', '+5', '1_000', other scripts' digits
                hint = ", written with the digits 0-9 only (no sign, space or underscore)"
            except ValueError:
                pass
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be {kind}{hint}")
        too_large = argparse.ArgumentTypeError(f"{name} = {_short(text)}: must be below 2**63")
        if limit is not None and len(text.lstrip("0")) > len(str(limit)):
            raise too_large
        try:
            value = int(text, 10)
        except ValueError:  # more digits than int() converts
            raise argparse.ArgumentTypeError(f"{name} = {_short(text)}: is too large") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be {kind}")
        if limit is not None and value >= limit:
            raise too_large
        return value
    return parse


def _short(text: str) -> str:
    return repr(text) if len(text) <= 40 else f"'{text[:20]}...' ({len(text)} digits)"


_seed = _integer("--seed", 0, SEED_LIMIT)


def _rate(text: str) -> float:
    """--rate: a finite number > 0 (Hz)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--rate = {text!r}: must be a number (Hz)") from None
    if not 0.0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"--rate = {text!r}: must be a finite number > 0 (Hz)")
    return value


def _out_path(text: str) -> Path:
    """--out: a path that names something (an empty one would be the current directory)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"--out = {text!r}: must name a file or directory (give --out . for the "
                                         "current directory)")
    return Path(text)


def _solref(text: str) -> tuple[float, float]:
    """--solref: two finite numbers > 0, 'TIMECONST,DAMPRATIO' (s, -)."""
    parts = text.split(",")
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        values = ()
    if len(values) != 2 or not all(0.0 < v < float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"--solref = {text!r}: must be two numbers > 0, TIMECONST,DAMPRATIO (s, -)")
    return values  # type: ignore[return-value]


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", metavar="NAME", help="override controller.type: adaptive, known, module:Class "
                   "or file.py:Class")
    p.add_argument("--gains", metavar="PRESET",
                   help="use this gain preset (certified, paper for the paper's laws; all gains and the "
                        "projection; overrides the file)")
    p.add_argument("--mode", choices=("continuous", "digital"), help="override engine.mode")
    p.add_argument("--rate", type=_rate, metavar="HZ", help="digital mode: the controller's sample rate (overrides "
                                                            "engine.rate)")
    p.add_argument("--seed", type=_seed, help="seed of the initial-state draw (overrides initial.seed)")
    p.add_argument("--sensors", action="store_true", help="digital mode: the controller reads noisy, biased sensors "
                   "([sensors] of the file, or the datasheet defaults; docs/sensors.md)")


def _add_run(sub: Any) -> None:
    p = sub.add_parser("run", help="simulate one scenario and write its outputs")
    p.add_argument("scenario", metavar="SCENARIO_OR_FILE", help=f"a built-in ({', '.join(ALL_BUILTIN)}) or a TOML file")
    _add_common(p)
    p.add_argument("--out", type=_out_path, help="output directory (default: a new out/NAME[-k])")
    p.add_argument("--force", action="store_true", help="replace an existing non-empty --out")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--firmware", type=Path, metavar="DIR", help="digital mode: the controller is the C that "
                   "`wallslide codegen` wrote into DIR, compiled and called at every sample (docs/firmware.md)")


def _add_certify(sub: Any) -> None:
    p = sub.add_parser("certify", help="check a gain set against the stability certificate and report its rate")
    p.add_argument("--gains", default=None, metavar="certified|paper|FILE",
                   help="a preset, or a TOML file with a [gains] table (a scenario file works too); default "
                   "certified (with --scenario: the scenario's own gains, or a preset instead of them)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    p.add_argument("--scenario", metavar="SCENARIO_OR_FILE", help="instead of the gains' certificate: the smallest "
                   "sample rate at which the scenario's digital loop is stable with margin (docs/sampling.md); "
                   "for a run in space, its wall law's gain conditions on the run's envelope "
                   "(docs/controller-3d.md)")
    p.add_argument("--simulate", action="store_true", help="with --scenario: also find the rate below which digital "
                   "runs oscillate, by bisection on simulated runs")


def _add_reproduce(sub: Any) -> None:
    p = sub.add_parser("reproduce", help="run Section 5 with both gain presets and check every claim of the paper")
    p.add_argument("--out", type=_out_path, help="output directory (default: a new out/reproduce[-k])")
    p.add_argument("--force", action="store_true", help="replace an existing non-empty --out")
    p.add_argument("--seeds", type=_integer("--seeds", 1, SEED_LIMIT), default=20,
                   help="initial states per configuration for the spread of each claim (default 20)")
    p.add_argument("--robustness", action="store_true",
                   help="also run the adaptive controller against every friction law and sensor noise level "
                        "(robustness.md, robustness.json)")
    p.add_argument("--robustness-seeds", type=_integer("--robustness-seeds", 1, 1000), default=5, metavar="N",
                   help="initial states per law and scenario of the robustness study (default 5)")


def _add_montecarlo(sub: Any) -> None:
    p = sub.add_parser("montecarlo", help="many runs with random initial states and drawn parameters")
    p.add_argument("scenario", metavar="SCENARIO_OR_FILE", help=f"a built-in ({', '.join(ALL_BUILTIN)}) or a TOML file")
    p.add_argument("--runs", type=_integer("--runs", 1), required=True, help="number of runs")
    p.add_argument("--seed", type=_seed, help="seed of the whole study (default: the scenario's initial.seed)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                   help="draw a configuration key per run: uniform(a,b), normal(mean,std), loguniform(a,b), "
                        "choice(v1,...); e.g. mu0=uniform(0.1,0.45), m=normal(1.0,0.05), controller.model.J=...")
    p.add_argument("--workers", type=_integer("--workers", 1), help="threads (default: all cores; with --cluster: "
                   "per worker process)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run the batches on this dask.distributed scheduler's "
                   "workers, e.g. tcp://host:8786 (extra 'dask'; docs/cluster.md)")
    p.add_argument("--cluster", metavar="local:N", help="run the batches on a Dask cluster of N worker processes "
                   "started on this machine for the study")
    p.add_argument("--scheduler-timeout", type=_integer("--scheduler-timeout", 1), metavar="SECONDS",
                   help="how long the scheduler may take to answer and show a worker (default 10)")
    p.add_argument("--out", type=_out_path, help="output directory (default: a new out/NAME-montecarlo[-k])")
    p.add_argument("--force", action="store_true", help="replace an existing non-empty --out")
    p.add_argument("--replay", type=_integer("--replay", 0), metavar="K",
                   help="write run K's full output (as `wallslide run` would) instead of the study")
    p.add_argument("--controller", metavar="NAME", help="override controller.type: adaptive, known, module:Class "
                   "or file.py:Class")
    p.add_argument("--gains", choices=("certified", "paper"), help="use this gain preset")
    p.add_argument("--mode", choices=("continuous", "digital"), help="override engine.mode")
    p.add_argument("--rate", type=_rate, metavar="HZ", help="digital mode: the controller's sample rate (overrides "
                                                            "engine.rate)")
    p.add_argument("--sensors", action="store_true", help="digital mode: the controller reads noisy, biased sensors "
                   "([sensors] of the file, or the datasheet defaults; docs/sensors.md)")


def _add_animate(sub: Any) -> None:
    p = sub.add_parser("animate", help="draw a run (an output of run, or of montecarlo --replay) as a movie")
    p.add_argument("outdir", metavar="OUTDIR", help="the output directory of `wallslide run` or `montecarlo --replay`")
    p.add_argument("--out", type=_out_path, help="FILE.mp4 (needs ffmpeg) or FILE.gif (default: OUTDIR/animation.mp4 "
                   "when ffmpeg is found, else OUTDIR/animation.gif)")
    p.add_argument("--fps", type=_integer("--fps", 1), default=30, help="frames per second, 1 to 60 (a GIF at most "
                   "50; default 30)")
    p.add_argument("--force", action="store_true", help="replace an existing --out")


def _add_view(sub: Any) -> None:
    p = sub.add_parser("view", help="write one self-contained HTML page (WebGL, no network) that plays a run back "
                       "in 3D: a run in space or the plane's (docs/view.md)")
    p.add_argument("outdir", metavar="OUTDIR", help="the output directory of `wallslide run` or `montecarlo --replay`")
    p.add_argument("--out", type=_out_path, help="FILE.html (default: OUTDIR/view.html)")
    p.add_argument("--max-frames", type=_integer("--max-frames", 2, 10**6), default=None,
                   help="keep at most this many frames: every k-th output row, k = ceil(rows / N), and the last "
                   "(default 3000)")
    p.add_argument("--force", action="store_true", help="replace an existing --out")


def _add_compare(sub: Any) -> None:
    p = sub.add_parser("compare", help="overlay several runs' outputs and tabulate their metrics side by side")
    p.add_argument("dirs", nargs="*", metavar="DIR", help="two or more output directories of `wallslide run` "
                   "or `montecarlo --replay`")
    p.add_argument("--label", action="append", metavar="TEXT", help="the label of each run, once per DIR in order "
                   "(default: what differs between their configurations)")
    p.add_argument("--out", type=_out_path, help="output directory (default: a new out/compare[-k])")
    p.add_argument("--force", action="store_true", help="replace an existing non-empty --out")


def _add_crosscheck(sub: Any) -> None:
    p = sub.add_parser("crosscheck", help="run a scenario in MuJoCo and in the engine and compare them (extra "
                       "'mujoco'; docs/crosscheck.md)")
    p.add_argument("scenario", metavar="SCENARIO_OR_FILE", help=f"a built-in ({', '.join(BUILTIN)}) or a TOML file")
    p.add_argument("--mode", choices=("model", "native"), default="model",
                   help="model: MuJoCo's frictionless contact + the scenario's friction law applied (default); "
                        "native: MuJoCo's own Coulomb contact with friction mu0")
    p.add_argument("--cone", choices=("pyramidal", "elliptic"), help="MuJoCo's friction cone (default pyramidal)")
    p.add_argument("--solref", type=_solref, metavar="TIMECONST,DAMPRATIO",
                   help="MuJoCo's contact softness (default 0.02,1)")
    p.add_argument("--seed", type=_seed, help="seed of the initial-state draw (overrides initial.seed)")
    p.add_argument("--out", type=_out_path, help="output directory (default: a new out/NAME-crosscheck-MODE[-k])")
    p.add_argument("--force", action="store_true", help="replace an existing non-empty --out")


def _add_show(sub: Any) -> None:
    p = sub.add_parser("show", help="print a built-in scenario's TOML file, or with --plugin a plug-in's Python file "
                       "(copy it to start your own)")
    p.add_argument("name", metavar="NAME", nargs="?", help=", ".join(ALL_BUILTIN))
    p.add_argument("--plugin", choices=PLUGIN_TEMPLATES, help="instead of a scenario: a plug-in that runs as it is "
                   "(controller: a PD law with its own gains; docs/controllers.md)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="wallslide", description="Wall-contact sliding control of a 2D caged quadrotor "
                     "(Bai et al.): simulate the paper's scenarios, check its claims, explore.")
    from ._version import __version__

    parser.add_argument("--version", action="version", version=f"wallslide {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    for add in (_add_run, _add_certify, _add_reproduce, _add_montecarlo, _add_animate, _add_view, _add_compare,
                _add_crosscheck):
        add(sub)
    from .codegen.command import add_parser as _add_codegen

    _add_codegen(sub, _add_common, ", ".join(ALL_BUILTIN))
    sub.add_parser("scenarios", help="list the built-in scenarios")
    _add_show(sub)
    p = sub.add_parser("check", help="compile one plug-in with the built-in other parts and run it for 1 s: what it "
                       "is, whether numba compiles it, how the run ends")
    p.add_argument("spec", metavar="PLUGIN_SPEC", help="file.py:Class or module:Class (a controller, friction law or "
                   "actuator), or a built-in part's name")
    return parser


def _fail(message: str) -> NoReturn:
    sys.stderr.write(f"wallslide: error: {one_line(message)}\n")
    raise SystemExit(EXIT_BAD_INPUT)


def _warn(message: str) -> None:
    sys.stderr.write(f"wallslide: warning: {one_line(message)}\n")


def _reserve_out(args: argparse.Namespace, name: str, suffix: str = "") -> Any:
    """Check ``--out`` (or choose the default out/NAME[-k]) and hold it for this process (a context
    manager giving the :class:`~wallslide.outputs.Reservation`) before any work."""
    from .outputs import default_dir_name, reserve_default, reserve_output

    if args.out is None:
        return reserve_default(Path("out") / default_dir_name(name, suffix))
    inputs = (Path(args.scenario),) if getattr(args, "scenario", None) else ()
    return reserve_output(args.out, args.force, inputs)


def _load(args: argparse.Namespace) -> Any:
    from . import config

    return config.load(args.scenario, controller=args.controller, gains=args.gains, mode=args.mode, seed=args.seed,
                       rate=args.rate, sensors=args.sensors or None)


def cmd_run(args: argparse.Namespace) -> int:
    from .engine import simulate
    from .metrics import format_value
    from .outputs import write_run

    scenario = _load(args)
    if scenario.space is not None:
        return _run_space(args, scenario)
    firmware = None
    if args.firmware is not None:
        from .codegen.command import firmware_run

        firmware = firmware_run(args, scenario, _fail)
    if scenario.flight is not None:
        return _run_flight(args, scenario)
    with _reserve_out(args, scenario.name) as res:
        for warning in scenario.gain_warnings:
            _warn(warning)
        result = simulate(scenario) if firmware is None else firmware(scenario)
        summary = write_run(res.path, result, figures=not args.no_figures, reservation=res,
                            extra=None if firmware is None else firmware.record)
    for warning in summary["warnings"][len(scenario.gain_warnings):]:  # what the run itself showed
        _warn(warning)
    out = res.path
    m = summary["metrics"]
    preset = f", gains '{scenario.controller.preset}'" if scenario.controller.preset else ""
    rows = [
        ("scenario", f"{scenario.name} ({scenario.controller.label} controller{preset},"
                     f" {scenario.engine.mode.value} mode, seed {scenario.initial.seed})"),
        ("status", summary["message"]),
        (f"max |y - y_d| settled (after {m['transient']:g} s windows)", format_value(m["max_abs_y_error_settled"], "m")),
        ("max |theta - theta_d| settled", format_value(m["max_abs_theta_error_settled"], "rad")),
    ]
    names = [k[: -len("_settle_time")] for k in m if k.endswith("_settle_time")]
    reached_end = summary["end_time"] >= scenario.duration - 1e-9
    for name in names:  # None: never within tolerance to the end (or not measurable on a run cut short)
        rows.append((f"{name} within {m['tolerance']:g} of mu0 from",
                     format_value(m[f"{name}_settle_time"], "s", missing="never" if reached_end else
                                  "n/a (the run stopped early)")))
    if names:
        rows.append(("final mu0 - estimate", ", ".join(format_value(m[f"{n}_final_error"]) for n in names)))
        rows.append(("max |estimate|", format_value(m["max_abs_estimate"])))
    if type(scenario.plant.actuator).limited:
        rows.append(("time a rotor was saturated", format_value(m["time_rotor_saturated"], "s")))
    rows += [
        ("simulation time", f"{result.compute_seconds * 1e3:.1f} ms, kernel loading included ({summary['engine']['backend']})"),
        ("written to", str(out)),
    ]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    return 0


def _run_space(args: argparse.Namespace, scenario: Any) -> int:
    """``wallslide run`` of a scenario with a [space] table (wallslide.space): the caged quadrotor in space."""
    from .metrics import format_value
    from .space import fly_space
    from .space_report import write_space

    if args.firmware is not None:
        raise ConfigError(f"--firmware: not available for runs in space ([space] scenario {scenario.name!r}) yet")
    with _reserve_out(args, scenario.name) as res:
        for warning in scenario.gain_warnings:
            _warn(warning)
        result = fly_space(scenario)
        summary = write_space(res.path, result, figures=not args.no_figures, reservation=res)
    m = summary["metrics"]
    rows = [("scenario", f"{scenario.name} (space: {len(scenario.space.surfaces)} surface(s), "
                         f"{scenario.space.vehicle.actuator} quad-X, {scenario.engine.mode.value} mode, "
                         f"seed {scenario.initial.seed})"),
            ("status", summary["message"]),
            ("impacts", f"{m['impacts']} ({m['rebounds']} rebounds), releases {m['releases']}"),
            ("time in contact", format_value(m["time_in_contact"], "s")),
            ("max path error settled", format_value(m["max_path_error_settled"], "m", missing="-")),
            ("simulation time", f"{result.compute_seconds * 1e3:.1f} ms, kernel loading included"),
            ("written to", str(res.path))]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    return 0


def _refuse_space(scenario: Any, tool: str) -> None:
    """The tools that take a run follow runs in space in the next issue; until then one line."""
    if getattr(scenario, "space", None) is not None:
        raise ConfigError(f"{tool}: scenario {scenario.name!r} is a run in space ([space]); {tool} takes the plane's "
                          "runs only for now (wallslide run flies it)")


def _run_flight(args: argparse.Namespace, scenario: Any) -> int:
    """``wallslide run`` of a scenario with a [flight] table (wallslide.supervisor)."""
    from .flight import fly
    from .flight_report import write_flight
    from .metrics import format_value

    with _reserve_out(args, scenario.name) as res:
        for warning in scenario.gain_warnings:
            _warn(warning)
        result = fly(scenario)
        summary = write_flight(res.path, result, figures=not args.no_figures, reservation=res)
    m = summary["metrics"]
    rows = [
        ("scenario", f"{scenario.name} (flight: {' -> '.join(summary['flight']['phases'])}; "
                     f"{scenario.controller.label} controller on the wall, {scenario.engine.mode.value} mode, "
                     f"seed {scenario.initial.seed})"),
        ("status", summary["message"]),
        ("impacts", f"{m['impacts']} ({m['rebounds']} rebounds), first at "
                    f"{format_value(m['first_impact_time'], 's', missing='-')}, "
                    f"{format_value(m['first_impact_speed'], 'm/s', missing='-')}"),
        ("contact from", format_value(m["contact_time"], "s", missing="never")),
        ("detached at", format_value(m["detach_time"], "s", missing="never")),
        ("min gap x - r - x_wall", format_value(m["min_gap"], "m")),
        ("max |y - y_d| sliding (settled)", format_value(m["max_abs_y_error_slide_settled"], "m", missing="-")),
    ]
    if "final_gap_error" in m:
        rows.append(("final |gap - distance|", format_value(m["final_gap_error"], "m")))
    rows += [("simulation time", f"{result.compute_seconds * 1e3:.1f} ms, kernel loading included "
                                 f"({summary['engine']['backend']})"), ("written to", str(res.path))]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    return 0


def cmd_certify(args: argparse.Namespace) -> int:
    from .certify import certify, format_certificate
    from .config import load_gains
    from .outputs import dumps_json

    if args.scenario is not None:
        return _certify_sampled(args)
    if args.simulate:
        raise ConfigError("--simulate: applies with --scenario")
    gains = load_gains(args.gains or "certified")
    cert = certify(gains)
    if args.json:
        sys.stdout.write(dumps_json(cert.as_dict()))
    else:
        print(format_certificate(cert))
    return 0 if cert.certified else 1


def _certify_sampled(args: argparse.Namespace) -> int:
    from . import config
    from .outputs import dumps_json
    from .sampling import format_sampled, sampled_certificate, simulated_onset

    if args.gains is not None and args.gains not in ("certified", "paper"):
        raise ConfigError(f"--gains = {args.gains}: with --scenario, a preset (certified, paper) instead of the "
                          "scenario's own gains")
    scenario = config.load(args.scenario, gains=args.gains)
    if scenario.space is not None:
        return _certify_space(args, scenario)
    cert = sampled_certificate(scenario)
    onset = simulated_onset(scenario) if args.simulate else None
    if args.json:
        out = {"sampled_data": cert.as_dict()}
        if onset is not None:
            out["simulated"] = onset.as_dict()
        sys.stdout.write(dumps_json(out))
    else:
        print(format_sampled(cert))
        if onset is not None:
            found = f"{onset.rate:g} Hz" if onset.rate is not None else f"above {onset.high:g} Hz"
            print(f"simulated: digital runs oscillate below {found} (bisection on a {10:g} Hz grid over "
                  f"{len(onset.runs)} runs; the oscillation criterion of docs/sampling.md)")
    return 0 if cert.sufficient else 1


def _certify_space(args: argparse.Namespace, scenario: Any) -> int:
    """``certify --scenario`` of a run in space: its wall law's gain conditions on the run's envelope (the
    sampled-data rate certificate is the plane's alone for now)."""
    from .outputs import dumps_json
    from .space_certificate import format_space_certificate, space_certificate

    if args.simulate:
        raise ConfigError(f"--simulate: the sampled-data rate of a run in space ([space] scenario {scenario.name!r}) "
                          "is not certified yet; without --simulate: its wall law's gain conditions")
    cert = space_certificate(scenario)
    if args.json:
        sys.stdout.write(dumps_json({"space": cert.as_dict()}))
    else:
        print(format_space_certificate(scenario, cert))
    return 0 if cert.certified else 1


def cmd_reproduce(args: argparse.Namespace) -> int:
    from ._resources import check_memory
    from .reproduce import estimate_memory, reproduce

    check_memory(f"--seeds = {args.seeds}", estimate_memory(args.seeds))
    from .outputs import atomic_dir
    from .report import _fmt, write_reproduction

    with _reserve_out(args, "reproduce") as res:
        rep = reproduce(n_seeds=args.seeds)
        rob = None
        if args.robustness:
            from .robustness import robustness

            rob = robustness(n_seeds=args.robustness_seeds)
        command = "wallslide reproduce" + (f" --seeds {args.seeds}" if args.seeds != 20 else "")
        with atomic_dir(res.path, reservation=res) as tmp:
            write_reproduction(rep, tmp, command)
            if rob is not None:
                from .robustness import write_robustness

                write_robustness(rob, tmp)
    out = res.path
    width = max(len(c["id"]) for c in rep.claims)
    print(f"{'claim':<{width}}  {'gains':<9}  {'(15)':<7}  result  measured (seed 1)   seeds passing")
    for c in rep.claims:
        print(f"{c['id']:<{width}}  {c['preset']:<9}  {c['estimator_form']:<7}  {'PASS' if c['passed'] else 'FAIL'}"
              f"    {_fmt(c['measured'], c['unit']):<18}  {c['seeds']['passed']}/{c['seeds']['n']}")
    print(f"report: {out / 'report.html'} (and report.md, claims.json, figures)")
    if rob is not None:
        print(f"robustness against {len(rob.laws) - len(rob.sensor_levels)} friction laws and "
              f"{len(rob.sensor_levels)} sensor noise levels: {out / 'robustness.md'}")
        for c in rob.cells:
            print(f"  {c.law:<17} {c.scenario:<10} holds {c.holds}/{c.runs}  "
                  + ", ".join(f"{k} {v}" for k, v in sorted(c.status_counts.items())))
    return 0


def cmd_montecarlo(args: argparse.Namespace) -> int:
    import contextlib

    from . import config
    from ._jit import set_threads
    from .cluster import cluster_options, connect
    from .montecarlo import check_study, parse_vary
    from .outputs import write_montecarlo

    cluster = cluster_options(args.scheduler, args.cluster, args.workers, args.scheduler_timeout, args.replay)
    scenario = config.load(args.scenario, controller=args.controller, gains=args.gains, mode=args.mode, rate=args.rate,
                           sensors=args.sensors or None)
    seed = scenario.initial.seed if args.seed is None else args.seed
    base_doc = config.scenario_to_dict(scenario)
    varies = [parse_vary(text, base_doc) for text in args.vary]
    keys = [v.key for v in varies]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"--vary: the key {next(k for k in keys if keys.count(k) > 1)} is given twice")
    if args.workers is not None and cluster is None:
        set_threads(args.workers)
    if args.replay is not None:
        return _replay(args, scenario, base_doc, varies, seed)
    check_study(scenario, args.runs, args.out, len(varies))
    tty = sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        if tty:
            bar = "#" * int(30 * done / total)
            sys.stderr.write(f"\rmontecarlo: [{bar:<30}] {done}/{total} runs")
            if done == total:
                sys.stderr.write("\n")
            sys.stderr.flush()

    with _reserve_out(args, scenario.name, "-montecarlo") as res, (
            connect(cluster) if cluster else contextlib.nullcontext()) as on_cluster:
        command = "wallslide montecarlo " + " ".join(
            [args.scenario, f"--runs {args.runs}", f"--seed {seed}"] + [f"--vary '{v.text}'" for v in varies]
            + [f"--{k} {getattr(args, k)}" for k in ("controller", "gains", "mode", "rate") if getattr(args, k)]
            + (["--sensors"] if args.sensors else []))
        mc, summary = write_montecarlo(res.path, scenario, args.runs, seed, varies, command, progress=progress,
                                       map_chunks=on_cluster, reservation=res)
        elapsed = mc.seconds
    out = res.path
    counts = ", ".join(f"{k} {v}" for k, v in summary["status_counts"].items())
    y = summary["metrics"].get("max_abs_y_error_settled", {})
    print(f"{args.runs} runs of {scenario.name} in {elapsed:.2f} s: {counts}")
    if on_cluster is not None:
        print(f"on {on_cluster.describe()}")
    if scenario.space is not None:
        _print_space_study(summary)
        print(f"written to {out}")
        return 0
    if scenario.flight is not None:
        _print_flight_study(summary)
        print(f"written to {out}")
        return 0
    if "median" in y:
        print(f"max |y - y_d| settled (outside {summary['transient']:g} s after the start and each join): "
              f"median {y['median']:.4g} m, 95 % {y['q95']:.4g} m, worst {y['max']:.4g} m")
    for name in (f"{e}_settle_time" for e in mc.estimate_names):
        q = summary["metrics"][name]
        settled = q["n"] - q["n_missing"]
        text = f"median {q['median']:.3g} s, 95 % {q['q95']:.3g} s" if settled else "-"
        print(f"{name}: {settled}/{q['n']} runs settle; {text}")
    print(f"written to {out}")
    return 0


def _replay(args: argparse.Namespace, scenario: Any, base_doc: dict[str, Any], varies: list[Any], seed: int) -> int:
    """``montecarlo --replay K``: run K of the study, written as ``wallslide run`` writes its kind of run."""
    from .montecarlo import build_run
    from .outputs import write_run

    if args.replay >= args.runs:
        raise ConfigError(f"--replay = {args.replay}: the study has runs 0 to {args.runs - 1}")
    run, drawn = build_run(base_doc, varies, seed, args.replay)
    with _reserve_out(args, scenario.name, f"-run-{args.replay}") as res:
        if run.space is not None:
            from .space import fly_space
            from .space_report import write_space

            summary = write_space(res.path, fly_space(run), reservation=res)
        elif run.flight is not None:
            from .flight import fly
            from .flight_report import write_flight

            summary = write_flight(res.path, fly(run), reservation=res)
        else:
            from .engine import simulate

            summary = write_run(res.path, simulate(run), reservation=res)
    print(f"run {args.replay} of the study (seed {run.initial.seed}"
          + "".join(f", {v.key} = {x!r}" for v, x in zip(varies, drawn)) + f"): {summary['message']}")
    print(f"written to {res.path}")
    return 0


def _quantiles(m: dict[str, Any], unit: str, digits: int = 3) -> str:
    """A metric's quantiles of summary.json (:func:`wallslide.montecarlo.quantile_summary`) in one phrase."""
    if m.get("median") is None:
        return f"- (none of {m['n']} runs)"
    return (f"median {m['median']:.{digits}g} {unit}, 95 % {m['q95']:.{digits}g} {unit}, worst {m['max']:.{digits}g} "
            f"{unit}" + (f" ({m['n'] - m['n_missing']} of {m['n']} runs)" if m["n_missing"] else ""))


def _print_space_study(summary: dict[str, Any]) -> None:
    """The console lines of a study of runs in space (summary.json's quantiles: docs/space.md)."""
    q = summary["metrics"]
    print(f"impacts: median {q['impacts']['median']:g}, max {q['impacts']['max']:g}; releases: max "
          f"{q['releases']['max']:g}")
    for name, label, unit in (("first_impact_speed", "first impact speed", "m/s"),
                              ("time_in_contact", "time in contact", "s"),
                              ("peak_normal_force", "peak normal force", "N"),
                              ("max_path_error_settled", "max path error (settled)", "m")):
        print(f"{label}: {_quantiles(q[name], unit)}")


def _print_flight_study(summary: dict[str, Any]) -> None:
    """The console lines of a flight study (summary.json's quantiles: docs/flight.md)."""
    q = summary["metrics"]

    def quantiles(name: str, unit: str, digits: int = 3) -> str:
        return _quantiles(q[name], unit, digits)
    print(f"reached the end: {summary['reached_end']} of {summary['runs']}; min gap: worst {q['min_gap']['min']:.3g} m; "
          f"impacts: median {q['impacts']['median']:g}, max {q['impacts']['max']:g}")
    for name, label, unit in (("first_impact_speed", "first impact speed", "m/s"),
                              ("contact_time", "contact from", "s"), ("time_in_contact", "time in contact", "s"),
                              ("peak_normal_force", "peak normal force", "N"),
                              ("max_abs_y_error_slide_settled", "max |y - y_d| sliding (settled)", "m")):
        print(f"{label}: {quantiles(name, unit)}")


def cmd_animate(args: argparse.Namespace) -> int:
    from . import animate
    from .rundir import read_run_dir

    run = Path(args.outdir) if animate.space_dir(args.outdir) is not None else read_run_dir(args.outdir)
    found = animate.ffmpeg_available()
    out = args.out if args.out is not None else Path(args.outdir) / f"animation.{'mp4' if found else 'gif'}"
    fmt = animate.format_of(out)
    why = ("ffmpeg found" if found else "ffmpeg not found; install it for MP4") if args.out is None else "as --out asks"
    info = animate.write_animation(run, out, args.fps, force=args.force, fmt=fmt, started=lambda f, w, k: print(
        f"animate: {f.upper()} through {w} ({why}): {k} frames at {args.fps} fps", flush=True))
    print(f"wrote {out} ({info.frames} frames, {info.size[0]} x {info.size[1]} px, {info.seconds:.1f} s)")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from .viewer import MAX_FRAMES, write_view

    out = write_view(Path(args.outdir), args.out, force=args.force,
                     max_frames=MAX_FRAMES if args.max_frames is None else args.max_frames)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB; open it in a browser)")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from .compare import compare_runs, format_table, write_comparison
    from .outputs import atomic_dir, reserve_default, reserve_output
    from .rundir import read_run_dir

    if len(args.dirs) < 2:
        raise ConfigError(f"compare needs at least 2 output directories, got {len(args.dirs)}")
    if args.label is not None and len(args.label) != len(args.dirs):
        raise ConfigError(f"--label is given {len(args.label)} times for {len(args.dirs)} directories: once per DIR")
    runs = [read_run_dir(d, "DIR") for d in args.dirs]
    inputs = tuple(Path(d) / "trajectory.csv" for d in args.dirs)
    with (reserve_default(Path("out") / "compare") if args.out is None
          else reserve_output(args.out, args.force, inputs)) as res:
        cmp = compare_runs(runs, labels=args.label)
        with atomic_dir(res.path, reservation=res) as tmp:
            write_comparison(cmp, tmp)
    print(format_table(cmp))
    print(f"written to {res.path}")
    return 0
def cmd_crosscheck(args: argparse.Namespace) -> int:
    from . import config
    from .crosscheck import crosscheck, format_report, model_xml, options_for, require_mujoco, write_crosscheck

    require_mujoco()
    scenario = config.load(args.scenario, seed=args.seed)
    _refuse_space(scenario, "crosscheck")
    options = options_for(args.cone, args.solref)
    model_xml(scenario, args.mode, options)  # its checks (e.g. solref against the time step), before --out
    with _reserve_out(args, scenario.name, f"-crosscheck-{args.mode}") as res:
        check = crosscheck(scenario, args.mode, options)
        write_crosscheck(res.path, check, reservation=res)
    print(format_report(check))
    for warning in check.warnings:  # the engine's side limit-cycles (docs/sampling.md)
        _warn(warning)
    print(f"written to {res.path} (crosscheck.png, differences.csv, model.xml, config.toml, summary.json, "
          "trajectories.csv)")
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    from .config import builtin_summary

    for name in BUILTIN:
        print(f"{name:<13} {builtin_summary(name)}")
    for name in FLIGHT_BUILTIN:  # flights: free flight, impact, contact (docs/flight.md)
        print(f"{name:<13} (flight) {builtin_summary(name)}")
    from .config import SPACE_BUILTIN

    for name in SPACE_BUILTIN:  # the caged quadrotor in space (docs/space.md)
        print(f"{name:<13} (space) {builtin_summary(name)}")
    return 0


#: what ``wallslide show --plugin KIND`` prints (:mod:`wallslide.templates`)
PLUGIN_TEMPLATES = ("controller",)


def cmd_show(args: argparse.Namespace) -> int:
    from .config import builtin_text

    if (args.name is None) == (args.plugin is None):
        _fail("show needs a scenario NAME or --plugin KIND, not both" if args.name else
              f"show needs a scenario NAME ({', '.join(ALL_BUILTIN)}) or --plugin {{{','.join(PLUGIN_TEMPLATES)}}}")
    if args.plugin is not None:
        from .templates import plugin_template

        sys.stdout.write(plugin_template(args.plugin))
        return 0
    sys.stdout.write(builtin_text(args.name))
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from .plugin_check import report

    status, lines = report(args.spec)  # a spec that names no plug-in: PluginError, one line, exit 2
    print("\n".join(lines))
    return status


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "run": cmd_run, "certify": cmd_certify, "reproduce": cmd_reproduce, "montecarlo": cmd_montecarlo, "scenarios": cmd_scenarios, "show": cmd_show,
    "check": cmd_check,
    "animate": cmd_animate, "view": cmd_view, "compare": cmd_compare,
    "crosscheck": cmd_crosscheck, "codegen": lambda args: _codegen(args),
}


def _codegen(args: argparse.Namespace) -> int:
    from .codegen.command import cmd_codegen

    return cmd_codegen(args, _load, _reserve_out, _fail)


def _notice(message: Any, category: Any, filename: str, lineno: int, file: Any = None, line: Any = None) -> None:
    """Library warnings (e.g. a plug-in running as plain Python) as one line on stderr."""
    from .engine import PythonFallbackWarning

    if issubclass(category, PythonFallbackWarning):  # its first line, then numba's text if asked for (verbose)
        first, _, rest = str(message).partition("\n")
        sys.stderr.write(f"wallslide: notice: {one_line(first)}\n" + (rest.rstrip() + "\n" if rest.strip() else ""))
        return
    sys.stderr.write(f"wallslide: warning: {one_line(str(message))}\n")


#: ``WALLSLIDE_COMPILE_NOTICE``: 1 always shows "compiling kernels for ..." on stderr, 0 never; unset: on a terminal
COMPILE_NOTICE_ENV = "WALLSLIDE_COMPILE_NOTICE"


@contextlib.contextmanager
def _compile_notices() -> Any:
    """For one command: the engine's "compiling kernels for ... (first time, about N s)" (the logger
    ``wallslide.engine.kernels``) as a line on stderr, when stderr is a terminal (or ``WALLSLIDE_COMPILE_NOTICE=1``),
    so that a first run does not look hung; not in pipes and logs, whose lines scripts read."""
    import logging

    wanted = os.environ.get(COMPILE_NOTICE_ENV, "").strip()
    show = wanted not in ("", "0") or (wanted == "" and _isatty(sys.stderr))
    if not show:
        yield
        return
    logger = logging.getLogger("wallslide.engine.kernels")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("wallslide: %(message)s"))
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt so that every clean-up runs."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated()


class _GuardedStdout:
    """Standard output that records its first write error (EPIPE, ENOSPC, EBADF, ...) instead of
    raising it in the middle of a command whose work is done: see :func:`main`."""

    def __init__(self, stream: Any) -> None:
        self.stream = stream
        self.error: OSError | None = None
        self.command: str | None = None

    def write(self, text: str) -> int:
        if self.error is None:
            try:
                self.stream.write(text)
            except OSError as err:
                self.error = err
        return len(text)

    def flush(self) -> None:
        if self.error is None:
            try:
                self.stream.flush()
            except OSError as err:
                self.error = err

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


def _ensure_standard_fds() -> None:
    """A closed stdin, stdout or stderr is opened on /dev/null, so that no file of ours gets its
    number (and what is printed goes nowhere instead of into it)."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
    if sys.stdout is None:
        sys.stdout = open(os.devnull, "w", encoding="utf-8")
    if sys.stderr is None:
        sys.stderr = open(os.devnull, "w", encoding="utf-8")


def main(argv: Sequence[str] | None = None) -> int:
    _ensure_standard_fds()
    in_main_thread = _is_main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if in_main_thread else None
    guard = _GuardedStdout(sys.stdout)
    sys.stdout = guard  # type: ignore[assignment]
    status: int | None = None
    try:
        status = _main(argv, guard)
    finally:  # also after SystemExit (--help, --version, errors)
        guard.flush()
        sys.stdout = guard.stream
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous)
        if guard.error is not None:
            _stdout_failed(guard, status)
    _exit_at_once(status, program=argv is None)
    return status


def _exit_at_once(status: int | None, program: bool) -> None:
    """End the process now, once every clean-up has run (the output's lock and temporaries are gone),
    when a kernel was left running after a stop request (a plug-in part that loops inside one call: see
    :mod:`wallslide.engine.stop`; it would keep the process alive or crash its shutdown), or when the
    command itself (``program``: the process's own command line) was interrupted: the interpreter's
    shutdown with numba loaded takes a second or more, and Ctrl-C must answer within one."""
    stop = sys.modules.get("wallslide.engine.stop")
    stuck = stop is not None and bool(stop.stuck_kernels())
    if not stuck and not (program and status in (EXIT_INTERRUPTED, EXIT_TERMINATED)):
        return
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    os._exit(EXIT_INTERRUPTED if status is None else status)


def _stdout_failed(guard: _GuardedStdout, status: int | None) -> None:
    real = sys.__stdout__
    if real is not None and guard.stream is real:  # nothing more may reach it, not even at exit
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, real.fileno())
            os.close(null)
        except (OSError, ValueError):
            pass
    assert guard.error is not None
    if guard.error.errno != errno.EPIPE:  # e.g. `wallslide show sine | head`: stop quietly
        written = status == 0 and guard.command in ("run", "reproduce", "montecarlo", "animate", "compare",
                                                     "crosscheck")
        sys.stderr.write(f"wallslide: warning: could not write to standard output ({guard.error.strerror})"
                         + ("; the outputs are written" if written else "") + "\n")


def _is_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _main(argv: Sequence[str] | None, guard: _GuardedStdout) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    guard.command = args.command
    if args.command is None:
        _fail(f"a command is needed: one of {', '.join(COMMANDS)} (see wallslide --help)")
    try:
        with warnings.catch_warnings():  # library warnings as one line each, for this command only
            from .engine import PythonFallbackWarning

            warnings.showwarning = _notice
            warnings.simplefilter("default", PythonFallbackWarning)  # shown even under PYTHONWARNINGS=ignore
            with _compile_notices():
                return COMMANDS[args.command](args)
    except (InputError, PluginError, OutputError) as err:  # the file, the argument, the plug-in, the disk
        _fail(str(err))
    except SolverError as err:  # a run that would not stop within its wall-clock budget: one line
        sys.stderr.write(f"wallslide: error: {err}\n")
        return EXIT_FAILED
    except Terminated:
        sys.stderr.write("wallslide: terminated (SIGTERM)\n")
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        sys.stderr.write("wallslide: interrupted\n")
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
