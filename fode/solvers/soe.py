"""Sum-of-exponentials (SOE) approximation of the Riemann-Liouville kernel.

For ``0 < a < 1`` and ``mu = 1 - a``,

    x^(a-1) / Gamma(a) = 1/(Gamma(a) Gamma(mu)) * int_R exp(mu u - x e^u) du,

and the trapezoidal rule in ``u`` (step ``du``, nodes ``u_l``) converges exponentially, since
the integrand is analytic in the strip ``|Im u| < pi/2`` (the construction of Beylkin-Monzon
and McLean; used for fast time stepping by Jiang, Zhang, Zhang and Zhang 2017). Then

    x^(a-1) / Gamma(a) ~ sum_l w_l exp(-lambda_l x),  lambda_l = e^(u_l),
    w_l = du e^(mu u_l) / (Gamma(a) Gamma(mu)),

for ``x`` in ``[min_lag, max_lag]``. The nodes ``lambda_l`` do not depend on the order, only the
weights do, so one set of exponential moments serves components of different orders. The
lattice below ``u_min`` (where ``x e^u`` is negligible, so each term is ``du e^(mu u_k)``) is
summed in closed form as a geometric series: one extra node with ``lambda = 0``. Summing the
lattice rather than integrating the tail keeps the trapezoidal rule's exponential accuracy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import gamma

__all__ = ["SOEKernel", "soe_nodes", "soe_weights", "phi_moments"]


@dataclass(frozen=True)
class SOEKernel:
    """Shared exponential nodes: ``lam`` (the last is 0, the lower tail) and the grid ``u``."""

    u: np.ndarray
    du: float
    lam: np.ndarray
    u_min: float
    min_lag: float
    max_lag: float
    tol: float


def soe_nodes(min_lag: float, max_lag: float, tol: float = 1e-10) -> SOEKernel:
    """Nodes for a relative kernel error near ``tol`` on ``[min_lag, max_lag]``."""
    if not (0 < min_lag < max_lag and np.isfinite(max_lag)):
        raise ValueError(f"need 0 < min_lag < max_lag < inf, got min_lag={min_lag!r}, max_lag={max_lag!r}")
    if not (1e-15 <= tol < 1e-2):
        raise ValueError(f"soe_tol must be in [1e-15, 1e-2), got {tol!r}")
    log_tol = -np.log(tol)
    du = np.pi**2 / (log_tol + 4.0)
    u_min = np.log(tol / max_lag) - 2.0  # x e^u <= tol e^-2 for x <= max_lag: the tail is a constant
    u_max = np.log((log_tol + 8.0) / min_lag)  # exp(-x e^u) < tol e^-8 beyond
    u = u_min + du * np.arange(1, int(np.ceil((u_max - u_min) / du)) + 1)
    lam = np.append(np.exp(u), 0.0)
    return SOEKernel(u=u, du=du, lam=lam, u_min=u_min, min_lag=min_lag, max_lag=max_lag, tol=tol)


def soe_weights(kernel: SOEKernel, alpha: float) -> np.ndarray:
    """Weights (one per node of ``kernel.lam``) approximating ``x^(alpha-1)/Gamma(alpha)``."""
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1) for the SOE kernel, got {alpha!r}")
    mu = 1.0 - alpha
    c = 1.0 / (gamma(alpha) * gamma(mu))
    w = c * kernel.du * np.exp(mu * kernel.u)
    # lattice tail: sum_{m>=1} du e^{mu (u_1 - m du)} = du e^{mu u_1} e^{-mu du} / (1 - e^{-mu du})
    q = np.exp(-mu * kernel.du)
    tail = c * kernel.du * np.exp(mu * kernel.u[0]) * q / (-np.expm1(-mu * kernel.du))
    return np.append(w, tail)


def phi_moments(lam: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A0, A1)`` with ``int_0^h e^{-lam (h-u)} (1-u/h, u/h) du``, stable for small ``lam h``.

    ``A1 = h phi2(z)`` and ``A0 = h (phi1(z) - phi2(z))`` with ``z = lam h``,
    ``phi1 = (1 - e^-z)/z`` and ``phi2 = (z - 1 + e^-z)/z^2``.
    """
    z = lam * h
    phi1 = np.empty_like(z)
    phi2 = np.empty_like(z)
    small = z < 1e-3
    zs = z[small]
    phi1[small] = 1 - zs / 2 + zs**2 / 6 - zs**3 / 24
    phi2[small] = 0.5 - zs / 6 + zs**2 / 24 - zs**3 / 120
    zl = z[~small]
    em = -np.expm1(-zl)  # 1 - e^-z
    phi1[~small] = em / zl
    phi2[~small] = (zl - em) / zl**2
    return h * (phi1 - phi2), h * phi2
