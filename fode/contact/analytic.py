"""Analytic references for single-contact rebounds (particle on a plate or reduced mass).

* Linear spring-dashpot ``m z'' + c z' + k z = 0`` (underdamped oscillator,
  ``gamma = c/2m``, ``omega0^2 = k/m``, ``omega^2 = omega0^2 - gamma^2``):

  - ``release="overlap"`` (the overlap returns to zero): ``t_c = pi/omega``,
    ``e = exp(-gamma pi/omega)``; an overdamped contact (``gamma >= omega0``) never releases.
  - ``release="force"`` (Schwager & Poschel 2007, the force ``c z' + k z`` reaches zero):
    ``t_c = (pi - atan2(2 gamma omega, omega^2 - gamma^2)) / omega`` for ``gamma < omega0``,
    ``t_c = atanh(2 gamma kappa / (gamma^2 + kappa^2)) / kappa`` with
    ``kappa^2 = gamma^2 - omega0^2`` when overdamped (``2/gamma`` at critical damping);
    in every case ``e = exp(-gamma t_c)``.

* Walton-Braun: ``e = sqrt(k/k_u)``; loading lasts ``pi/2 sqrt(m/k)``, unloading to the
  plastic overlap ``pi/2 sqrt(m/k_u)``; with ``release="overlap"`` the free flight across
  the plastic dent adds ``z_p / (e v0) = sqrt(m/k) (1 - e^2)/e``.

* Fractional law ``m z'' + K D^a z = F`` (``K = c^a k^(1-a)``, ``lam = K/m``, ``g = 2-a``,
  time scale ``T = lam^(-1/g)``, ``tau = t/T``; by Laplace transform)::

      z(t)  = v0 T tau E_{g,2}(-tau^g) + (F/m) T^2 tau^2 E_{g,3}(-tau^g)
      z'(t) = v0 E_{g,1}(-tau^g)       + (F/m) T   tau  E_{g,2}(-tau^g)
      P(t)  = F (1 - E_{g,1}(-tau^g))  + (m v0 / T) tau^(g-1) E_{g,g}(-tau^g)

  Unloaded, ``e(a) = -E_{g,1}(-tau1^g)`` at the first positive zero ``tau1`` of
  ``tau E_{g,2}(-tau^g)`` (the force criterion uses the first zero of ``E_{g,g}(-tau^g)``),
  the contact time is ``tau1 T``; above a critical order there is no zero (cohesion).
  Here ``F = m * gravity`` with ``gravity > 0`` pressing the particle into the contact.

Mittag-Leffler values come from an mpmath power series with working precision raised for
the cancellation on the negative axis; it is independent of the fast solver functions.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import mpmath
import numpy as np
import numpy.typing as npt
from scipy.optimize import brentq

from fode.contact.checks import check_alpha, check_positive, check_release

__all__ = [
    "AnalyticRebound",
    "mittag_leffler_series",
    "linear_rebound",
    "linear_parameters",
    "linear_trajectory",
    "linear_loaded_rebound",
    "walton_braun_contact_time",
    "walton_braun_parameters",
    "walton_braun_rebound",
    "fractional_rebound",
    "fractional_dimensionless",
    "fractional_trajectory",
    "critical_alpha",
    "analytic_rebound",
]


@dataclass(frozen=True)
class AnalyticRebound:
    """Closed-form (or Mittag-Leffler) rebound: ``restitution`` is 0 and ``contact_time``
    ``inf`` when the contact never releases."""

    restitution: float
    contact_time: float
    released: bool
    max_overlap: float | None = None

    def as_dict(self) -> dict:
        return {
            "restitution": self.restitution,
            "contact_time": self.contact_time,
            "released": self.released,
            "max_overlap": self.max_overlap,
        }


# --------------------------------------------------------------------------- linear law


def _linear_consts(k: float, c: float, mass: float) -> tuple[float, float]:
    k = check_positive("k (stiffness)", k)
    c = check_positive("c (damping)", c, allow_zero=True)
    m = check_positive("mass", mass)
    return c / (2.0 * m), k / m  # gamma, omega0^2


def _linear_force_time(gamma: float, w02: float) -> float:
    d = w02 - gamma * gamma
    if d > 0:
        w = math.sqrt(d)
        return (math.pi - math.atan2(2.0 * gamma * w, d - gamma * gamma)) / w
    if d == 0:
        return 2.0 / gamma
    kap = math.sqrt(-d)
    return math.atanh(2.0 * gamma * kap / (gamma * gamma + kap * kap)) / kap


def linear_rebound(
    k: float, c: float, mass: float, velocity: float = 1.0, release: str = "overlap"
) -> AnalyticRebound:
    """Closed-form rebound of the linear spring-dashpot (no gravity); see the module doc."""
    gamma, w02 = _linear_consts(k, c, mass)
    v0 = check_positive("velocity", velocity)
    check_release(release)
    d = w02 - gamma * gamma
    if d > 0:
        w = math.sqrt(d)
        tm = math.atan2(w, gamma) / w
        zmax = v0 / w * math.exp(-gamma * tm) * math.sin(w * tm)
    elif d == 0:
        tm = 1.0 / gamma
        zmax = v0 * tm * math.exp(-1.0)
    else:
        kap = math.sqrt(-d)
        tm = math.atanh(kap / gamma) / kap
        zmax = v0 / kap * math.exp(-gamma * tm) * math.sinh(kap * tm)
    if release == "overlap":
        if d <= 0:
            return AnalyticRebound(0.0, math.inf, False, zmax)
        tc = math.pi / math.sqrt(d)
    else:
        tc = _linear_force_time(gamma, w02)
    return AnalyticRebound(math.exp(-gamma * tc), tc, True, zmax)


def _target_inputs(e: float, contact_time: float, mass: float, release: str) -> tuple[float, float, float]:
    """Validated ``(e, t_c, mass)`` of a calibration target (e in (0, 1], t_c and mass > 0)."""
    e = float(e)
    if not (0.0 < e <= 1.0):
        raise ValueError(f"e (restitution) must be in (0, 1], got {e!r}")
    tc = check_positive("contact_time", contact_time)
    m = check_positive("mass", mass)
    check_release(release)
    return e, tc, m


def _calibrated(law: str, e: float, tc: float, m: float, **coefficients: float) -> tuple[float, ...]:
    """The coefficients of a calibration if each is finite and > 0 (a damping may be 0), else
    a ValueError naming the target (e, contact_time, mass) that cannot be represented."""
    bad = [
        f"{name} = {value:.3g}"
        for name, value in coefficients.items()
        if not (math.isfinite(value) and (value > 0 or (name == "c" and value == 0)))
    ]
    if bad:
        raise ValueError(
            f"the {law} calibration target e = {e:g}, contact_time = {tc:g} s, mass = {m:g} kg "
            f"gives {', '.join(bad)}, not a finite positive float: choose a contact_time, e "
            "and mass whose coefficients are representable"
        )
    return tuple(coefficients.values())


def linear_parameters(
    e: float, contact_time: float, mass: float, release: str = "overlap"
) -> tuple[float, float]:
    """Inverse of :func:`linear_rebound`: ``(k, c)`` for restitution ``e`` in (0, 1] and
    ``contact_time`` (closed form for ``"overlap"``, a root search for ``"force"``)."""
    e, tc, m = _target_inputs(e, contact_time, mass, release)
    gamma = -math.log(e) / tc
    w = math.pi / tc
    if release == "overlap" or gamma == 0.0 or not math.isfinite(w * w + gamma * gamma):
        w02 = w * w + gamma * gamma  # (an overflow is refused by _calibrated below)
    else:
        # t_force(omega0) falls monotonically from inf (omega0 -> 0) to 0 (omega0 -> inf)
        def f(lw: float) -> float:
            return math.log(_linear_force_time(gamma, math.exp(2 * lw))) - math.log(tc)

        lo, hi = math.log(gamma) - 1.0, math.log(max(gamma, math.pi / tc)) + 5.0
        while f(lo) < 0:
            lo -= 2.0
        try:
            w02 = math.exp(2 * brentq(f, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps))
        except (ValueError, OverflowError, ZeroDivisionError):  # no bracket: out of range
            w02 = math.inf
    k, c = _calibrated("linear", e, tc, m, k=m * w02, c=2.0 * m * gamma)
    return k, c


def linear_trajectory(
    k: float, c: float, mass: float, velocity: float, t: npt.ArrayLike, gravity: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Exact ``z(t), z'(t)`` of ``m z'' + c z' + k z = m gravity``, ``z(0) = 0``,
    ``z'(0) = velocity`` (any damping)."""
    gamma, w02 = _linear_consts(k, c, mass)
    t = np.asarray(t, dtype=float)
    delta = gravity / w02  # static overlap m g / k
    a = -delta
    b0 = velocity + gamma * a  # u = z - delta: u(0) = a, u'(0) = velocity
    d = w02 - gamma * gamma
    ex = np.exp(-gamma * t)
    if d > 0:
        w = math.sqrt(d)
        cs, sn = np.cos(w * t), np.sin(w * t)
        u = ex * (a * cs + b0 / w * sn)
        du = ex * (-gamma * (a * cs + b0 / w * sn) + (-a * w * sn + b0 * cs))
    elif d == 0:
        u = ex * (a + b0 * t)
        du = ex * (b0 - gamma * (a + b0 * t))
    else:
        kap = math.sqrt(-d)
        ch, sh = np.cosh(kap * t), np.sinh(kap * t)
        u = ex * (a * ch + b0 / kap * sh)
        du = ex * (-gamma * (a * ch + b0 / kap * sh) + (a * kap * sh + b0 * ch))
    return u + delta, du


