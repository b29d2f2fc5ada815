r"""Arbitrary-precision Mittag-Leffler reference values (mpmath).

.. math::

    E^{\gamma}_{\alpha,\beta}(z) = \sum_{k=0}^{\infty}
        \frac{(\gamma)_k\, z^k}{k!\, \Gamma(\alpha k + \beta)}

is evaluated by one of three independent routes, whichever is reliable at the point:

* the power series, at a working precision chosen from the size of its terms (they grow
  like :math:`\exp(|z|^{1/\alpha})` before they decay) and checked a posteriori against the
  accumulated rounding error (:math:`\sum |\text{terms}| \cdot 10^{-wp}`) -- raised until
  the result has ``dps`` correct digits;
* for :math:`\gamma = 1` and large :math:`R = |z|^{1/\alpha}`: the residues of the poles
  :math:`s_k` of the Laplace transform :math:`s^{\alpha-\beta}/(s^\alpha - z)`
  (:math:`s_k^\alpha = z`, :math:`|\arg s_k| \le \pi`) plus the algebraic asymptotic series
  :math:`-\sum_{j=1}^{M} z^{-j} / \Gamma(\beta - \alpha j)`, accepted only when an explicit
  bound of the remainder (Hankel contour at angle :math:`\phi`, see
  ``_log_remainder_bounds``) is below :math:`10^{-(dps+2)} |E|`;
* otherwise ``mpmath.quad`` on a Hankel contour (rays :math:`\arg s = \pm\phi`, an arc
  :math:`|s| = \rho`) plus the residues of the poles to its right (for :math:`\gamma \ne 1`
  only where the contour encloses no branch point: :math:`0 < \alpha < 1` and
  :math:`|\arg z| > \alpha\pi`, as in Garrappa 2015).

mpmath has no Mittag-Leffler function of its own; this module is the project's
independent reference (solver tests, exact-solution catalogue, contact analytics).
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np

__all__ = ["mittag_leffler_mp", "mittag_leffler_ref"]

#: largest R = |z|^(1/alpha) for which the power series is used (cost ~ R/alpha terms at
#: ~R/ln(10) extra digits)
SERIES_R_MAX = 1200.0
_LN10 = math.log(10.0)
_COEFF_CACHE: dict[tuple, list] = {}


def _mpify(x):
    if isinstance(x, (mp.mpf, mp.mpc)):
        return x
    if isinstance(x, (complex, np.complexfloating)):
        x = complex(x)
        if x.imag == 0.0:
            return mp.mpc(x.real, 0.0)
        return mp.mpc(x.real, x.imag)
    if isinstance(x, (np.floating, np.integer)):
        return mp.mpf(float(x)) if isinstance(x, np.floating) else mp.mpf(int(x))
    return mp.mpmathify(x)


def _check_real(name: str, value, positive: bool = False):
    v = _mpify(value)
    if isinstance(v, mp.mpc):
        if v.imag != 0:
            raise ValueError(f"{name} must be real, got {value!r}")
        v = v.real
    if not mp.isfinite(v) or (positive and v <= 0):
        rng = "a finite real number > 0" if positive else "a finite real number"
        raise ValueError(f"{name} must be {rng}, got {value!r}")
    return v


def _coefficients(alpha, beta, gamma, wp: int, n: int) -> list:
    """c_k = (gamma)_k / (k! Gamma(alpha k + beta)), k < n, at wp digits (cached)."""
    key = (mp.nstr(alpha, 60), mp.nstr(beta, 60), mp.nstr(gamma, 60), wp)
    c = _COEFF_CACHE.setdefault(key, [])
    if len(c) < n:
        with mp.workdps(wp):
            a, b, g = mp.mpf(alpha), mp.mpf(beta), mp.mpf(gamma)
            if not c:
                c.append(mp.rgamma(b))
            # (gamma)_k / k! by recurrence; 1/Gamma fresh for each k (alpha irrational)
            poch = mp.mpf(1)
            for k in range(1, len(c)):
                poch = poch * (g + k - 1) / k
            for k in range(len(c), n):
                poch = poch * (g + k - 1) / k
                c.append(poch * mp.rgamma(a * k + b))
    return c


def _series(z, alpha, beta, gamma, dps: int):
    """Power series with a working precision grown until rounding is below 10^-dps |E|."""
    absz = float(abs(z))
    logR = math.log(absz) / float(alpha) if absz > 0 else -math.inf
    R = math.exp(logR) if logR < 700 else math.inf
    # the largest term is ~ exp(R) * R^(|gamma|...) ; start with that many extra digits
    # (gamma)_k / k! only adds a power of k to the terms' growth
    wp = dps + 12 + int(R / _LN10) + int(abs(float(gamma) - 1.0) * math.log10(2.0 + R / float(alpha))) + 5
    for _attempt in range(6):
        wp = int(math.ceil(wp / 10.0) * 10)
        with mp.workdps(wp):
            zz = mp.mpmathify(z)
            total = mp.mpf(0)
            abs_total = mp.mpf(0)
            zk = mp.mpf(1)
            k = 0
            n_have = 0
            coeff: list = []
            # past the peak (alpha k > R + |beta| + 2), stop once the terms are negligible
            k_peak = (R + abs(float(beta)) + 2.0) / float(alpha) + 2.0 * abs(float(gamma)) + 2
            tiny = mp.mpf(10) ** (-wp)
            small_run = 0
            while True:
                if k >= n_have:
                    n_have = max(64, 2 * n_have)
                    coeff = _coefficients(alpha, beta, gamma, wp, n_have)
                term = coeff[k] * zk
                total += term
                at = abs(term)
                abs_total += at
                if k > k_peak:
                    if at <= tiny * max(abs(total), abs_total * tiny):
                        small_run += 1
                        if small_run >= 3:
                            break
                    else:
                        small_run = 0
                k += 1
                if k > 2_000_000:
                    raise RuntimeError("Mittag-Leffler series did not converge")
                zk *= zz
            # rounding error of the sum: a few ulps of every term
            err = abs_total * tiny * (10 + k) * 4
            if err <= mp.mpf(10) ** (-(dps + 2)) * abs(total) or total == 0 and abs_total == 0:
                return total, wp
            # not enough digits: add what is missing (cancellation was underestimated), retry
            target = mp.mpf(10) ** (-(dps + 2)) * max(abs(total), tiny * abs_total)
            missing = float(mp.log10(err / target))
            wp = wp + int(math.ceil(missing)) + 10
    return total, wp  # near a zero of E: accurate in absolute terms (10^-dps * sum|terms|)


def _poles(z, alpha):
    """s_k with s_k^alpha = z (principal branch), arg s_k in (-pi, pi]; (s_k, log s_k)."""
    theta = mp.arg(z)
    logabs = mp.log(abs(z)) / alpha
    lo = (-alpha * mp.pi - theta) / (2 * mp.pi)
    hi = (alpha * mp.pi - theta) / (2 * mp.pi)
    kmin = int(mp.floor(lo)) + 1
    kmax = int(mp.floor(hi))
    out = []
    for k in range(kmin, kmax + 1):
        ang = (theta + 2 * k * mp.pi) / alpha
        if -mp.pi < ang <= mp.pi:
            logs = mp.mpc(logabs, ang)
            out.append((mp.exp(logs), logs))
    return out


def _angle_distance(x, y) -> float:
    """distance of two angles on the circle, in [0, pi]."""
    d = float(abs(x - y)) % (2 * math.pi)
    return min(d, 2 * math.pi - d)


def _log_remainder_bounds(
    absz: float, theta: float, alpha: float, beta: float, phi: float, log_target: float
) -> tuple[float, int]:
    """(log bound, M): the first M whose remainder bound is below exp(log_target), else the best.

    R_M = (1/2 pi i) int_H e^s s^(alpha-beta) (s^alpha/z)^M / (s^alpha - z) ds on the rays
    arg s = +-phi (pi/2 < phi <= pi): |R_M| <= Gamma(x) / (pi |cos phi|^x |z|^M d) with
    x = alpha (M+1) - beta + 1 > 0 and d the distance of z from the rays r^alpha e^(+-i alpha phi).
    """
    delta = min(_angle_distance(theta, alpha * phi), _angle_distance(theta, -alpha * phi))
    d = absz if delta >= math.pi / 2 else absz * math.sin(delta)
    if d <= 0:
        return math.inf, 0
    c = -math.cos(phi)
    logz = math.log(absz)
    const = math.log(math.pi * d)
    best = (math.inf, 0)
    prev = math.inf
    for M in range(0, 50000):
        x = alpha * (M + 1) - beta + 1.0
        if x <= 0:
            continue
        lb = math.lgamma(x) - x * math.log(c) - M * logz - const
        if lb < best[0]:
            best = (lb, M)
        if lb <= log_target or (lb > prev and M > 2):
            break
        prev = lb
    return best


def _asymptotic(z, alpha, beta, dps: int):
    """Residues + algebraic series with a remainder bound; None where the bound is too weak."""
    absz = float(abs(z))
    theta = float(mp.arg(z))
    af, bf = float(alpha), float(beta)
    log_target = -(dps + 8) * _LN10 - 2.0 * math.log1p(absz)
    best = (math.inf, None, 0)
    for phi in (math.pi, 0.9 * math.pi, 0.8 * math.pi, 0.7 * math.pi):
        lb, M = _log_remainder_bounds(absz, theta, af, bf, phi, log_target)
        if lb < best[0]:
            best = (lb, phi, M)
        if lb <= log_target:
            break
    log_bound, phi, M = best
    if phi is None:
        return None
    wp = dps + 15
    with mp.workdps(wp):
        zz = mp.mpmathify(z)
        a, b = mp.mpf(alpha), mp.mpf(beta)
        res_all = mp.mpf(0)
        res_outside = mp.mpf(0)  # poles between the rays at +-phi and the cut
        for s, logs in _poles(zz, a):
            r = mp.exp(s + (1 - b) * logs) / a
            res_all += r
            if abs(mp.im(logs)) >= phi:
                res_outside += abs(r)
        alg = mp.mpf(0)
        zinv = 1 / zz
        zj = mp.mpf(1)
        for j in range(1, M + 1):
            zj *= zinv
            alg -= zj * mp.rgamma(b - a * j)
        E = res_all + alg
        bound = mp.exp(log_bound) + res_outside
        if bound <= mp.mpf(10) ** (-(dps + 2)) * abs(E):
            return E
    return None


def _quad(z, alpha, beta, gamma, dps: int):
    """Hankel-contour integral (mpmath.quad) plus residues of the poles right of it."""
    wp = dps + 20
    with mp.workdps(wp):
        zz = mp.mpmathify(z)
        a, b, g = mp.mpf(alpha), mp.mpf(beta), mp.mpf(gamma)
        R = abs(zz) ** (1 / a)
        poles = _poles(zz, a)
        one = g == 1
        if not one:
            theta = abs(mp.arg(zz))
            if not (a < 1 and theta > a * mp.pi):
                raise ValueError(
                    "gamma != 1 needs 0 < alpha < 1 and |arg z| > alpha*pi where the power "
                    f"series is too costly (|z|^(1/alpha) = {float(R):.4g} > {SERIES_R_MAX})"
                )
            poles = []
        # ray angle: as far as possible from the pole angles, preferring phi near pi
        cands = [mp.pi * c for c in (0.95, 0.9, 0.85, 0.8, 0.75, 0.7, 0.65, 0.6)]
        pole_args = [mp.im(lg) for _, lg in poles]

        def score(phi):
            if not pole_args:
                return math.pi
            return min(min(_angle_distance(pa, phi), _angle_distance(pa, -phi)) for pa in pole_args)

        phi = max(cands, key=lambda p: (round(score(p), 3), p))
        rho = min(mp.mpf(1), R / 2)

        def f(s):
            ls = mp.log(s)
            return mp.exp(s + (a * g - b) * ls - g * mp.log(mp.exp(a * ls) - zz))

        eip, eim = mp.expjpi(phi / mp.pi), mp.expjpi(-phi / mp.pi)

        def rays(r):
            return f(r * eip) * eip - f(r * eim) * eim

        def arc(t):
            s = rho * mp.expj(t)
            return f(s) * 1j * s

        decay = -mp.cos(phi)
        pts = [rho] + [rho + (mp.mpf(2) ** j) / decay for j in range(0, 12)] + [mp.inf]
        I1, e1 = mp.quad(rays, pts, error=True, maxdegree=10)
        I2, e2 = mp.quad(arc, [-phi, 0, phi], error=True, maxdegree=10)
        E = (I1 + I2) / (2j * mp.pi)
        for s, logs in poles:
            if abs(mp.im(logs)) < phi and abs(s) > rho:
                E += mp.exp(s + (1 - b) * logs) / a
        err = (e1 + e2) / (2 * mp.pi)
        if err > mp.mpf(10) ** (-(dps + 1)) * max(abs(E), mp.mpf(10) ** (-wp)):
            raise RuntimeError(f"mpmath.quad reached only {float(err):.3g} for E({z}) ")
        return E


def mittag_leffler_mp(z, alpha, beta=1, gamma=1, dps: int = 30):
    r"""Mittag-Leffler function :math:`E^{\gamma}_{\alpha,\beta}(z)` to ``dps`` significant digits (mpmath).

    Parameters
    ----------
    z : float, complex, mpf, mpc or str
        Real or complex finite argument; floats are taken as the exact binary numbers they are.
    alpha : real
        Order :math:`\alpha > 0`.
    beta : real, optional
        Second parameter, default 1.
    gamma : real, optional
        Prabhakar parameter, default 1. Where the power series is too costly
        (:math:`|z|^{1/\alpha} >` :data:`SERIES_R_MAX`), :math:`\gamma \ne 1` needs
        :math:`0 < \alpha < 1` and :math:`|\arg z| > \alpha\pi`.
    dps : int, optional
        Number of correct significant digits wanted, an integer ``>= 5`` (default 30).

    Returns
    -------
    mpmath.mpf or mpmath.mpc
        An ``mpf`` for real ``z`` (the function is then real) and an ``mpc`` otherwise,
        rounded to ``dps`` digits. Near a zero of ``E`` the result is accurate to
        :math:`10^{-dps}` times the size of the series terms.

    Raises
    ------
    ValueError
        If ``dps`` is not an integer ``>= 5``; if ``z`` is not a finite number; if ``alpha``
        is not a finite real ``> 0``, or ``beta`` or ``gamma`` not finite reals; if
        :math:`\gamma \ne 1` at a point that neither the series nor the contour can take.
    RuntimeError
        If the power series did not converge or the quadrature missed its tolerance (and no
        other route applies).

    Examples
    --------
    :math:`E_{1/2}(-x) = e^{x^2} \operatorname{erfc}(x)` (closed form, evaluated by mpmath):

    >>> import mpmath as mp
    >>> from fode.verification.reference import mittag_leffler_mp
    >>> v = mittag_leffler_mp(-1, 0.5, dps=25)
    >>> print(mp.nstr(v, 20))
    0.42758357615580700441
    >>> with mp.workdps(25):
    ...     print(mp.nstr(mp.e * mp.erfc(1), 20))
    0.42758357615580700441

    Large negative argument (asymptotic route), against the same closed form at ``x = 30``:

    >>> print(mp.nstr(mittag_leffler_mp(-30.0, 0.5, dps=20), 15))
    0.0187958888614168
    >>> with mp.workdps(40):
    ...     print(mp.nstr(mp.exp(900) * mp.erfc(30), 15))
    0.0187958888614168

    Complex argument, :math:`E_1(i\pi) = e^{i\pi} = -1`; the float ``math.pi`` is taken
    exactly, so the imaginary part is :math:`\sin(\texttt{math.pi})`, not 0:

    >>> import math
    >>> w = mittag_leffler_mp(1j * math.pi, 1)
    >>> print(mp.nstr(w.real, 15), mp.nstr(w.imag, 8), f"{math.sin(math.pi):.7e}")
    -1.0 1.2246468e-16 1.2246468e-16

    >>> mittag_leffler_mp(1.0, -0.5)
    Traceback (most recent call last):
        ...
    ValueError: alpha must be a finite real number > 0, got -0.5
    """
    if not isinstance(dps, (int, np.integer)) or dps < 5:
        raise ValueError(f"dps must be an integer >= 5, got {dps!r}")
    dps = int(dps)
    with mp.workdps(dps + 20):
        zz = _mpify(z)
        if not isinstance(zz, (mp.mpf, mp.mpc)):
            raise ValueError(f"z must be a real or complex number, got {z!r}")
        if not mp.isfinite(zz):
            raise ValueError(f"z must be finite, got {z!r}")
        a = _check_real("alpha", alpha, positive=True)
        b = _check_real("beta", beta)
        g = _check_real("gamma", gamma)
        real_z = isinstance(zz, mp.mpf) or mp.im(zz) == 0
        if real_z:
            zz = mp.mpf(mp.re(zz))
    E = _evaluate(zz, a, b, g, dps)
    with mp.workdps(dps):
        if real_z:
            return +mp.re(E)
        return +mp.mpc(E)


_SERIES_CHEAP_R = 150.0


def _evaluate(z, a, b, g, dps: int):
    """Choose the route: asymptotic (bounded remainder), cheap series, quad, costly series."""
    if z == 0 or g == 0:
        with mp.workdps(dps + 5):
            return mp.rgamma(b)
    logR = float(mp.log(abs(z))) / float(a)
    R = math.exp(min(logR, 700.0))
    if g == 1 and R > 0.7 * (dps + 2) * _LN10:
        E = _asymptotic(z, a, b, dps)
        if E is not None:
            return E
    if R <= _SERIES_CHEAP_R:
        return _series(z, a, b, g, dps)[0]
    try:
        return _quad(z, a, b, g, dps)
    except (RuntimeError, ValueError):
        if R <= SERIES_R_MAX:
            return _series(z, a, b, g, dps)[0]
        raise


def mittag_leffler_ref(z_array, alpha, beta=1, dps: int = 30, *, gamma=1) -> np.ndarray:
    r""":func:`mittag_leffler_mp` on every element of ``z_array``, rounded to a numpy array.

    Parameters
    ----------
    z_array : array_like
        Real or complex numbers (any shape).
    alpha, beta : real
        Parameters of :math:`E_{\alpha,\beta}`, as in :func:`mittag_leffler_mp`.
    dps : int, optional
        Significant digits of each mpmath evaluation (default 30), before rounding to float64.
    gamma : real, optional (keyword only)
        Prabhakar parameter, default 1.

    Returns
    -------
    numpy.ndarray
        Same shape as ``z_array``: float64 for real input, complex128 for complex input.

    Raises
    ------
    ValueError
        If ``z_array`` is not numeric, or as :func:`mittag_leffler_mp`.

    Examples
    --------
    :math:`E_2(-x^2) = \cos x`:

    >>> import numpy as np
    >>> from fode.verification.reference import mittag_leffler_ref
    >>> x = np.array([1.0, 2.0, 3.0])
    >>> e = mittag_leffler_ref(-x**2, 2.0, dps=20)
    >>> print(e.dtype, " ".join(f"{v:.12f}" for v in e))
    float64 0.540302305868 -0.416146836547 -0.989992496600
    >>> print(" ".join(f"{v:.12f}" for v in np.cos(x)))
    0.540302305868 -0.416146836547 -0.989992496600
    """
    z = np.asarray(z_array)
    if z.dtype.kind not in "biufc":
        raise ValueError(f"z_array must be numeric, got dtype {z.dtype}")
    complex_out = z.dtype.kind == "c"
    out = np.empty(z.shape, dtype=complex if complex_out else float)
    flat = z.ravel()
    res = out.reshape(-1)
    for i, zi in enumerate(flat):
        zi = complex(zi) if complex_out else float(zi)
        v = mittag_leffler_mp(zi, alpha, beta, gamma, dps)
        res[i] = complex(v) if complex_out else float(v)
    return out
