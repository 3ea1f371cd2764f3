"""The C of one scenario's controller: :func:`generate` translates digital mode's sample step.

What is translated is the engine's own :func:`wallslide.engine.digital.sample_step` with the
scenario's parts, exactly as a kernel is specialised on them (:mod:`wallslide.engine.kernels`): the
controller's model at the state (its friction shape at its own ``v_rel = v_y - r omega``, eq. (2)),
the law (eqs. (5)-(6) or (8)-(9) with (14)-(15), or a plug-in's), the tilt saturation when
configured, and the estimates' update over one sample period (for a projected controller the
implicit Euler step of the smooth projection, eqs. (10)-(13), solved by the same safeguarded
Newton iteration). No line of the law is written twice.

The generated interface (``P`` the prefix, ``wallslide_<controller>``)::

    void P_step(const P_params *p, const P_input *in, P_real est[P_N_ESTIMATES], P_output *out);

``in`` holds the time t (s), the state (y, v_y, theta, omega), the reference (y_d, v_d, a_d,
theta_d) and the controller's believed mu0 at t; ``est`` the estimates, updated in place over
``p->dt``; ``out`` receives u1 (N), u2 (N m) and the divisor of eq. (5)/(8) (the law is defined while
it is > 0). ``P_default_params`` holds the scenario's values. Integer parameters (the projection's
smoothness order n, the estimator form) are structural: their values are written into the code.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from .._validate import ParameterError
from .._version import __version__
from ..actuators import Ideal
from ..controllers import controller_spec
from ..controllers.tilt_guard import NO_GUARD
from ..engine import closed_loop, digital
from ..engine.inputs import _projection, _vehicle
from ..engine.kernels import SYSTEM, Parts, kernel_namespace
from ..layout import N_PLANT
from ..trajectories import Reference
from .translate import HELPER_SOURCE, CArray, CExpr, Record, Translator, UnsupportedConstruct, register_source

PRECISIONS = ("double", "single")
#: the fields of the step's input, in order (what the flight computer gives at each sample)
INPUT_FIELDS = (("t", "time, s"), ("y", "height along the wall, m"), ("v_y", "vertical velocity, m/s"),
                ("theta", "tilt, rad"), ("omega", "angular velocity, rad/s"), ("y_d", "desired height, m"),
                ("v_d", "desired velocity, m/s"), ("a_d", "desired acceleration, m/s^2"),
                ("theta_d", "desired tilt, rad"), ("mu0", "the controller's believed mu0 at t (known-friction law)"))
OUTPUT_FIELDS = (("u1", "thrust along the body's up axis, N"), ("u2", "torque, N m"),
                 ("divisor", "divisor of eq. (5)/(8): the law is defined while it is > 0"))


@dataclass(frozen=True)
class Firmware:
    """The generated files of one controller (see the module docstring for the interface)."""

    prefix: str  #: C prefix, ``wallslide_<controller>``
    precision: str  #: "double" or "single"
    header: str  #: ``<prefix>.h``
    source: str  #: ``<prefix>.c``
    readme: str  #: ``README.md``
    estimates: tuple[str, ...]  #: the estimates' names, in the order of ``est``
    initial_estimates: tuple[float, ...]  #: the scenario's initial estimates
    parameters: tuple[tuple[str, float], ...]  #: (C path in the params struct, value), in struct order
    libm: tuple[str, ...]  #: the libm functions the source calls
    scenario_name: str
    controller: str  #: the controller's spec

    def files(self) -> dict[str, str]:
        return {f"{self.prefix}.h": self.header, f"{self.prefix}.c": self.source, "README.md": self.readme}


def _kernel_namespace(parts: Parts) -> dict[str, Any]:
    """The kernels' module for ``parts`` as plain Python (what :func:`wallslide.engine.kernels.python_kernels`
    runs), with its functions registered for translation."""
    ns, source = kernel_namespace(parts, False, "wallslide firmware kernels")
    register_source(ns, source)
    return ns


def c_identifier(name: str) -> str:
    """A C identifier from a controller's name (``known friction`` -> ``known_friction``)."""
    ident = re.sub(r"\W+", "_", name.strip().lower()).strip("_")
    return ident if ident and not ident[0].isdigit() else f"c_{ident}"


