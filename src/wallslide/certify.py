"""The stability certificate of Proposition 1, made explicit: which gains have one, and how fast.

With the error vector ``s = (p_err, v_err, theta_err, omega)`` the Lyapunov function (4) and its
derivative after Proposition 1 are quadratic forms::

    V1 = s^T M1 s,     dV1/dt = -s^T M2 s     (known friction, or adaptive with V2 of eq. (7))

    M1 = blockdiag( [[(k1 + k2^2)/2, k2/2], [k2/2, 1/2]],  [[(k3 + k4^2)/2, k4/2], [k4/2, 1/2]] )
    M2 = blockdiag( [[k2 kp, c_p/2], [c_p/2, kv - k2]],    [[k4 k_theta, c_a/2], [c_a/2, k_omega - k4]] )
    c_p = kp - k1 + k2 kv - k2^2,   c_a = k_theta - k3 + k4 k_omega - k4^2

k1 and k3 appear only here, not in the control law, so they are free. M1 > 0 iff k1, k3 > 0, and a
pair (k1, k3) making M2 > 0 exists iff ``0 < k2 < kv``, ``kp > 0``, ``0 < k4 < k_omega``,
``k_theta > 0`` (docs/paper-errata.md#e5; the choice k1 = kp + k2 (kv - k2) cancels c_p). Then
``dV1/dt <= -rate V1`` with ``rate = lambda_min(M2) / lambda_max(M1)``: V1 decays at least like
``exp(-rate t)`` and the error norm like ``exp(-rate t / 2)``. :func:`certify` chooses k1, k3 to
maximise that rate, and also reports the sharper per-block rate (each block is its own Lyapunov
function, so V1 decays at the slower of the two block rates, each optimised separately).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .gains import Gains, certificate_failures


def block_matrices(k_free: float, k_cross: float, k_pos: float, k_vel: float) -> tuple[NDArray[np.float64],
                                                                                     NDArray[np.float64]]:
    """(M1, M2) of one 2x2 block: position (k1, k2, kp, kv) or attitude (k3, k4, k_theta, k_omega)."""
    c = k_pos - k_free + k_cross * k_vel - k_cross ** 2
    m1 = np.array([[(k_free + k_cross ** 2) / 2.0, k_cross / 2.0], [k_cross / 2.0, 0.5]])
    m2 = np.array([[k_cross * k_pos, c / 2.0], [c / 2.0, k_vel - k_cross]])
    return m1, m2


def lyapunov_matrices(g: Gains, k1: float, k3: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The 4x4 block-diagonal M1, M2 of V1 = s^T M1 s and dV1/dt = -s^T M2 s, s = (p~, v~, theta~, omega)."""
    p1, p2 = block_matrices(k1, g.k2, g.kp, g.kv)
    a1, a2 = block_matrices(k3, g.k4, g.k_theta, g.k_omega)
    m1 = np.zeros((4, 4))
    m2 = np.zeros((4, 4))
    m1[:2, :2], m1[2:, 2:] = p1, a1
    m2[:2, :2], m2[2:, 2:] = p2, a2
    return m1, m2


def _eig2(m: NDArray[np.float64]) -> tuple[float, float]:
    """Eigenvalues (min, max) of a symmetric 2x2 matrix, in closed form."""
    mean = 0.5 * (m[0, 0] + m[1, 1])
    rad = math.hypot(0.5 * (m[0, 0] - m[1, 1]), m[0, 1])
    return mean - rad, mean + rad


def block_rate(k_free: float, k_cross: float, k_pos: float, k_vel: float) -> float:
    """lambda_min(M2) / lambda_max(M1) of one block (negative if M2 is not positive definite)."""
    m1, m2 = block_matrices(k_free, k_cross, k_pos, k_vel)
    return _eig2(m2)[0] / _eig2(m1)[1]


def joint_rate(g: Gains, k1: float, k3: float) -> float:
    """lambda_min(M2) / lambda_max(M1) of the whole 4x4 pair."""
    p1, p2 = block_matrices(k1, g.k2, g.kp, g.kv)
    a1, a2 = block_matrices(k3, g.k4, g.k_theta, g.k_omega)
    return min(_eig2(p2)[0], _eig2(a2)[0]) / max(_eig2(p1)[1], _eig2(a1)[1])