def linear_loaded_rebound(
    k: float, c: float, mass: float, velocity: float, gravity: float, release: str = "overlap"
) -> AnalyticRebound:
    """Rebound of ``m z'' + c z' + k z = m gravity``: the first downward root of the exact
    trajectory (:func:`linear_trajectory`) or of its force ``c z' + k z``, by brentq."""
    gamma, w02 = _linear_consts(k, c, mass)
    v0 = check_positive("velocity", velocity)
    check_release(release)

    def traj(t: float) -> tuple[float, float]:
        z, zd = linear_trajectory(k, c, mass, v0, t, gravity)
        return float(z), float(zd)

    g_fun = (lambda t: traj(t)[0]) if release == "overlap" else (lambda t: c * traj(t)[1] + k * traj(t)[0])
    scale = math.pi / math.sqrt(w02)
    tp = _first_zero(lambda t: traj(t)[1], 20.0 * scale, spacing=scale / 200, start=0.0)
    zmax = traj(tp)[0] if tp is not None else None
    start = 1e-9 * scale  # the force criterion starts at c v0 > 0, the overlap at 0 rising
    tc = _first_zero(g_fun, 20.0 * scale, spacing=scale / 200, start=start)
    if tc is None:
        return AnalyticRebound(0.0, math.inf, False, zmax)
    return AnalyticRebound(-traj(tc)[1] / v0, tc, True, zmax)


