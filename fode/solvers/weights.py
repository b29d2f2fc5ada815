"""Product-integration and convolution-quadrature weights for Caputo/Volterra problems.

The Volterra form of ``D^a y = f`` is ``y(t) = T(t) + I^a f(t)`` with the Riemann-Liouville
integral ``I^a f(t) = 1/Gamma(a) int_{t0}^t (t-s)^(a-1) f(s) ds``. Product-integration (PI)
rules replace ``f`` by an interpolant on the grid and integrate the kernel exactly
(Diethelm-Ford-Freed 2002, Garrappa 2010). On a uniform grid the weights are a convolution,
scaled by ``h^a``:

* rectangle (left endpoint, explicit):  ``b_k = ((k+1)^a - k^a) / Gamma(a+1)``
* trapezoid (piecewise linear):        ``c_k = ((k+1)^(a+1) - 2 k^(a+1) + (k-1)^(a+1)) / Gamma(a+2)``,
  ``c_0 = 1/Gamma(a+2)``, with the first-node correction
  ``A_{n,0} = ((n-1)^(a+1) - (n-1-a) n^a) / Gamma(a+2)``.

The differences cancel catastrophically for large ``k`` if taken literally (relative error of
order ``eps * k`` and ``eps * k^2``); here they are evaluated through ``expm1``/``log1p`` and a
binomial series, accurate to a few ulps for every ``k``.

Non-uniform grids (events, the stepper) use :func:`interval_moments`, the exact integrals of
the kernel against the two linear hat functions on one interval, evaluated stably.
"""

from __future__ import annotations

import numpy as np
from scipy.special import binom, gamma

__all__ = [
    "rectangle_weights",
    "trapezoid_weights",
    "trapezoid_first_correction",
    "interval_moments",
    "pi_weights_at",
]


def _forward_difference_power(k: np.ndarray, p: float) -> np.ndarray:
    """``(k+1)^p - k^p`` for integers ``k >= 0`` without cancellation."""
    k = np.asarray(k, dtype=float)
    out = np.empty_like(k)
    zero = k == 0
    out[zero] = 1.0
    kk = k[~zero]
    out[~zero] = kk**p * np.expm1(p * np.log1p(1.0 / kk))
    return out


def _second_difference_power(k: np.ndarray, p: float) -> np.ndarray:
    """``(k+1)^p - 2 k^p + (k-1)^p`` for integers ``k >= 1`` without cancellation.

    For ``k >= 3`` it uses ``k^p * 2 * sum_m binom(p, 2m) k^(-2m)`` (the odd terms cancel).
    """
    k = np.asarray(k, dtype=float)
    out = np.empty_like(k)
    small = k < 3
    ks = k[small]
    # (k+1)^p - 2 k^p + (k-1)^p = k^p expm1(p log1p(1/k)) - (k-1)^p expm1(p log1p(1/(k-1)))
    out[small] = (ks + 1) ** p - 2 * ks**p + (ks - 1) ** p
    one = ks == 1
    out[small] = np.where(one, 2.0 * np.expm1((p - 1.0) * np.log(2.0)), out[small])
    kl = k[~small]
    if kl.size:
        x2 = kl ** (-2.0)
        acc = np.zeros_like(kl)
        term_power = np.ones_like(kl)
        for m in range(1, 20):  # x^2 <= 1/9: 19 terms reach double precision
            term_power = term_power * x2
            acc += binom(p, 2 * m) * term_power
        out[~small] = 2.0 * kl**p * acc
    return out


_CHUNK = 1 << 15


def _chunked(func, k: np.ndarray, *args) -> np.ndarray:
    """Apply an elementwise ``func(k, *args)`` in chunks (bounded temporary memory)."""
    out = np.empty(k.shape)
    for i in range(0, k.size, _CHUNK):
        out[i : i + _CHUNK] = func(k[i : i + _CHUNK], *args)
    return out


