"""Controller and estimator gains, the presets, and the conditions of the stability certificate.

Table 1 of the paper gives k2 = 10, k4 = 3, kp = 5, kv = 2, k_theta = 30, k_omega = 20, k_e1 = 0.15,
k_e2 = 0.1 (and the projection's B = 0.49, varsigma = 0.01, epsilon = 0.01, n = 4, see
:class:`wallslide.projection.Projection`).

The certificate (docs/paper-errata.md#e5): with the Lyapunov function V1 of eq. (4), ``-dV1/dt`` is positive
definite for some k1, k3 > 0 exactly when ``0 < k2 < kv`` (position part) and ``0 < k4 < k_omega``
(attitude part), with kp, k_theta > 0. Table 1 has k2 = 10 > kv = 2, so the printed gains fail the
position part; the ``certified`` preset is Table 1 with k2 = 1.0.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ._validate import require_range
from .projection import Projection


@dataclass(frozen=True)
class Gains:
    """Gains of the control laws (5)-(6) / (8)-(9) and of the estimators (14)-(15).

    kp (1/s^2), kv (1/s), k_theta (1/s^2), k_omega (1/s) set the closed-loop error dynamics;
    k2 (1/s) and k4 (1/s) enter only the Lyapunov function and the estimators; ke1, ke2 are the
    estimator weights of V2, eq. (7) (larger means slower adaptation). Ranges: gains in [0, 1e6],
    ke1 and ke2 in [1e-9, 1e9].
    """

    k2: float = 1.0
    k4: float = 3.0
    kp: float = 5.0
    kv: float = 2.0
    k_theta: float = 30.0
    k_omega: float = 20.0
    ke1: float = 0.15
    ke2: float = 0.1

    def __post_init__(self) -> None:
        for key in ("k2", "k4", "kp", "kv", "k_theta", "k_omega"):
            require_range(key, getattr(self, key), 0.0, 1e6)
        for key in ("ke1", "ke2"):  # the estimators divide by them
            require_range(key, getattr(self, key), 1e-9, 1e9)

    def certificate_failures(self) -> list[str]:
        """The conditions of docs/paper-errata.md#e5 that these gains violate (empty when certified)."""
        return certificate_failures(self)


def certificate_failures(g: Gains) -> list[str]:
    """Violated inequalities of the certificate, each with its numbers, e.g. ``'k2 < kv: 10 is not below 2'``."""
    failed = []
    checks = [
        ("0 < k2", g.k2 > 0, f"k2 = {g.k2:g} is not positive"),
        ("k2 < kv", g.k2 < g.kv, f"k2 = {g.k2:g} is not below kv = {g.kv:g}"),
        ("0 < kp", g.kp > 0, f"kp = {g.kp:g} is not positive"),
        ("0 < k4", g.k4 > 0, f"k4 = {g.k4:g} is not positive"),
        ("k4 < k_omega", g.k4 < g.k_omega, f"k4 = {g.k4:g} is not below k_omega = {g.k_omega:g}"),
        ("0 < k_theta", g.k_theta > 0, f"k_theta = {g.k_theta:g} is not positive"),
    ]
    for name, ok, why in checks:
        if not ok:
            failed.append(f"{name}: {why}")
    return failed


TABLE1_GAINS = Gains(k2=10.0, k4=3.0, kp=5.0, kv=2.0, k_theta=30.0, k_omega=20.0, ke1=0.15, ke2=0.1)
TABLE1_PROJECTION = Projection(B=0.49, varsigma=0.01, epsilon=0.01, n=4)

#: Named gain sets: ``paper`` is Table 1 verbatim; ``certified`` is Table 1 with k2 = 1.0 (< kv = 2).
PRESETS: dict[str, tuple[Gains, Projection]] = {
    "paper": (TABLE1_GAINS, TABLE1_PROJECTION),
    "certified": (replace(TABLE1_GAINS, k2=1.0), TABLE1_PROJECTION),
}
DEFAULT_PRESET = "certified"