def _maximise_1d(fun: Any, centre: float) -> tuple[float, float]:
    """Maximise ``fun(k)`` over k > 0: a log-spaced scan around ``centre``, then golden-section refinement."""
    grid = centre * np.logspace(-4, 4, 4001)
    values = np.array([fun(k) for k in grid])
    i = int(np.argmax(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    phi = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = math.log(lo), math.log(hi)
    for _ in range(200):
        c, d = b - phi * (b - a), a + phi * (b - a)
        if fun(math.exp(c)) >= fun(math.exp(d)):
            b = d
        else:
            a = c
    k = math.exp(0.5 * (a + b))
    best = fun(k)
    if values[i] > best:
        return float(grid[i]), float(values[i])
    return k, best


@dataclass(frozen=True)
class Certificate:
    """Outcome of :func:`certify`. When ``certified`` is False, ``failures`` names each broken inequality."""

    gains: Gains
    certified: bool
    failures: list[str]
    k1: float | None = None
    k3: float | None = None
    rate: float | None = None  #: lambda_min(M2)/lambda_max(M1), 1/s: V1 <= V1(0) exp(-rate t)
    M1: NDArray[np.float64] | None = None
    M2: NDArray[np.float64] | None = None
    block_rates: dict[str, dict[str, float]] = field(default_factory=dict)
    #: False when the inequalities hold but the numbers overflow or underflow double precision
    computable: bool = True

    @property
    def error_rate(self) -> float | None:
        """Rate of the error norm |s|: half the rate of V1."""
        return None if self.rate is None else self.rate / 2.0

    @property
    def sharper_rate(self) -> float | None:
        """min over the two blocks of each block's own optimal rate (V1 decays at least at this rate)."""
        if not self.block_rates:
            return None
        return min(b["rate"] for b in self.block_rates.values())

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"certified": self.certified, "failures": self.failures,
                               "gains": {k: getattr(self.gains, k) for k in
                                         ("k2", "k4", "kp", "kv", "k_theta", "k_omega", "ke1", "ke2")},
                               "rate": self.rate, "error_rate": self.error_rate, "k1": self.k1, "k3": self.k3,
                               "M1": None, "M2": None, "eigenvalues_M1": None, "eigenvalues_M2": None,
                               "block_rates": self.block_rates, "sharper_rate": self.sharper_rate}
        if self.M1 is not None and self.M2 is not None:
            out.update(M1=self.M1.tolist(), M2=self.M2.tolist(),
                       eigenvalues_M1=np.linalg.eigvalsh(self.M1).tolist(),
                       eigenvalues_M2=np.linalg.eigvalsh(self.M2).tolist())
        return out


def certify(g: Gains) -> Certificate:
    """Check the certificate conditions and, if they hold, choose k1, k3 > 0 maximising the rate.

    The certificate is given only if every number of it is finite and M1, M2 are numerically
    positive definite; gains so large or small that double precision cannot represent the
    computation (e.g. kp = 1e308) get none, with the reason in ``failures``."""
    failures = certificate_failures(g)
    if failures:
        return Certificate(g, False, failures)
    try:
        with np.errstate(all="ignore"):
            cert = _optimal_certificate(g)
            problem = _numerical_problem(cert)
    except (ArithmeticError, ValueError) as err:  # OverflowError, ZeroDivisionError, math domain error
        kind = ("overflow" if isinstance(err, OverflowError) else
                "division by zero" if isinstance(err, ZeroDivisionError) else "math error")
        problem = f"{kind} ({err})"
    if problem is not None:
        return Certificate(g, False, [f"numerical: {problem}: these gains are out of the range in which the "
                                      "certificate can be computed in double precision"], computable=False)
    return cert


def _numerical_problem(c: Certificate) -> str | None:
    """The first number of a computed certificate that is not finite, or not positive where it must be."""
    assert c.M1 is not None and c.M2 is not None
    pos, att = c.block_rates["position"], c.block_rates["attitude"]
    scalars = {"k1": c.k1, "k3": c.k3, "rate": c.rate, "position block rate": pos["rate"],
               "attitude block rate": att["rate"], "position block k1": pos["k1"], "attitude block k3": att["k3"]}
    for name, value in scalars.items():
        if value is None or not math.isfinite(value):
            return f"{name} = {value} is not finite"
        if value <= 0:
            return f"{name} = {value:.6g} is not positive"
    for name, m in (("M1", c.M1), ("M2", c.M2)):
        if not np.all(np.isfinite(m)):
            return f"{name} has entries that are not finite"
        eig = np.linalg.eigvalsh(m)
        if not np.all(eig > 0):
            values = ", ".join(f"{e:.6g}" for e in eig)
            return f"{name} is not positive definite in floating point (eigenvalues {values})"
    return None


def _optimal_certificate(g: Gains) -> Certificate:
    """k1, k3 maximising the rate, per block and jointly, and the matrices they give (no checks)."""
    # per-block optima (the sharper bound) ...
    c1 = g.kp + g.k2 * (g.kv - g.k2)  # cancels the position cross term
    c3 = g.k_theta + g.k4 * (g.k_omega - g.k4)
    k1_b, r_p = _maximise_1d(lambda k: block_rate(k, g.k2, g.kp, g.kv), c1)
    k3_b, r_a = _maximise_1d(lambda k: block_rate(k, g.k4, g.k_theta, g.k_omega), c3)
    blocks = {"position": {"k1": k1_b, "rate": r_p}, "attitude": {"k3": k3_b, "rate": r_a}}
    if not all(math.isfinite(v) for v in (k1_b, r_p, k3_b, r_a)):  # no joint optimum either: stop here
        m1, m2 = lyapunov_matrices(g, k1_b, k3_b)
        return Certificate(g, True, [], k1=k1_b, k3=k3_b, rate=math.nan, M1=m1, M2=m2, block_rates=blocks)
    # ... and the joint optimum of lambda_min(M2) / lambda_max(M1): alternate 1-D maximisations
    k1, k3 = k1_b, k3_b
    for _ in range(30):
        k1_new, _ = _maximise_1d(lambda k: joint_rate(g, k, k3), k1)
        k3_new, rate = _maximise_1d(lambda k: joint_rate(g, k1_new, k), k3)
        done = abs(k1_new - k1) <= 1e-10 * k1 and abs(k3_new - k3) <= 1e-10 * k3
        k1, k3 = k1_new, k3_new
        if done:
            break
    rate = joint_rate(g, k1, k3)
    m1, m2 = lyapunov_matrices(g, k1, k3)
    return Certificate(g, True, [], k1=k1, k3=k3, rate=rate, M1=m1, M2=m2, block_rates=blocks)


def lyapunov_v1(errors: NDArray[np.float64], m1: NDArray[np.float64]) -> NDArray[np.float64]:
    """V1 = s^T M1 s for error vectors ``errors`` (..., 4)."""
    return np.einsum("...i,ij,...j->...", errors, m1, errors)


def format_certificate(c: Certificate) -> str:
    """Human-readable report printed by ``wallslide certify``."""
    g = c.gains
    lines = [f"gains: k2 = {g.k2:g}, k4 = {g.k4:g}, kp = {g.kp:g}, kv = {g.kv:g}, "
             f"k_theta = {g.k_theta:g}, k_omega = {g.k_omega:g}"]
    if not c.certified:
        if c.computable:
            lines.append("NOT CERTIFIED: no k1, k3 > 0 make -dV1/dt positive definite (docs/paper-errata.md#e5):")
        else:
            lines.append("NOT CERTIFIED: 0 < k2 < kv, kp > 0, 0 < k4 < k_omega, k_theta > 0 hold, but no certificate "
                         "can be computed:")
        lines += [f"  failed: {f}" for f in c.failures]
        return "\n".join(lines)
    assert c.M1 is not None and c.M2 is not None and c.rate is not None
    np_fmt = {"float_kind": lambda x: f"{x:12.6f}"}
    lines += [
        "CERTIFIED: 0 < k2 < kv, kp > 0, 0 < k4 < k_omega, k_theta > 0",
        f"chosen k1 = {c.k1:.6g}, k3 = {c.k3:.6g} (maximise lambda_min(M2) / lambda_max(M1))",
        "V1 = s^T M1 s, dV1/dt = -s^T M2 s, s = (p_err, v_err, theta_err, omega):",
        "M1 =", np.array2string(c.M1, formatter=np_fmt),  # type: ignore[arg-type]
        f"eigenvalues of M1: {np.array2string(np.linalg.eigvalsh(c.M1), formatter=np_fmt)}",  # type: ignore[arg-type]
        "M2 =", np.array2string(c.M2, formatter=np_fmt),  # type: ignore[arg-type]
        f"eigenvalues of M2: {np.array2string(np.linalg.eigvalsh(c.M2), formatter=np_fmt)}",  # type: ignore[arg-type]
        f"certified rate lambda_min(M2)/lambda_max(M1) = {c.rate:.6g} 1/s:",
        f"  V1(t) <= V1(0) exp(-{c.rate:.4g} t); the error norm |s| decays at least like exp(-{c.error_rate:.4g} t)",
        f"sharper per-block rate = {c.sharper_rate:.6g} 1/s: position block {c.block_rates['position']['rate']:.6g}"
        f" (k1 = {c.block_rates['position']['k1']:.6g}), attitude block {c.block_rates['attitude']['rate']:.6g}"
        f" (k3 = {c.block_rates['attitude']['k3']:.6g})",
    ]
    return "\n".join(lines)