def rectangle_weights(alpha: float, n: int) -> np.ndarray:
    r"""Explicit PI rectangle weights :math:`b_0, \dots, b_{n-1}` (times :math:`h^\alpha`
    they integrate).

    :math:`b_k = ((k+1)^\alpha - k^\alpha) / \Gamma(\alpha + 1)`, used as
    :math:`y_m = T_m + h^\alpha \sum_{j<m} b_{m-1-j} f_j`; evaluated as
    :math:`k^\alpha \operatorname{expm1}(\alpha \operatorname{log1p}(1/k))`, without the
    cancellation of the literal difference at large ``k``.

    Parameters
    ----------
    alpha : float
        Order, > 0.
    n : int
        Number of weights.

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    Small ``k`` against the formula, and :math:`k = 10^6` against mpmath at 40 digits:

    >>> import math
    >>> import mpmath
    >>> from fode.solvers.weights import rectangle_weights
    >>> a = 0.3
    >>> rectangle_weights(a, 3).round(12).tolist()
    [1.114242508547, 0.257550930962, 0.17743727748]
    >>> [round(((k + 1) ** a - k ** a) / math.gamma(a + 1), 12) for k in range(3)]
    [1.114242508547, 0.257550930962, 0.17743727748]
    >>> mpmath.mp.dps = 40
    >>> k = mpmath.mpf(10) ** 6
    >>> ref = float(((k + 1) ** a - k ** a) / mpmath.gamma(a + 1))
    >>> bool(abs(rectangle_weights(a, 10 ** 6 + 1)[-1] / ref - 1) < 1e-14)
    True
    >>> mpmath.mp.dps = 15
    """
    k = np.arange(n, dtype=float)
    out = _chunked(_forward_difference_power, k, alpha)
    out /= gamma(alpha + 1.0)
    return out


def trapezoid_weights(alpha: float, n: int) -> np.ndarray:
    r"""PI trapezoid convolution weights :math:`c_0, \dots, c_{n-1}`.

    :math:`c_0 = 1/\Gamma(\alpha+2)`,
    :math:`c_k = ((k+1)^{\alpha+1} - 2 k^{\alpha+1} + (k-1)^{\alpha+1}) / \Gamma(\alpha+2)`,
    used as :math:`y_m = T_m + h^\alpha (\sum_{j=0}^{m} c_{m-j} f_j + (A_{m,0} - c_m) f_0)`
    (see :func:`trapezoid_first_correction` for the first-node term). For :math:`k \ge 3` the
    second difference is a binomial series in :math:`k^{-2}`, free of cancellation.

    Parameters
    ----------
    alpha : float
        Order, > 0.
    n : int
        Number of weights.

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> import math
    >>> from fode.solvers.weights import trapezoid_weights
    >>> a = 0.3
    >>> trapezoid_weights(a, 4).round(12).tolist()
    [0.857109621959, 0.39623220148, 0.211354539599, 0.156696841801]
    >>> g = math.gamma(a + 2)
    >>> [round(1 / g, 12)] + [round(((k + 1) ** (a + 1) - 2 * k ** (a + 1) + (k - 1) ** (a + 1)) / g, 12)
    ...                       for k in range(1, 4)]
    [0.857109621959, 0.39623220148, 0.211354539599, 0.156696841801]
    """
    k = np.arange(n, dtype=float)
    out = np.empty(n)
    out[0] = 1.0
    if n > 1:
        out[1:] = _chunked(_second_difference_power, k[1:], alpha + 1.0)
    out /= gamma(alpha + 2.0)
    return out