def generate(scenario: Any, precision: str = "double") -> Firmware:
    """The C of ``scenario``'s controller in ``precision`` ("double" or "single").

    Raises :class:`~wallslide.ParameterError` for a precision other than the two, and
    :class:`~wallslide.codegen.UnsupportedConstruct` (a ParameterError) when a part of the law is
    outside the translated subset (naming the construct and where it is).
    """
    if precision not in PRECISIONS:
        raise ParameterError("precision", precision, "must be double or single")
    ctl = scenario.controller
    model_law = type(ctl.model.law)
    if model_law.states:
        raise UnsupportedConstruct(f"a controller model with friction states ({model_law.name})", "controller.model")
    parts = Parts(type(ctl), model_law, model_law, ctl.tilt_guard is not None, Ideal)
    ns = _kernel_namespace(parts)
    system = eval(SYSTEM, ns)  # the System a kernel of these parts is compiled with
    gains = ctl.parameters()
    ints = frozenset(k for k, v in gains.items() if isinstance(v, int) or isinstance(v, bool))
    records = {
        "vehicle": Record("the plant's vehicle", "p->vehicle", {}),
        "friction": Record("the plant's wall", "p->friction", {}),
        "model_vehicle": Record("model_vehicle", "p->model_vehicle", _vehicle(ctl.model.vehicle)),
        "model_friction": Record("model_friction", "p->model_friction", ctl.model.law.parameters()),
        "gains": Record("gains", "p->gains", {k: (int(v) if k in ints else float(v)) for k, v in gains.items()}, ints),
        "projection": Record("projection", "p->projection", _projection(ctl.projection), frozenset({"n"})),
        "tilt": Record("tilt", "p->tilt", ctl.tilt_guard.parameters() if ctl.tilt_guard is not None else NO_GUARD),
        "actuator": Record("the plant's actuator", "p->actuator", {}),
    }
    params = closed_loop.Params(records["vehicle"], records["friction"], records["model_vehicle"],
                                records["model_friction"], records["gains"], records["projection"], False,
                                records["tilt"], records["actuator"])
    n_est = len(type(ctl).estimates)
    cells = tuple(f"in->{name}" for name, _ in INPUT_FIELDS[1:5]) + tuple(f"est[{k}]" for k in range(n_est))
    z = CArray("z", cells, first_writable=N_PLANT)
    ref = Reference(*(CExpr(f"in->{k}") for k in ("y_d", "v_d", "a_d", "theta_d")))
    out = CArray("out", tuple(f"out->{name}" for name, _ in OUTPUT_FIELDS))
    tr = Translator(precision)
    tr.call(digital.sample_step, [system, params, CExpr("in->t"), z, ref, CExpr("in->mu0"), CExpr("p->dt"), out],
            "wallslide.engine.digital.sample_step")
    body = tr.body()
    prefix = "wallslide_" + c_identifier(type(ctl).name or type(ctl).__name__)
    used = [(k, r) for k, r in records.items() if r.read]
    return _assemble(scenario, precision, prefix, tr, body, used, n_est)


def _c_number(value: float, precision: str) -> str:
    text = repr(float(value))
    if "." not in text and "e" not in text and "inf" not in text:
        text += ".0"
    return text + ("f" if precision == "single" else "")


