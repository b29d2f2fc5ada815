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
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.special import gamma

__all__ = [
    "SOEKernel",
    "soe_lattice_step",
    "soe_nodes",
    "soe_weights",
    "phi_moments",
    "absorb_factors",
    "absorb_row",
    "run_kernel_tolerance",
]

#: the share of a run's tolerance left to the SOE kernel's error (:func:`run_kernel_tolerance`)
KERNEL_SHARE = 1e-2
#: the most and the least accurate kernel an adaptive run is given (:func:`run_kernel_tolerance`)
KERNEL_TOL_RANGE = (1e-12, 1e-4)


def soe_lattice_step(tol: float) -> float:
    r"""Lattice step :math:`\Delta u = \pi^2 / (\log(1/\mathrm{tol}) + 4)`.

    The trapezoidal rule's discretisation error is then near :math:`\mathrm{tol}\, e^{-4}`
    (the integrand is analytic in a strip of half-width :math:`\pi/2`).

    Parameters
    ----------
    tol : float
        Target relative accuracy, in ``(0, 1)``.

    Returns
    -------
    float
        The step :math:`\Delta u`.

    Examples
    --------
    >>> import math
    >>> from fode.solvers.history.soe import soe_lattice_step
    >>> round(soe_lattice_step(1e-10), 12), round(math.pi ** 2 / (10 * math.log(10) + 4), 12)
    (0.365191254354, 0.365191254354)
    """
    return math.pi**2 / (-math.log(tol) + 4.0)