# ---------------------------------------------------------------------- Walton-Braun law


def walton_braun_contact_time(k: float, k_unload: float, mass: float, release: str = "overlap") -> float:
    """Contact time of the Walton-Braun law (no gravity), independent of the impact speed."""
    k = check_positive("k (loading stiffness)", k)
    ku = check_positive("k_unload (unloading stiffness)", k_unload)
    m = check_positive("mass", mass)
    check_release(release)
    e = math.sqrt(k / ku)
    tau = math.sqrt(m / k)
    t = 0.5 * math.pi * tau * (1.0 + e)
    if release == "overlap":
        t += tau * (1.0 - e * e) / e
    return t


def walton_braun_parameters(
    e: float, contact_time: float, mass: float, release: str = "overlap"
) -> tuple[float, float]:
    """Inverse of :func:`walton_braun_contact_time`: ``(k, k_unload)``, ``k_unload = k/e^2``."""
    e, tc, m = _target_inputs(e, contact_time, mass, release)
    factor = 0.5 * math.pi * (1.0 + e) + ((1.0 - e * e) / e if release == "overlap" else 0.0)
    tau = tc / factor
    k = m / (tau * tau) if tau * tau > 0 else math.inf
    k_unload = k / (e * e) if e * e > 0 else math.inf
    k, k_unload = _calibrated("walton-braun", e, tc, m, k=k, k_unload=k_unload)
    return k, k_unload


