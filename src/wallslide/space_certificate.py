"""The certificate of a run in space's wall law (docs/controller-3d.md, Section 8; docs/space.md, "The
certificate"): the scenario's wall law as the numpy :class:`wallslide.spatial.WallControl`, the envelope of its own
path and press, the gain conditions (G1)-(G3) and mu0 <= B checked on it (:func:`wallslide.spatial.wall_certificate`),
(G3) left out where the run stays in the plane. ``wallslide certify --scenario`` prints it;
:attr:`wallslide.Scenario.gain_warnings` warns with its failures."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["CERTIFIED_ATTITUDE_ERROR", "SpaceCertificate", "format_space_certificate", "space_certificate",
           "space_gain_warnings", "stays_in_the_plane", "wall_control", "wall_envelope"]


def wall_control(scenario: Any) -> Any:
    """The wall law of a run in space as the numpy :class:`wallslide.spatial.WallControl` (its controller's model of
    the vehicle and the wall, its gains and projection, the path's surface, the press mode, the cage)."""
    from .spatial import Plane, RigidBody, WallControl

    plan = scenario.space
    ctl = scenario.controller
    mv = ctl.model.vehicle
    s = plan.surfaces[plan.path_surface]
    return WallControl(body=RigidBody(m=mv.m, J=plan.vehicle.J, g=mv.g, drag=plan.vehicle.drag),
                       plane=Plane(s.normal, s.offset), r=mv.r, gains=ctl.gains, projection=ctl.projection,
                       press=plan.press, law=ctl.model.law, gimballed=plan.vehicle.gimballed)


#: the attitude-error bound of the envelope a run in space is certified on (rad; docs/controller-3d.md, (G3))
CERTIFIED_ATTITUDE_ERROR = 0.1


def path_references(scenario: Any, samples: int = 20001) -> tuple[Any, Any]:
    """The path's two references, along the surface (a) and up it (b), at ``samples`` times evenly spread over the
    run (:class:`wallslide.trajectories.Reference` of arrays), once for :func:`wall_envelope` and
    :func:`stays_in_the_plane`."""
    t = np.linspace(0.0, scenario.duration, samples)
    return scenario.space.along.reference(t), scenario.trajectory.reference(t)


def wall_envelope(scenario: Any, samples: int = 20001, references: tuple[Any, Any] | None = None) -> Any:
    """The envelope the wall law of a run in space is certified on (:class:`wallslide.spatial.WallEnvelope`): the
    path's largest speed |v_d| (m/s) and tangential acceleration |a_d| (m/s^2) over the run, sampled at ``samples``
    times of [0, duration]; its largest press reference (theta_d, rad, or N_d, N); |f| <= 1 (every controller's
    friction model is checked to stay within it); |e_R| <= :data:`CERTIFIED_ATTITUDE_ERROR`."""
    from .spatial import WallEnvelope

    plan = scenario.space
    ra, rb = path_references(scenario, samples) if references is None else references
    shape = np.shape(rb.y_d)
    speed = np.hypot(np.broadcast_to(ra.v_d, shape), np.broadcast_to(rb.v_d, shape))
    accel = np.hypot(np.broadcast_to(ra.a_d, shape), np.broadcast_to(rb.a_d, shape))
    press = scenario.trajectory.theta_d_max() if plan.press == "tilt" else plan.press_force
    return WallEnvelope(psi=CERTIFIED_ATTITUDE_ERROR, a_max=float(np.max(accel)), v_max=float(np.max(speed)),
                        press_max=float(press), f_max=1.0)


def stays_in_the_plane(scenario: Any, samples: int = 20001, references: tuple[Any, Any] | None = None) -> bool:
    """Whether a run in space is the plane's (docs/controller-3d.md, Section 9): its path's surface a wall (normal
    horizontal), the heading b1_d along the normal, the path's coordinate along the wall constant. Then the residual
    Delta is 0, R_d turns about one fixed axis, and the plane's certificate is the one that holds: (G3) is not
    needed."""
    plan = scenario.space
    n = np.asarray(plan.surfaces[plan.path_surface].normal, dtype=float)
    n = n / np.linalg.norm(n)
    heading = np.asarray(plan.heading, dtype=float)
    heading = heading / np.linalg.norm(heading)
    ra, _ = path_references(scenario, samples) if references is None else references
    return bool(abs(n[2]) < 1e-12 and np.linalg.norm(np.cross(heading, n)) < 1e-12
                and not np.any(np.asarray(ra.v_d)) and not np.any(np.asarray(ra.a_d)))


@dataclass(frozen=True)
class SpaceCertificate:
    """The cascade certificate of a run in space's wall law (docs/controller-3d.md, Section 8): the envelope it is
    taken on, its numbers (:class:`wallslide.spatial.WallCertificate`), the conditions it fails (empty:
    certified), and whether the run stays in the plane (:func:`stays_in_the_plane`: then (G3), the cascade
    condition, is not needed and not counted)."""

    envelope: Any
    numbers: Any
    failures: tuple[str, ...]
    in_plane: bool = False

    @property
    def certified(self) -> bool:
        return not self.failures

    def as_dict(self) -> dict[str, Any]:
        e, c = self.envelope, self.numbers
        return {"certified": self.certified, "failures": list(self.failures), "in_plane": self.in_plane,
                "envelope": {"psi": e.psi, "a_max": e.a_max, "v_max": e.v_max, "press_max": e.press_max,
                             "f_max": e.f_max},
                "lambda_min_W": c.lambda_min, "rate": c.rate, "level": c.level, "divisor": c.divisor,
                "sigma": c.sigma, "F_bar": c.F_bar, "W": np.asarray(c.W).tolist()}


def space_certificate(scenario: Any) -> SpaceCertificate:
    """The gain conditions (G1)-(G3) of docs/controller-3d.md, and mu0 <= B for the true wall of the path's
    surface, checked for ``scenario``'s wall law on :func:`wall_envelope`."""
    from .spatial import wall_certificate, wall_certificate_failures

    references = path_references(scenario)
    wc, envelope = wall_control(scenario), wall_envelope(scenario, references=references)
    mu0 = scenario.space.surfaces[scenario.space.path_surface].mu0
    in_plane = stays_in_the_plane(scenario, references=references)
    failures = wall_certificate_failures(wc, envelope, mu0)
    if in_plane:
        failures = [f for f in failures if not f.startswith("cascade:")]
    return SpaceCertificate(envelope, wall_certificate(wc, envelope), tuple(failures), in_plane)


def space_gain_warnings(scenario: Any) -> list[str]:
    """:attr:`Scenario.gain_warnings` of a run in space: the certificate's failures, in one warning."""
    cert = space_certificate(scenario)
    if cert.certified:
        return []
    return ["these gains fail the 3D wall law's certificate of docs/controller-3d.md Section 8 on the run's envelope "
            "(the run goes ahead; wallslide certify --scenario gives its numbers): " + "; ".join(cert.failures)]


def format_space_certificate(scenario: Any, cert: SpaceCertificate) -> str:
    """The certificate as ``wallslide certify --scenario`` prints it for a run in space."""
    e, c = cert.envelope, cert.numbers
    lines = [f"scenario {scenario.name!r} (space): the wall law's cascade certificate (docs/controller-3d.md, "
             "Section 8)",
             f"  envelope: |e_R| <= {e.psi:g} rad, |v_d| <= {e.v_max:.4g} m/s, |a_d| <= {e.a_max:.4g} m/s^2, "
             f"press <= {e.press_max:.4g} ({scenario.space.press}), |f| <= {e.f_max:g}",
             f"  lambda_min(W) = {c.lambda_min:.4g}, rate {c.rate:.4g} 1/s, level {c.level:.4g}, "
             f"divisor D_min = {c.divisor:.4g}, sigma = {c.sigma:.4g}, F_bar = {c.F_bar:.4g} N"]
    if cert.in_plane:
        lines.append("  the run stays in the plane normal to the wall (Section 9): (G3) is not needed"
                     + ("" if c.lambda_min > 0.0 else f" (it would fail: lambda_min(W) = {c.lambda_min:.4g})"))
    if cert.certified:
        lines.append("  certified: " + ("(G1), (G2)" if cert.in_plane else "(G1)-(G3)")
                     + " hold on the envelope and mu0 <= B")
    else:
        lines += [f"  FAILS {f}" for f in cert.failures]
    return "\n".join(lines)