@dataclass(frozen=True)
class SOEKernel:
    r"""Nodes :math:`\lambda = (0, e^{k \Delta u}` for :math:`k_{lo} \le k \le k_{hi})`: the
    tail first, then ascending.

    Usually built by :func:`soe_nodes`; :meth:`covering` widens or narrows it on the same
    lattice.

    Parameters
    ----------
    tol : float
        Target relative accuracy of the kernel.
    du : float
        Lattice step (:func:`soe_lattice_step`).
    k_lo, k_hi : int
        The first and last lattice index of the explicit nodes, ``k_lo <= k_hi``.

    Attributes
    ----------
    lam : ndarray, shape (k_hi - k_lo + 2,)
        The nodes, the tail's :math:`\lambda = 0` first.
    min_lag, max_lag : float
        The ends of the range of lags represented to ``tol``:
        :math:`(\log(1/\mathrm{tol}) + 8) e^{-u_{k_{hi}}}` and
        :math:`\mathrm{tol}\, e^{-2} e^{-u_{k_{lo} - 1}}`.

    Raises
    ------
    ValueError
        If ``k_hi < k_lo``.

    Examples
    --------
    >>> from fode.solvers.history.soe import SOEKernel
    >>> k = SOEKernel(1e-10, 0.5, -2, 1)
    >>> k.size, k.lam.round(6).tolist()
    (5, [0.0, 0.367879, 0.606531, 1.0, 1.648721])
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

    def covering(self, min_lag: float | None = None, max_lag: float | None = None) -> SOEKernel:
        """The kernel on the same lattice whose range is ``[min_lag, max_lag]``.

        Parameters
        ----------
        min_lag, max_lag : float or None, optional
            The new ends of the range; ``None`` keeps that end.

        Returns
        -------
        SOEKernel
            Same ``tol`` and ``du``; the nodes it shares with ``self`` are the same numbers,
            so exponential moments accumulated with ``self`` stay valid for them.

        Examples
        --------
        >>> import numpy as np
        >>> from fode.solvers.history.soe import soe_nodes
        >>> k = soe_nodes(1e-3, 10.0)
        >>> wide = k.covering(min_lag=1e-4)
        >>> wide.size > k.size, wide.min_lag <= 1e-4, np.array_equal(wide.lam[:k.size], k.lam)
        (True, True, True)
        """
        k_hi = self.k_hi if min_lag is None else _k_hi(min_lag, self.tol, self.du)
        k_lo = self.k_lo if max_lag is None else _k_lo(max_lag, self.tol, self.du)
        return SOEKernel(self.tol, self.du, k_lo, max(k_hi, k_lo))


def _k_hi(min_lag: float, tol: float, du: float) -> int:
    return math.ceil(math.log((-math.log(tol) + 8.0) / min_lag) / du)


def _k_lo(max_lag: float, tol: float, du: float) -> int:
    return math.floor((math.log(tol / max_lag) - 2.0) / du) + 1


def soe_nodes(min_lag: float, max_lag: float, tol: float = 1e-10, du: float | None = None) -> SOEKernel:
    r"""Nodes for a relative kernel error near ``tol`` on ``[min_lag, max_lag]``.

    The lattice indices are the smallest range with
    :math:`u_{k_{hi}} \ge \log((\log(1/\mathrm{tol}) + 8) / \mathrm{min\_lag})` and
    :math:`u_{k_{lo} - 1} \le \log(\mathrm{tol} / \mathrm{max\_lag}) - 2` (see the module
    docstring); the kernel's own range contains ``[min_lag, max_lag]``.

    Parameters
    ----------
    min_lag, max_lag : float
        The range of lags, ``0 < min_lag < max_lag < inf``.
    tol : float, optional
        Target relative accuracy in ``[1e-15, 1e-2)``, default 1e-10.
    du : float or None, optional
        The lattice step, at most :func:`soe_lattice_step` of ``tol`` (its default): a finer
        lattice is as accurate, with more nodes (the adaptive loop's kernels share one step
        lattice this way).

    Returns
    -------
    SOEKernel

    Raises
    ------
    ValueError
        If the lags, ``tol`` or ``du`` are outside those ranges.

    Examples
    --------
    The sum of exponentials against the kernel :math:`x^{-0.6} / \Gamma(0.4)` itself, over
    four decades of lags:

    >>> import math
    >>> import numpy as np
    >>> from fode.solvers.history.soe import soe_nodes, soe_weights
    >>> k = soe_nodes(1e-3, 10.0, tol=1e-10)
    >>> k.min_lag <= 1e-3, k.max_lag >= 10.0
    (True, True)
    >>> x = np.array([1e-3, 0.1, 1.0, 10.0])
    >>> approx = np.exp(-np.outer(x, k.lam)) @ soe_weights(k, 0.4)
    >>> bool(np.max(np.abs(approx / (x ** -0.6 / math.gamma(0.4)) - 1)) < 1e-10)
    True
    """
    if not (0 < min_lag < max_lag and math.isfinite(max_lag)):
        raise ValueError(f"need 0 < min_lag < max_lag < inf, got min_lag={min_lag!r}, max_lag={max_lag!r}")
    if not (1e-15 <= tol < 1e-2):
        raise ValueError(f"soe_tol must be in [1e-15, 1e-2), got {tol!r}")
    coarsest = soe_lattice_step(tol)
    if du is None:
        du = coarsest
    elif not 0 < du <= coarsest:
        raise ValueError(f"du must be in (0, {coarsest!r}] for tol={tol!r}, got {du!r}")
    return SOEKernel(float(tol), du, _k_lo(max_lag, tol, du), _k_hi(min_lag, tol, du))


def soe_weights(kernel: SOEKernel, alpha: float) -> np.ndarray:
    r"""Weights for :math:`x^{\alpha - 1} / \Gamma(\alpha)`, one per node of ``kernel.lam``.

    :math:`w_k = \Delta u\, e^{\mu u_k} / (\Gamma(\alpha) \Gamma(\mu))`,
    :math:`\mu = 1 - \alpha`; the tail's weight (first) is the geometric sum of the lattice
    below :math:`k_{lo}`.

    Parameters
    ----------
    kernel : SOEKernel
        The nodes.
    alpha : float
        Order in ``(0, 1)``.

    Returns
    -------
    ndarray, shape (kernel.size,)
        The weights, the tail first.

    Raises
    ------
    ValueError
        If ``alpha`` is not in ``(0, 1)``.

    Examples
    --------
    See :func:`soe_nodes` for the accuracy; the weights are positive:

    >>> from fode.solvers.history.soe import soe_nodes, soe_weights
    >>> w = soe_weights(soe_nodes(0.01, 1.0), 0.5)
    >>> bool(w.min() > 0), w.shape == (soe_nodes(0.01, 1.0).size,)
    (True, True)
    """
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1) for the SOE kernel, got {alpha!r}")
    mu = 1.0 - alpha
    c = 1.0 / (gamma(alpha) * gamma(mu))
    du = kernel.du
    w = c * du * np.exp(mu * kernel.u)
    # lattice tail: sum_{k < k_lo} du e^{mu k du} = du e^{mu (k_lo - 1) du} / (1 - e^{-mu du})
    tail = c * du * math.exp(mu * du * (kernel.k_lo - 1)) / (-math.expm1(-mu * du))
    return np.concatenate([[tail], w])


def run_kernel_tolerance(rtol: float, atol: npt.ArrayLike, y0: npt.ArrayLike) -> float:
    r"""The kernel's relative error for an adaptive run at ``rtol``, ``atol`` from ``y0``.

    The sum of exponentials replaces the kernel :math:`K` of the far history by
    :math:`K (1 + \delta)`, :math:`|\delta| \le \epsilon` (the measured maximum is below
    :math:`0.3\,\epsilon`), so the history term at ``T`` is off by at most
    :math:`\epsilon \int K(T - s) |f(s)| ds = \epsilon\, I^a[|f|](T)`: a defect of the equation,
    carried into ``y`` at its size by a stable problem, whatever the step count. Where ``f`` keeps
    its sign that is :math:`\epsilon |y(T) - y_0| \le \epsilon (|y(T)| + |y_0|)`, and asking it to
    stay below :data:`KERNEL_SHARE` ``c`` of ``atol + rtol |y(T)|`` for every ``|y(T)|`` gives

    .. math:: \epsilon \le c \min_i \min(\mathrm{rtol}, \mathrm{atol}_i / \max(1, |y_{0,i}|))

    (the scale 1 at least: a history of order one from ``y0 = 0``; ``c = 10^-2`` leaves room for a
    history that changes sign). The value is rounded down to an even power of ten, so that runs at
    nearby tolerances share their lattice tables, and kept in :data:`KERNEL_TOL_RANGE`: a run
    asking ``1e-10`` or less keeps the ``1e-12`` kernel (the one every run had before).

    Examples
    --------
    >>> from fode.solvers.history.soe import run_kernel_tolerance
    >>> [run_kernel_tolerance(r, r, [1.0]) for r in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-10)]
    [1e-06, 1e-08, 1e-08, 1e-10, 1e-10, 1e-12]
    >>> run_kernel_tolerance(1e-6, 1e-9, [0.5]), run_kernel_tolerance(1e-4, 1e-4, [100.0])
    (1e-12, 1e-08)
    """
    y = np.maximum(np.abs(np.ravel(np.asarray(y0, dtype=float))), 1.0)
    a = np.broadcast_to(np.ravel(np.asarray(atol, dtype=float)), y.shape)
    need = KERNEL_SHARE * float(np.min(np.minimum(rtol if rtol > 0 else np.inf, a / y)))
    low, high = KERNEL_TOL_RANGE
    if not need < high:  # (also for an infinite or nan need: the loosest kernel)
        return high
    if need <= low:
        return low
    return max(10.0 ** (2 * math.floor(math.log10(need) / 2 + 1e-9)), low)  # (1e-9: decades exactly)


def phi_moments(lam: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Moments :math:`A_0, A_1 = \int_0^h e^{-\lambda (h - u)} (1 - u/h,\ u/h)\, du`.

    :math:`A_1 = h \varphi_2(z)` and :math:`A_0 = h (\varphi_1(z) - \varphi_2(z))` with
    :math:`z = \lambda h`, :math:`\varphi_1 = (1 - e^{-z})/z` and
    :math:`\varphi_2 = (z - 1 + e^{-z})/z^2` (Taylor series below :math:`z = 10^{-3}`, so
    stable for small :math:`\lambda h`, and exact 1/2, 1/2 at :math:`\lambda = 0`).

    Parameters
    ----------
    lam : ndarray
        Nodes, :math:`\lambda \ge 0`.
    h : float
        Interval length, > 0.

    Returns
    -------
    A0, A1 : ndarray
        The moments against the left and right hat functions, shaped like ``lam``.

    Examples
    --------
    Against adaptive quadrature:

    >>> import math
    >>> import numpy as np
    >>> from scipy.integrate import quad
    >>> from fode.solvers.history.soe import phi_moments
    >>> A0, A1 = phi_moments(np.array([0.0, 2.0]), 0.5)
    >>> A0.round(12).tolist(), A1.round(12).tolist()
    ([0.25, 0.132120558829], [0.25, 0.183939720586])
    >>> [round(quad(lambda u, s=s: math.exp(-2.0 * (0.5 - u)) * s(u), 0, 0.5)[0], 12)
    ...  for s in (lambda u: 1 - u / 0.5, lambda u: u / 0.5)]
    [0.132120558829, 0.183939720586]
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


def absorb_factors(lam: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""``(e^{-lam h}, A0, A1)`` for ascending 1-D nodes ``lam`` (a kernel's ``lam``): what one
    interval of length ``h`` contributes to the exponential moments,
    ``U <- e^{-lam h} U + A0 f_left + A1 f_right``.

    The same moments as :func:`phi_moments`, computed for one interval per call (a step's
    absorb): since ``lam`` ascends, the Taylor branch (``lam h < 1e-3``) is a leading slice,
    found by bisection, not a mask; Horner's form of the same series.

    Examples
    --------
    >>> import numpy as np
    >>> from fode.solvers.history.soe import absorb_factors, phi_moments
    >>> lam = np.array([0.0, 1e-4, 0.5, 2.0, 40.0])
    >>> E, A0, A1 = absorb_factors(lam, 0.5)
    >>> B0, B1 = phi_moments(lam, 0.5)
    >>> bool(np.allclose(A0, B0, rtol=1e-15, atol=0) and np.allclose(A1, B1, rtol=1e-15, atol=0))
    True
    >>> bool(np.array_equal(E, np.exp(-lam * 0.5)))
    True
    """
    z = lam * h
    i = int(np.searchsorted(z, PHI_SERIES_BELOW))
    zs = z[:i]
    zl = z[i:]
    em = -np.expm1(-zl)  # 1 - e^-z
    s1, s2 = phi_series(zs)
    c1, c2 = phi_closed(zl, em)
    A1 = h * np.concatenate((s2, c2))
    return np.exp(-z), h * np.concatenate((s1, c1)) - A1, A1


