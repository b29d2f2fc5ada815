"""Sum-of-exponentials (SOE) approximation of the Riemann-Liouville kernel.

For ``0 < a < 1`` and ``mu = 1 - a``,

    x^(a-1) / Gamma(a) = 1/(Gamma(a) Gamma(mu)) * int_R exp(mu u - x e^u) du,

and the trapezoidal rule in ``u`` (step ``du``) converges exponentially, since the integrand is
analytic in the strip ``|Im u| < pi/2`` (the construction of Beylkin-Monzon and McLean; used for
fast time stepping by Jiang, Zhang, Zhang and Zhang 2017). With the nodes on the fixed lattice
``u_k = k du`` (``k`` an integer),

    x^(a-1) / Gamma(a) ~ sum_k w_k exp(-lambda_k x),  lambda_k = e^(u_k),
    w_k = du e^(mu u_k) / (Gamma(a) Gamma(mu)),

to a relative error near ``tol`` for ``x`` in ``[min_lag, max_lag]`` when ``k_lo <= k <= k_hi``
with ``u_{k_hi} >= log((log(1/tol) + 8) / min_lag)`` (the omitted upper terms are below
``tol e^-8`` there) and ``u_{k_lo - 1} <= log(tol / max_lag) - 2``. Below ``k_lo`` every
``x e^(u_k)`` is below ``tol e^-2``, so those terms are the constant ``w_k``: the lattice below
``k_lo`` is summed in closed form as a geometric series, one extra node with ``lambda = 0``
(the *tail*, stored first). Summing the lattice rather than integrating the tail keeps the
trapezoidal rule's exponential accuracy.

The nodes ``lambda_k`` do not depend on the order, only the weights do, so one set of exponential
moments serves components of different orders. Because the lattice is fixed, a kernel can be
widened or narrowed (:meth:`SOEKernel.covering`) by adding or dropping whole nodes; the nodes
kept are the same numbers, so exponential moments accumulated with the old range stay valid.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import gamma

__all__ = ["SOEKernel", "soe_lattice_step", "soe_nodes", "soe_weights", "phi_moments"]


def soe_lattice_step(tol: float) -> float:
    """Lattice step ``du = pi^2 / (log(1/tol) + 4)`` (discretisation error near ``tol e^-4``)."""
    return math.pi**2 / (-math.log(tol) + 4.0)


@dataclass(frozen=True)
class SOEKernel:
    """Nodes ``lambda = (0, e^(k du) for k_lo <= k <= k_hi)``: the tail first, then ascending.

    ``min_lag`` and ``max_lag`` are the ends of the range of lags represented to ``tol``.
    """

    tol: float
    du: float
    k_lo: int
    k_hi: int
    lam: np.ndarray = field(init=False, repr=False, compare=False)
    min_lag: float = field(init=False, repr=False, compare=False)
    max_lag: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.k_hi < self.k_lo:
            raise ValueError(f"need k_lo <= k_hi, got {self.k_lo}, {self.k_hi}")
        lam = np.concatenate([[0.0], np.exp(self.du * np.arange(self.k_lo, self.k_hi + 1))])
        object.__setattr__(self, "lam", lam)
        # shortest lag represented to tol: (log(1/tol) + 8) e^(-u_{k_hi}); longest: tol e^-2 e^(-u_{k_lo - 1})
        object.__setattr__(self, "min_lag", (-math.log(self.tol) + 8.0) * math.exp(-self.du * self.k_hi))
        object.__setattr__(self, "max_lag", self.tol * math.exp(-2.0 - self.du * (self.k_lo - 1)))

    @property
    def size(self) -> int:
        """Number of exponential terms, the tail included."""
        return self.k_hi - self.k_lo + 2

    @property
    def u(self) -> np.ndarray:
        """Lattice points ``u_k`` of the explicit nodes."""
        return self.du * np.arange(self.k_lo, self.k_hi + 1)

    def covering(self, min_lag: float | None = None, max_lag: float | None = None) -> "SOEKernel":
        """The kernel on the same lattice whose range is ``[min_lag, max_lag]`` (either end
        kept where ``None``)."""
        k_hi = self.k_hi if min_lag is None else _k_hi(min_lag, self.tol, self.du)
        k_lo = self.k_lo if max_lag is None else _k_lo(max_lag, self.tol, self.du)
        return SOEKernel(self.tol, self.du, k_lo, max(k_hi, k_lo))


def _k_hi(min_lag: float, tol: float, du: float) -> int:
    return math.ceil(math.log((-math.log(tol) + 8.0) / min_lag) / du)


def _k_lo(max_lag: float, tol: float, du: float) -> int:
    return math.floor((math.log(tol / max_lag) - 2.0) / du) + 1


def soe_nodes(min_lag: float, max_lag: float, tol: float = 1e-10) -> SOEKernel:
    """Nodes for a relative kernel error near ``tol`` on ``[min_lag, max_lag]``."""
    if not (0 < min_lag < max_lag and math.isfinite(max_lag)):
        raise ValueError(f"need 0 < min_lag < max_lag < inf, got min_lag={min_lag!r}, max_lag={max_lag!r}")
    if not (1e-15 <= tol < 1e-2):
        raise ValueError(f"soe_tol must be in [1e-15, 1e-2), got {tol!r}")
    du = soe_lattice_step(tol)
    return SOEKernel(float(tol), du, _k_lo(max_lag, tol, du), _k_hi(min_lag, tol, du))


def soe_weights(kernel: SOEKernel, alpha: float) -> np.ndarray:
    """Weights (one per node of ``kernel.lam``, the tail first) for ``x^(alpha-1)/Gamma(alpha)``."""
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1) for the SOE kernel, got {alpha!r}")
    mu = 1.0 - alpha
    c = 1.0 / (gamma(alpha) * gamma(mu))
    du = kernel.du
    w = c * du * np.exp(mu * kernel.u)
    # lattice tail: sum_{k < k_lo} du e^{mu k du} = du e^{mu (k_lo - 1) du} / (1 - e^{-mu du})
    tail = c * du * math.exp(mu * du * (kernel.k_lo - 1)) / (-math.expm1(-mu * du))
    return np.concatenate([[tail], w])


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