def walton_braun_rebound(
    k: float, k_unload: float, mass: float, velocity: float = 1.0, release: str = "overlap"
) -> AnalyticRebound:
    v0 = check_positive("velocity", velocity)
    tc = walton_braun_contact_time(k, k_unload, mass, release)
    return AnalyticRebound(math.sqrt(k / k_unload), tc, True, v0 * math.sqrt(mass / k))


# --------------------------------------------------------------- Mittag-Leffler (mpmath)

_COEF_DPS = 60  # working digits of the cached series coefficients


@lru_cache(maxsize=64)
def _series_coefficients(alpha: float, beta: float, n_terms: int) -> tuple:
    """``1 / Gamma(alpha n + beta)``, n = 0..n_terms-1, highest degree first (for polyval)."""
    with mpmath.workdps(_COEF_DPS):
        a, b = mpmath.mpf(alpha), mpmath.mpf(beta)
        return tuple(mpmath.rgamma(a * n + b) for n in range(n_terms - 1, -1, -1))


def mittag_leffler_series(z: float, alpha: float, beta: float = 1.0, digits: int = 20) -> float:
    """``E_{alpha,beta}(z) = sum_k z^k / Gamma(alpha k + beta)`` for real ``z``, summed in
    mpmath with working precision raised by the cancellation estimate ``|z|^(1/alpha)/ln 10``
    (the terms of an alternating series cancel to that many digits); accurate to about ``digits`` significant digits (absolute, relative
    to the O(1) scale) for moderate |z|. Coefficients are cached per (alpha, beta)."""
    if alpha <= 0:
        raise ValueError(f"alpha must be in (0, inf), got {alpha!r}")
    x = abs(float(z))
    r = x ** (1.0 / alpha) if x > 0 else 0.0
    extra = int(r / math.log(10.0)) + 5
    # terms x^n / Gamma(alpha n + beta) peak near n ~ r/alpha and then fall super-exponentially
    n_needed = int(2.5 * r / alpha + 3 * digits + 40)
    if digits + extra + 5 <= _COEF_DPS:
        n_terms = 64
        while n_terms < n_needed:
            n_terms *= 2
        coeffs = _series_coefficients(float(alpha), float(beta), n_terms)
        with mpmath.workdps(_COEF_DPS):
            return float(mpmath.polyval(list(coeffs), mpmath.mpf(z)))
    with mpmath.workdps(digits + extra + 10):  # large |z|: direct summation, more digits
        zz, a, b = mpmath.mpf(z), mpmath.mpf(alpha), mpmath.mpf(beta)
        total, p = mpmath.mpf(0), mpmath.mpf(1)
        tol = mpmath.mpf(10) ** (-(digits + 15))
        n = 0
        while True:
            term = p * mpmath.rgamma(a * n + b)
            total += term
            if n > n_needed and abs(term) < tol:
                break
            n += 1
            p *= zz
        return float(total)


@lru_cache(maxsize=200000)
def _ml(x: float, g: float, b: float) -> float:
    """E_{g,b}(-x) for x >= 0 (cached: root searches revisit points)."""
    return mittag_leffler_series(-x, g, b)


