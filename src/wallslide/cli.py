"""The ``wallslide`` command line.

Every bad input ends with one line ``wallslide: error: ...`` naming the key and the value, exit
status 2, no traceback, and no output directory created or changed.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from .config import BUILTIN, ConfigError
from .plugins import PluginError

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"wallslide: error: {message}\n")


def _integer(name: str, minimum: int) -> Callable[[str], int]:
    """An argparse type: a decimal integer >= ``minimum``, refused in one line naming ``name``."""
    kind = "a positive integer" if minimum == 1 else "a non-negative integer"

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be {kind}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} = {text!r}: must be {kind}")
        return value
    return parse


_seed = _integer("--seed", 0)


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", metavar="NAME", help="override controller.type: adaptive, known, module:Class "
                   "or file.py:Class")
    p.add_argument("--gains", metavar="PRESET",
                   help="use this gain preset (certified, paper for the paper's laws; all gains and the "
                        "projection; overrides the file)")
    p.add_argument("--mode", choices=("continuous", "digital"), help="override engine.mode")
    p.add_argument("--seed", type=_seed, help="seed of the initial-state draw (overrides initial.seed)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="wallslide", description="Wall-contact sliding control of a 2D caged quadrotor "
                     "(Bai et al.): simulate the paper's scenarios, check its claims, explore.")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"wallslide {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("run", help="simulate one scenario and write its outputs")
    p.add_argument("scenario", metavar="SCENARIO_OR_FILE", help=f"a built-in ({', '.join(BUILTIN)}) or a TOML file")
    _add_common(p)
    p.add_argument("--out", type=Path, help="output directory (default: a new out/NAME[-k])")
    p.add_argument("--force", action="store_true", help="replace an existing non-empty --out")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")

    p = sub.add_parser("certify", help="check a gain set against the stability certificate and report its rate")
    p.add_argument("--gains", default="certified", metavar="certified|paper|FILE",
                   help="a preset, or a TOML file with a [gains] table (a scenario file works too)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the report")

    p = sub.add_parser("reproduce", help="run Section 5 with both gain presets and check every claim of the paper")
    p.add_argument("--out", type=Path, help="output directory (default: a new out/reproduce[-k])")
    p.add_argument("--force", action="store_true", help="replace an existing non-empty --out")
    p.add_argument("--seeds", type=_integer("--seeds", 1), default=20,
                   help="initial states per configuration for the spread of each claim (default 20)")

    p = sub.add_parser("montecarlo", help="many runs with random initial states and drawn parameters")
    p.add_argument("scenario", metavar="SCENARIO_OR_FILE", help=f"a built-in ({', '.join(BUILTIN)}) or a TOML file")
    p.add_argument("--runs", type=_integer("--runs", 1), required=True, help="number of runs")
    p.add_argument("--seed", type=_seed, help="seed of the whole study (default: the scenario's initial.seed)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                   help="draw a configuration key per run: uniform(a,b), normal(mean,std), loguniform(a,b), "
                        "choice(v1,...); e.g. mu0=uniform(0.1,0.45), m=normal(1.0,0.05), controller.model.J=...")
    p.add_argument("--workers", type=_integer("--workers", 1), help="threads (default: all cores)")
    p.add_argument("--out", type=Path, help="output directory (default: a new out/NAME-montecarlo[-k])")
    p.add_argument("--force", action="store_true", help="replace an existing non-empty --out")
    p.add_argument("--replay", type=_integer("--replay", 0), metavar="K",
                   help="write run K's full output (as `wallslide run` would) instead of the study")
    p.add_argument("--controller", metavar="NAME", help="override controller.type: adaptive, known, module:Class "
                   "or file.py:Class")
    p.add_argument("--gains", choices=("certified", "paper"), help="use this gain preset")
    p.add_argument("--mode", choices=("continuous", "digital"), help="override engine.mode")

    sub.add_parser("scenarios", help="list the built-in scenarios")
    p = sub.add_parser("show", help="print a built-in scenario's TOML file (copy it to start your own)")
    p.add_argument("name", metavar="NAME", help=", ".join(BUILTIN))
    return parser


def _fail(message: str) -> NoReturn:
    sys.stderr.write(f"wallslide: error: {message}\n")
    raise SystemExit(EXIT_BAD_INPUT)


def _warn(message: str) -> None:
    sys.stderr.write(f"wallslide: warning: {message}\n")


def _resolve_out(args: argparse.Namespace, default_name: str) -> Path:
    from .outputs import check_output_dir, default_dir_name, fresh_default_dir

    if args.out is None:
        out = fresh_default_dir(Path("out") / default_dir_name(default_name))
        check_output_dir(out, False)
        return out
    inputs = (Path(args.scenario),) if getattr(args, "scenario", None) else ()
    check_output_dir(args.out, args.force, inputs)
    return args.out


def _load(args: argparse.Namespace) -> Any:
    from . import config

    return config.load(args.scenario, controller=args.controller, gains=args.gains, mode=args.mode, seed=args.seed)


def cmd_run(args: argparse.Namespace) -> int:
    from .engine import simulate
    from .metrics import format_value
    from .outputs import write_run

    scenario = _load(args)
    out = _resolve_out(args, scenario.name)
    for warning in scenario.gain_warnings:
        _warn(warning)
    result = simulate(scenario)
    summary = write_run(out, result, figures=not args.no_figures)
    m = summary["metrics"]
    preset = f", gains '{scenario.controller.preset}'" if scenario.controller.preset else ""
    rows = [
        ("scenario", f"{scenario.name} ({scenario.controller.label} controller{preset},"
                     f" {scenario.engine.mode.value} mode, seed {scenario.initial.seed})"),
        ("status", summary["message"]),
        (f"max |y - y_d| after {m['transient']:g} s", format_value(m["max_abs_y_error"], "m")),
        (f"max |theta - theta_d| after {m['transient']:g} s", format_value(m["max_abs_theta_error"], "rad")),
    ]
    names = [k[: -len("_settle_time")] for k in m if k.endswith("_settle_time")]
    for name in names:
        rows.append((f"{name} within {m['tolerance']:g} of mu0 from", format_value(m[f"{name}_settle_time"], "s")))
    if names:
        rows.append(("final mu0 - estimate", ", ".join(format_value(m[f"{n}_final_error"]) for n in names)))
        rows.append(("max |estimate|", format_value(m["max_abs_estimate"])))
    rows += [
        ("simulation time", f"{result.compute_seconds * 1e3:.1f} ms, kernel loading included ({summary['engine']['backend']})"),
        ("written to", str(out)),
    ]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    return 0


def cmd_certify(args: argparse.Namespace) -> int:
    import json

    from .certify import certify, format_certificate
    from .config import load_gains

    gains = load_gains(args.gains)
    cert = certify(gains)
    if args.json:
        print(json.dumps(cert.as_dict(), indent=2))
    else:
        print(format_certificate(cert))
    return 0 if cert.certified else 1


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .outputs import atomic_dir
    from .report import _fmt, write_reproduction
    from .reproduce import reproduce

    out = _resolve_out(args, "reproduce")
    rep = reproduce(n_seeds=args.seeds)
    command = "wallslide reproduce" + (f" --seeds {args.seeds}" if args.seeds != 20 else "")
    with atomic_dir(out) as tmp:
        write_reproduction(rep, tmp, command)
    width = max(len(c["id"]) for c in rep.claims)
    print(f"{'claim':<{width}}  {'gains':<9}  {'(15)':<7}  result  measured (seed 1)   seeds passing")
    for c in rep.claims:
        print(f"{c['id']:<{width}}  {c['preset']:<9}  {c['estimator_form']:<7}  {'PASS' if c['passed'] else 'FAIL'}"
              f"    {_fmt(c['measured'], c['unit']):<18}  {c['seeds']['passed']}/{c['seeds']['n']}")
    print(f"report: {out / 'report.html'} (and report.md, claims.json, figures)")
    return 0


def cmd_montecarlo(args: argparse.Namespace) -> int:
    import time

    from . import config
    from ._jit import set_threads
    from .montecarlo import build_run, parse_vary, run_montecarlo
    from .outputs import write_montecarlo, write_run

    scenario = config.load(args.scenario, controller=args.controller, gains=args.gains, mode=args.mode)
    seed = scenario.initial.seed if args.seed is None else args.seed
    base_doc = config.scenario_to_dict(scenario)
    varies = [parse_vary(text, base_doc) for text in args.vary]
    keys = [v.key for v in varies]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"--vary: the key {next(k for k in keys if keys.count(k) > 1)} is given twice")
    if args.workers is not None:
        set_threads(args.workers)
    if args.replay is not None:
        if args.replay >= args.runs:
            raise ConfigError(f"--replay = {args.replay}: the study has runs 0 to {args.runs - 1}")
        run, drawn = build_run(base_doc, varies, seed, args.replay)
        out = _resolve_out(args, f"{scenario.name}-run-{args.replay}")
        from .engine import simulate

        summary = write_run(out, simulate(run))
        print(f"run {args.replay} of the study (seed {run.initial.seed}"
              + "".join(f", {k} = {x!r}" for k, x in zip(keys, drawn)) + f"): {summary['message']}")
        print(f"written to {out}")
        return 0
    out = _resolve_out(args, f"{scenario.name}-montecarlo")
    tty = sys.stderr.isatty()

    def progress(done: int, total: int) -> None:
        if tty:
            bar = "#" * int(30 * done / total)
            sys.stderr.write(f"\rmontecarlo: [{bar:<30}] {done}/{total} runs")
            if done == total:
                sys.stderr.write("\n")
            sys.stderr.flush()

    start = time.perf_counter()
    mc = run_montecarlo(scenario, args.runs, seed, varies, progress)
    elapsed = time.perf_counter() - start
    command = "wallslide montecarlo " + " ".join(
        [args.scenario, f"--runs {args.runs}", f"--seed {seed}"] + [f"--vary '{v.text}'" for v in varies]
        + [f"--{k} {getattr(args, k)}" for k in ("controller", "gains", "mode") if getattr(args, k)])
    summary = write_montecarlo(out, mc, command)
    counts = ", ".join(f"{k} {v}" for k, v in summary["status_counts"].items())
    y = summary["metrics"]["max_abs_y_error"]
    print(f"{args.runs} runs of {scenario.name} in {elapsed:.2f} s: {counts}")
    if "median" in y:
        print(f"max |y - y_d| after {summary['transient']:g} s: median {y['median']:.4g} m, 95 % {y['q95']:.4g} m, "
              f"worst {y['max']:.4g} m")
    for name in (f"{e}_settle_time" for e in mc.estimate_names):
        q = summary["metrics"][name]
        settled = q["n"] - q["n_missing"]
        text = f"median {q['median']:.3g} s, 95 % {q['q95']:.3g} s" if settled else "-"
        print(f"{name}: {settled}/{q['n']} runs settle; {text}")
    print(f"written to {out}")
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    from .config import builtin_summary

    for name in BUILTIN:
        print(f"{name:<10} {builtin_summary(name)}")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from .config import builtin_text

    sys.stdout.write(builtin_text(args.name))
    return 0


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "run": cmd_run, "certify": cmd_certify, "reproduce": cmd_reproduce, "montecarlo": cmd_montecarlo, "scenarios": cmd_scenarios, "show": cmd_show,
}


def _notice(message: Any, category: Any, filename: str, lineno: int, file: Any = None, line: Any = None) -> None:
    """Library warnings (e.g. a plug-in running as plain Python) as one line on stderr."""
    from .engine import PythonFallbackWarning

    kind = "notice" if issubclass(category, PythonFallbackWarning) else "warning"
    sys.stderr.write(f"wallslide: {kind}: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    import warnings

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        _fail(f"a command is needed: one of {', '.join(COMMANDS)} (see wallslide --help)")
    warnings.showwarning = _notice
    try:
        return COMMANDS[args.command](args)
    except ConfigError as err:
        _fail(str(err))
    except PluginError as err:
        _fail(str(err))
    except KeyboardInterrupt:
        sys.stderr.write("wallslide: interrupted\n")
        return 130
    except BrokenPipeError:  # e.g. `wallslide show sine | head`: stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