def _assemble(scenario: Any, precision: str, prefix: str, tr: Translator, body: list[Any],
              used: list[tuple[str, Record]], n_est: int) -> Firmware:
    ctl = scenario.controller
    real = f"{prefix}_real"
    upper = prefix.upper()
    ctype = "double" if precision == "double" else "float"
    spec = controller_spec(type(ctl))
    estimates = tuple(type(ctl).estimates)
    members, inits, flat = [], [], []
    for key, rec in used:
        fields = rec.fields()
        members.append(f"    struct {{ {real} {', '.join(k for k, _ in fields)}; }} {key};")
        inits.append(f"    {{ {', '.join(_c_number(v, precision) for _, v in fields)} }},  /* {key} */")
        flat += [(f"{key}.{k}", float(v)) for k, v in fields]
    members.append(f"    {real} dt;  /* sample period, s */")
    inits.append(f"    {_c_number(1.0 / float(scenario.engine.rate), precision)}  /* dt */")
    flat.append(("dt", 1.0 / float(scenario.engine.rate)))
    where = f"scenario {scenario.name!r}, controller {spec}" + (" with tilt saturation" if ctl.tilt_guard else "")
    banner = (f"/* Generated by wallslide {__version__} (wallslide codegen) from {where}, {precision} precision.\n"
              f" * Translated from the engine's own digital-mode step (wallslide.engine.digital.sample_step):\n"
              f" * do not edit; change the Python law and generate again. */\n")
    est_doc = ", ".join(estimates) if estimates else "none"
    header = "\n".join([
        banner.rstrip("\n"),
        f"#ifndef {upper}_H", f"#define {upper}_H", "",
        f"typedef {ctype} {real};", "",
        f"#define {upper}_N_ESTIMATES {n_est}  /* est[]: {est_doc} */",
        f"#define {upper}_ESTIMATES_SIZE {max(n_est, 1)}", "",
        "/* The controller's parameters: its model of the vehicle (kg, kg m^2, m, m/s^2) and of the wall,",
        " * its gains, the projection's bounds, the tilt saturation's limits, and the sample period. */",
        "typedef struct {", *members, f"}} {prefix}_params;", "",
        "/* One sample's input. */",
        "typedef struct {", *(f"    {real} {k};  /* {doc} */" for k, doc in INPUT_FIELDS), f"}} {prefix}_input;", "",
        "/* The command. */",
        "typedef struct {", *(f"    {real} {k};  /* {doc} */" for k, doc in OUTPUT_FIELDS), f"}} {prefix}_output;", "",
        f"/* The scenario's parameters ({scenario.name}). */",
        f"extern const {prefix}_params {prefix}_default_params;", "",
        "/* One controller sample: the command for in's state and reference into out, then the estimates in",
        " * est updated over p->dt (what digital mode does at each sample). No heap, no state of its own. */",
        f"void {prefix}_step(const {prefix}_params *p, const {prefix}_input *in,",
        f"    {real} est[{upper}_ESTIMATES_SIZE], {prefix}_output *out);", "",
        f"#endif /* {upper}_H */", ""])
    indent = "    "
    lines = [banner.rstrip("\n"), "#include <math.h>", f'#include "{prefix}.h"', "", f"typedef {real} ws_real;", ""]
    lines += [HELPER_SOURCE[h] for h in sorted(tr.helpers)]
    if tr.helpers:
        lines.append("")
    lines += [f"const {prefix}_params {prefix}_default_params = {{", *inits, "};", "",
              f"void {prefix}_step(const {prefix}_params *p, const {prefix}_input *in,",
              f"    {real} est[{upper}_ESTIMATES_SIZE], {prefix}_output *out)", "{"]
    lines += [indent + d for d in tr.declarations()]
    lines += [indent + "(void)p;", indent + "(void)in;", indent + "(void)est;"]
    lines += [indent * s.indent + s.text for s in body]
    lines += ["}", ""]
    readme = _readme(prefix, precision, where, estimates, scenario)
    return Firmware(prefix, precision, header, "\n".join(lines), readme, estimates,
                    tuple(float(v) for v in scenario.initial.estimates_for(ctl)), tuple(flat),
                    tuple(sorted(tr.libm)), scenario.name, spec)


def _readme(prefix: str, precision: str, where: str, estimates: tuple[str, ...], scenario: Any) -> str:
    rate = float(scenario.engine.rate)
    init = ", ".join(f"{v:g}" for v in scenario.initial.estimates_for(scenario.controller))
    est = f"`{', '.join(estimates)}`" if estimates else "none (pass any pointer)"
    return f"""# {prefix}: generated controller step ({precision} precision)

Generated by `wallslide codegen` from {where}; do not edit (generate again from the Python law).
`{prefix}.h` declares the interface, `{prefix}.c` implements it: C99, no heap, no global state
(`{prefix}_default_params` is a read-only table of the scenario's parameters), and no libm
function but sqrt, sin, cos, atan and exp{' (their float versions)' if precision == 'single' else ''}.
Compile it with your flight code and link with `-lm`.

## Calling it from a {rate:g} Hz loop

```c
#include "{prefix}.h"

static {prefix}_real est[{prefix.upper()}_ESTIMATES_SIZE] = {{{init or '0'}}};  /* estimates: {est} */

void control_loop_{rate:g}hz(void)   /* called every {1000.0 / rate:g} ms, p->dt = {1.0 / rate:g} s */
{{
    {prefix}_input in;
    {prefix}_output out;
    in.t = now_s();                       /* time, s */
    in.y = height(); in.v_y = vspeed();   /* state estimate: m, m/s */
    in.theta = tilt(); in.omega = rate(); /* rad, rad/s */
    in.y_d = ...; in.v_d = ...; in.a_d = ...; in.theta_d = ...;  /* the reference */
    in.mu0 = 0.3;                         /* believed mu0 (read by the known-friction law only) */
    {prefix}_step(&{prefix}_default_params, &in, est, &out);
    if (out.divisor > 0) {{
        set_thrust_torque(out.u1, out.u2);   /* N, N m */
    }} else {{
        /* the law is undefined (tilt or estimate out of range): hand over to a fallback */
    }}
}}
```

The step keeps no state: the estimates live in the caller's `est` and are updated in place over
`p->dt`; a different sample period or gains need only another `{prefix}_params`. The command is
meant to be held until the next sample (zero-order hold), as wallslide's digital mode does.
"""