def _z_hat(tau: float, g: float, G: float) -> float:
    """Dimensionless overlap z / (v0 T)."""
    x = tau**g
    val = tau * _ml(x, g, 2.0)
    if G:
        val += G * tau * tau * _ml(x, g, 3.0)
    return val


def _zdot_hat(tau: float, g: float, G: float) -> float:
    """Dimensionless overlap rate z' / v0."""
    x = tau**g
    val = _ml(x, g, 1.0)
    if G:
        val += G * tau * _ml(x, g, 2.0)
    return val


def _force_hat(tau: float, g: float, G: float) -> float:
    """Dimensionless force P T / (m v0)."""
    x = tau**g
    val = tau ** (g - 1.0) * _ml(x, g, g)
    if G:
        val += G * (1.0 - _ml(x, g, 1.0))
    return val


def _first_zero(
    fun: Callable[[float], float], tau_max: float, spacing: float = 0.05, start: float = 1e-6
) -> float | None:
    """First sign change (+ to -) of ``fun`` on (start, tau_max], refined by brentq."""
    grid = np.linspace(start, tau_max, max(int((tau_max - start) / spacing), 2) + 1)
    prev_t, prev_v = grid[0], fun(grid[0])
    for t in grid[1:]:
        v = fun(t)
        if prev_v > 0 >= v:
            return brentq(fun, prev_t, t, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        prev_t, prev_v = t, v
    return None


def fractional_dimensionless(
    alpha: float, release: str = "overlap", load: float = 0.0, tau_max: float | None = None
) -> AnalyticRebound:
    """Dimensionless rebound of ``z'' + D^a z = load`` with ``z(0) = 0``, ``z'(0) = 1``.

    ``contact_time`` is ``tau_c`` (multiply by ``T = (K/m)^(-1/(2-a))``), ``max_overlap`` is
    in units of ``v0 T``; ``load = gravity T / v0`` (dimensionless gravity, >= 0).
    ``released=False`` (e = 0, t_c = inf) when no zero exists up to ``tau_max``.
    """
    a = check_alpha(alpha)
    check_release(release)
    G = float(load)
    if G < 0 or not math.isfinite(G):
        raise ValueError(f"load must be finite and in [0, inf), got {load!r}")
    g = 2.0 - a
    if tau_max is None:
        tau_max = 12.0 + 6.0 * G
    if a == 1.0:
        # pure dashpot: z' = exp(-tau) + G (1 - exp(-tau)) never reverses for G >= 0
        return AnalyticRebound(0.0, math.inf, False, math.inf if G else 1.0)
    tp = _first_zero(lambda t: _zdot_hat(t, g, G), tau_max)
    zmax = _z_hat(tp, g, G) if tp is not None else None
    fun = (lambda t: _z_hat(t, g, G)) if release == "overlap" else (lambda t: _force_hat(t, g, G))
    tc = _first_zero(fun, tau_max)
    if tc is None:
        return AnalyticRebound(0.0, math.inf, False, zmax)
    return AnalyticRebound(-_zdot_hat(tc, g, G), tc, True, zmax)


def fractional_rebound(
    k: float,
    c: float,
    alpha: float,
    mass: float,
    velocity: float,
    gravity: float = 0.0,
    release: str = "overlap",
) -> AnalyticRebound:
    """Physical rebound of the fractional law (Mittag-Leffler solution; see module doc)."""
    k = check_positive("k (stiffness)", k)
    c = check_positive("c (damping)", c)
    a = check_alpha(alpha)
    m = check_positive("mass", mass)
    v0 = check_positive("velocity", velocity)
    gravity = check_positive("gravity", gravity, allow_zero=True)
    g = 2.0 - a
    K = c**a * k ** (1.0 - a)
    T = (K / m) ** (-1.0 / g)
    r = fractional_dimensionless(a, release, load=gravity * T / v0)
    zmax = None if r.max_overlap is None else r.max_overlap * v0 * T
    return AnalyticRebound(r.restitution, r.contact_time * T, r.released, zmax)


def fractional_trajectory(
    k: float, c: float, alpha: float, mass: float, velocity: float, t: npt.ArrayLike, gravity: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact ``z(t), z'(t), P(t)`` of the fractional contact from the onset (mpmath; slow)."""
    a = check_alpha(alpha)
    m = check_positive("mass", mass)
    g = 2.0 - a
    K = c**a * k ** (1.0 - a)
    T = (K / m) ** (-1.0 / g)
    G = gravity * T / velocity
    tau = np.asarray(t, dtype=float) / T
    z = np.array([_z_hat(x, g, G) for x in tau.ravel()]).reshape(tau.shape) * velocity * T
    zd = np.array([_zdot_hat(x, g, G) for x in tau.ravel()]).reshape(tau.shape) * velocity
    p = np.array([_force_hat(x, g, G) if x > 0 else 0.0 for x in tau.ravel()]).reshape(tau.shape)
    return z, zd, p * m * velocity / T


def _first_trough(alpha: float, tau_max: float = 25.0) -> float:
    """Value of ``tau E_{g,2}(-tau^g)`` at its first local minimum after the peak (the
    second zero of ``E_{g,1}(-tau^g)``); +inf when there is no such minimum."""
    g = 2.0 - alpha

    def dz(t: float) -> float:
        return _zdot_hat(t, g, 0.0)

    t1 = _first_zero(dz, tau_max)
    if t1 is None:
        return math.inf
    t2 = _first_zero(lambda t: -dz(t), tau_max, start=t1 + 1e-9)
    return math.inf if t2 is None else _z_hat(t2, g, 0.0)


@lru_cache(maxsize=4)
def critical_alpha(xtol: float = 1e-12) -> float:
    """Order above which the unloaded fractional contact never releases (``release="overlap"``).

    At the critical order the first local minimum of ``tau E_{2-a,2}(-tau^(2-a))`` touches
    zero (a tangential, double zero). Its value is negative below and positive above; the
    order is bracketed on a grid and the root of the minimum value found by brentq.
    """
    grid = np.arange(0.30, 0.96, 0.05)
    prev_a: float | None = None
    prev_v: float | None = None
    for a in grid:
        v = _first_trough(float(a))
        if prev_a is not None and prev_v is not None and prev_v < 0 < v:  # (set together)
            if math.isinf(v):  # the trough disappeared: shrink towards the side that has one
                lo, hi = prev_a, float(a)
                while math.isinf(v):
                    mid = 0.5 * (lo + hi)
                    v = _first_trough(mid)
                    if v < 0:
                        lo, v = mid, math.inf
                    elif math.isinf(v):
                        hi = mid
                    else:
                        hi = mid
                return brentq(_first_trough, lo, hi, xtol=xtol)
            return brentq(_first_trough, prev_a, float(a), xtol=xtol)
        prev_a, prev_v = float(a), v
    raise ArithmeticError("no critical order found in [0.3, 0.95]")


def analytic_rebound(
    law: Any, mass: float, velocity: float, gravity: float = 0.0, release: str = "overlap"
) -> AnalyticRebound | None:
    """The analytic reference for ``law`` where one exists, else None (Kuwabara-Kono,
    linear or Walton-Braun under gravity). The law is recognised by its ``name``
    ("fractional", "linear", "walton-braun"), so this module needs no import of the laws."""
    law = law.at_onset(velocity, 1)
    name = getattr(law, "name", "")
    if name == "fractional":
        return fractional_rebound(law.k, law.c, law.alpha, mass, velocity, gravity, release)
    if name == "linear" and gravity:
        return linear_loaded_rebound(law.k, law.c, mass, velocity, gravity, release)
    if gravity:
        return None
    if name == "linear":
        return linear_rebound(law.k, law.c, mass, velocity, release)
    if name == "walton-braun":
        return walton_braun_rebound(law.k, law.k_unload, mass, velocity, release)
    return None