def trapezoid_first_correction(alpha: float, n: int) -> np.ndarray:
    r"""First-node corrections :math:`A_{m,0} - c_m` for :math:`m = 0, \dots, n-1`.

    :math:`A_{m,0} = ((m-1)^{\alpha+1} - (m-1-\alpha) m^\alpha)/\Gamma(\alpha+2)` is the
    weight of the first node; with :math:`c_m` of :func:`trapezoid_weights` the difference
    is :math:`(2 m^{\alpha+1} - (m+1)^{\alpha+1} - (m-1-\alpha) m^\alpha) / \Gamma(\alpha+2)`,
    computed as :math:`m^{\alpha+1} [1 + (1 + \alpha)/m - (1+1/m)^{\alpha+1}]` (a series in
    :math:`1/m` for :math:`m > 8`). Zero at :math:`m = 0` by convention.

    Parameters
    ----------
    alpha : float
        Order, > 0.
    n : int
        Number of values.

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> import math
    >>> from fode.solvers.weights import trapezoid_first_correction
    >>> a = 0.3
    >>> trapezoid_first_correction(a, 4).round(12).tolist()
    [0.0, -0.139099314892, -0.092902923529, -0.07216248785]
    >>> g = math.gamma(a + 2)
    >>> [round(((m - 1) ** (a + 1) - (m - 1 - a) * m ** a) / g
    ...        - ((m + 1) ** (a + 1) - 2 * m ** (a + 1) + (m - 1) ** (a + 1)) / g, 12) for m in range(1, 4)]
    [-0.139099314892, -0.092902923529, -0.07216248785]
    """
    m = np.arange(n, dtype=float)
    out = np.zeros(n)
    if n > 1:
        out[1:] = _chunked(_first_correction_unscaled, m[1:], alpha + 1.0)
    out /= gamma(alpha + 2.0)
    return out


def _first_correction_unscaled(mm: np.ndarray, p: float) -> np.ndarray:
    """``-m^p [(1+x)^p - 1 - p x]`` with ``x = 1/m``: series for small ``x``, else direct."""
    x = 1.0 / mm
    val = np.empty_like(mm)
    small = x < 0.125
    xs = x[small]
    acc = np.zeros_like(xs)
    xp = xs.copy()
    for j in range(2, 26):
        xp *= xs
        acc += binom(p, j) * xp
    val[small] = acc
    xl = x[~small]
    val[~small] = np.expm1(p * np.log1p(xl)) - p * xl
    return -(mm**p) * val


# Gauss-Legendre nodes on [0, 1] for the smooth (far) intervals of interval_moments.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