#: below this ``z = lam h`` the phi functions are their Taylor series (:func:`phi_series`)
PHI_SERIES_BELOW = 1e-3


def phi_series(z: Any) -> tuple[Any, Any]:
    r""":math:`(\varphi_1(z), \varphi_2(z))` by their Taylor series to :math:`z^3`, Horner's form
    (``z`` below :data:`PHI_SERIES_BELOW`; a float or an array): the one source of the series of
    :func:`absorb_factors` and of its compiled twin :func:`absorb_row`."""
    return (
        1.0 - z * (0.5 - z * (1.0 / 6.0 - z * (1.0 / 24.0))),
        0.5 - z * (1.0 / 6.0 - z * (1.0 / 24.0 - z * (1.0 / 120.0))),
    )


def phi_closed(z: Any, em: Any) -> tuple[Any, Any]:
    r""":math:`(\varphi_1(z), \varphi_2(z)) = (e_m / z, (z - e_m) / z^2)`, :math:`e_m = 1 - e^{-z}`
    (a float or an array): the closed forms of :func:`absorb_factors` and :func:`absorb_row`."""
    return em / z, (z - em) / (z * z)


def absorb_row(lam: np.ndarray, h: float, E: np.ndarray, A: np.ndarray) -> None:
    r""":func:`absorb_factors` of one interval into the rows of the compiled loops' factor tables:
    ``E[l] = e^{-lam_l h}``, ``A[2 l] = A0_l``, ``A[2 l + 1] = A1_l`` (the same series and closed
    forms, :func:`phi_series`, :func:`phi_closed`, element by element; numba-compatible, the
    compiled loops' landing step). Run as Python its exponentials are numpy's (``absorb_factors``'
    values bit for bit); compiled they are the C library's, which may differ in the last bit.

    Examples
    --------
    >>> import numpy as np
    >>> from fode.solvers.history.soe import absorb_factors, absorb_row
    >>> lam = np.array([0.0, 1e-4, 0.5, 2.0, 40.0])
    >>> E, A = np.empty(5), np.empty(10)
    >>> absorb_row(lam, 0.5, E, A)
    >>> [np.array_equal(x, y) for x, y in zip((E, A[0::2], A[1::2]), absorb_factors(lam, 0.5))]
    [True, True, True]
    """
    for i in range(lam.size):
        z = lam[i] * h
        E[i] = np.exp(-z)
        if z < PHI_SERIES_BELOW:
            p1, p2 = phi_series(z)
        else:
            p1, p2 = phi_closed(z, -np.expm1(-z))
        a1 = h * p2
        A[2 * i] = h * p1 - a1
        A[2 * i + 1] = a1