def interval_moments(far: np.ndarray, near: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Kernel moments of intervals, for product integration on any grid.

    For an interval :math:`[s_j, s_{j+1}]` and evaluation time :math:`T` put
    ``far`` :math:`= T - s_j` and ``near`` :math:`= T - s_{j+1}` (``far > near >= 0``):

    .. math::

        M_0 = \frac{1}{\Gamma(\alpha)} \int_{s_j}^{s_{j+1}} (T-s)^{\alpha-1}\, ds, \qquad
        M_1 = \frac{1}{\Gamma(\alpha)} \int_{s_j}^{s_{j+1}} (T-s)^{\alpha-1}
              \frac{s - s_j}{s_{j+1} - s_j}\, ds,

    so that the hat-function weights are :math:`M_0 - M_1` (left node) and :math:`M_1` (right
    node). Intervals next to :math:`T` (``near < length``) use the closed forms; far
    intervals, where the closed forms cancel, use 16-point Gauss-Legendre on the smooth
    integrand (relative error below 1e-15 since the singularity is at least one interval
    length away). A zero-length interval has zero moments.

    Parameters
    ----------
    far, near : array_like
        Distances of the intervals' ends from :math:`T` (broadcast together).
    alpha : float
        Order, > 0.

    Returns
    -------
    M0, M1 : ndarray
        The moments, 1-D.

    Examples
    --------
    A near interval (closed form) and a far one (Gauss-Legendre), against adaptive quadrature:

    >>> import math
    >>> import numpy as np
    >>> from scipy.integrate import quad
    >>> from fode.solvers.weights import interval_moments
    >>> a = 0.3
    >>> m0, m1 = interval_moments(np.array([1.0, 5.0]), np.array([0.5, 4.0]), a)
    >>> m0.round(12).tolist(), m1.round(12).tolist()
    ([0.209196360858, 0.116928642477], [0.112983751853, 0.059984971994])
    >>> [(round(quad(lambda u: u ** (a - 1), n, f)[0] / math.gamma(a), 12),
    ...   round(quad(lambda u: u ** (a - 1) * (f - u) / (f - n), n, f)[0] / math.gamma(a), 12))
    ...  for f, n in [(1.0, 0.5), (5.0, 4.0)]]
    [(0.209196360858, 0.112983751853), (0.116928642477, 0.059984971994)]
    """
    far = np.atleast_1d(np.asarray(far, dtype=float))
    near = np.atleast_1d(np.asarray(near, dtype=float))
    length = far - near
    g1 = gamma(alpha + 1.0)
    g2 = gamma(alpha + 2.0)
    m0 = np.empty(np.broadcast(far, near).shape)
    m1 = np.empty_like(m0)
    close = (near < length) | (length <= 0)
    # closed forms with u = T - s: M0 = (far^a - near^a)/Gamma(a+1) and
    # M1 = [far (far^a - near^a)/Gamma(a+1) - a (far^(a+1) - near^(a+1))/Gamma(a+2)] / L
    fc, nc, lc = far[close], near[close], length[close]
    fa, na = fc**alpha, nc**alpha
    m0[close] = (fa - na) / g1
    with np.errstate(invalid="ignore", divide="ignore"):  # a zero-length interval has no weight
        m1[close] = np.where(lc > 0, (fc * (fa - na) / g1 - alpha * (fc * fa - nc * na) / g2) / lc, 0.0)
    ff, nf, lf = far[~close], near[~close], length[~close]
    if ff.size:
        # u = near + L x, integrand u^(a-1) * {1, (1-x)}  (s - s_j)/L = (far-u)/L = 1 - x
        u = nf[:, None] + lf[:, None] * _GL_X[None, :]
        ua = u ** (alpha - 1.0)
        ga = gamma(alpha)
        m0[~close] = lf * (ua @ _GL_W) / ga
        m1[~close] = lf * (ua @ (_GL_W * (1.0 - _GL_X))) / ga
    return m0, m1


def pi_weights_at(nodes: np.ndarray, T: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    r"""PI weights at time ``T`` for the grid ``nodes`` (increasing, ``nodes[-1] <= T``).

    Rectangle: :math:`I^\alpha f(T) \approx \sum_j \mathrm{rect}_j f_j` with ``f``
    piecewise constant (left endpoints) on ``[nodes[0], T]``, the last piece
    ``[nodes[-1], T]`` taking ``f(nodes[-1])``. Trapezoid:
    :math:`I^\alpha f(T) \approx \sum_j \mathrm{trap}_j f_j + \mathrm{trap}_T f(T)` with
    ``f`` piecewise linear through the nodes and ``T``.

    Parameters
    ----------
    nodes : array_like, shape (n,)
        The grid, increasing; its first node is the lower terminal.
    T : float
        Evaluation time, ``T >= nodes[-1]``.
    alpha : float
        Order, > 0.

    Returns
    -------
    rect : ndarray, shape (n,)
        Rectangle weights, one per node.
    trap : ndarray, shape (n + 1,)
        Trapezoid weights, the last one for ``f(T)``.

    Examples
    --------
    Both rules integrate a constant exactly, :math:`I^\alpha 1 (T) = T^\alpha / \Gamma(\alpha+1)`,
    and the trapezoid also :math:`f(s) = s`, :math:`I^\alpha s (T) = T^{\alpha+1} / \Gamma(\alpha+2)`:

    >>> import math
    >>> import numpy as np
    >>> from fode.solvers.weights import pi_weights_at
    >>> a, T = 0.3, 1.5
    >>> nodes = np.array([0.0, 0.3, 1.0])
    >>> rect, trap = pi_weights_at(nodes, T, a)
    >>> round(float(rect.sum()), 12), round(T ** a / math.gamma(a + 1), 12)
    (1.258366362384, 1.258366362384)
    >>> round(float(trap @ np.append(nodes, T)), 12), round(T ** (a + 1) / math.gamma(a + 2), 12)
    (1.451961187366, 1.451961187366)
    """
    nodes = np.asarray(nodes, dtype=float)
    pts = np.append(nodes, T)
    far = T - pts[:-1]
    near = T - pts[1:]
    m0, m1 = interval_moments(far, near, alpha)
    rect = m0
    trap = np.zeros(len(pts))
    trap[:-1] += m0 - m1
    trap[1:] += m1
    return rect, trap
