"""Kuwabara-Kono parameters for a target restitution and contact time (paper Eq. 8).

The Kuwabara-Kono contact ``m z'' = -(c z' + k z) sqrt(z)``, ``z(0) = 0``, ``z'(0) = v0`` is an
ordinary ODE. With the Hertz length ``Z = (m v0^2 / k)^(2/5)`` and time ``Z / v0`` it becomes
``zeta'' = -(beta zeta' + zeta) sqrt(zeta)`` with the single damping number
``beta = c v0 / (k Z)``: the restitution depends on ``beta`` alone and the contact time is
``(Z / v0) s_c(beta)``. The calibration therefore searches ``beta`` for the target ``e``
(brentq; ``e`` falls monotonically with ``beta``), then reads ``Z`` from the target contact
time and returns ``k = m v0^2 / Z^(5/2)``, ``c = beta k Z / v0``. The dimensionless rebound is
solved with ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-12) and a located release event,
so it is independent of fode's fractional solvers.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from fode.contact.analytic import AnalyticRebound
from fode.contact.laws import KuwabaraKono, check_positive, check_release

__all__ = [
    "kuwabara_kono_dimensionless",
    "kuwabara_kono_rebound",
    "calibrate_kuwabara_kono",
    "fit_alpha_to_linear",
]


@lru_cache(maxsize=4096)
def kuwabara_kono_dimensionless(
    beta: float, release: str = "overlap", rtol: float = 1e-12
) -> AnalyticRebound:
    r"""Rebound of :math:`\zeta'' = -(\beta \zeta' + \zeta) \sqrt{\zeta}`,
    :math:`\zeta(0) = 0`, :math:`\zeta'(0) = 1` (the dimensionless Kuwabara-Kono contact).

    Solved by ``scipy.integrate.solve_ivp`` (DOP853, ``atol`` 1e-14) up to the located
    release event; results are cached per argument tuple.

    Parameters
    ----------
    beta : float
        Dimensionless damping :math:`\beta = c v_0 / (k Z)`, >= 0.
    release : {"overlap", "force"}, optional
        Release when the overlap returns to zero (default) or when the contact force does.
    rtol : float, optional
        Relative tolerance of the integration, default 1e-12.

    Returns
    -------
    AnalyticRebound
        ``restitution`` (the outgoing speed), ``contact_time`` in units of :math:`Z / v_0`,
        ``released``, and ``max_overlap`` in units of :math:`Z`; a contact that never
        releases (before :math:`s = 1000`) has restitution 0 and contact time ``inf``.

    Raises
    ------
    ValueError
        If ``beta`` is negative or not finite, or ``release`` is unknown.

    Examples
    --------
    Without damping (Hertz) energy is conserved: :math:`e = 1`,
    :math:`\zeta_\max = (5/4)^{2/5}` and the contact time is
    :math:`2 \zeta_\max \int_0^1 (1 - x^{5/2})^{-1/2} dx
    = \frac{4}{5} \zeta_\max \sqrt{\pi}\, \Gamma(2/5) / \Gamma(9/10)`:

    >>> import math
    >>> from fode.contact.calibration import kuwabara_kono_dimensionless
    >>> r = kuwabara_kono_dimensionless(0.0)
    >>> zmax = 1.25 ** 0.4
    >>> round(r.restitution, 10), round(r.max_overlap, 10), round(zmax, 10)
    (1.0, 1.0933620739, 1.0933620739)
    >>> round(r.contact_time, 10), round(0.8 * zmax * math.sqrt(math.pi) * math.gamma(0.4) / math.gamma(0.9), 10)
    (3.2180654597, 3.2180654597)
    """
    beta = check_positive("beta (dimensionless damping)", beta, allow_zero=True)
    check_release(release)

    def rhs(s, y):
        z, v = y
        return [v, -(beta * v + z) * math.sqrt(abs(z)) * (1.0 if z >= 0 else -1.0)]

    def overlap(s, y):
        return y[0]

    def force(s, y):
        return (beta * y[1] + y[0]) * math.sqrt(abs(y[0]))

    def peak(s, y):
        return y[1]

    overlap.terminal, overlap.direction = True, -1
    force.direction = -1
    force.terminal = release == "force"
    peak.direction = -1
    release_event = overlap if release == "overlap" else force
    # both event functions start at 0 and rise: a downward crossing is the first release
    sol = solve_ivp(
        rhs,
        (0.0, 1e3),
        [0.0, 1.0],
        method="DOP853",
        rtol=rtol,
        atol=1e-14,
        events=[release_event, peak],
        dense_output=False,
    )
    zmax = float(sol.y_events[1][0][0]) if len(sol.t_events[1]) else None
    if sol.status != 1 or not len(sol.t_events[0]):
        return AnalyticRebound(0.0, math.inf, False, zmax)
    s_c = float(sol.t_events[0][0])
    v_c = float(sol.y_events[0][0][1])
    return AnalyticRebound(-v_c, s_c, True, zmax)


def _hertz_length(k: float, mass: float, velocity: float) -> float:
    return (mass * velocity**2 / k) ** 0.4


def kuwabara_kono_rebound(
    k: float, c: float, mass: float, velocity: float, release: str = "overlap"
) -> AnalyticRebound:
    r"""Restitution, contact time and peak overlap of a Kuwabara-Kono contact (solve_ivp).

    The contact :math:`m z'' = -(c z' + k z) \sqrt{z}` scaled by the Hertz length
    :math:`Z = (m v_0^2 / k)^{2/5}` and time :math:`Z / v_0`
    (:func:`kuwabara_kono_dimensionless` with :math:`\beta = c v_0 / (k Z)`).

    Parameters
    ----------
    k : float
        Stiffness, > 0.
    c : float
        Damping, >= 0.
    mass : float
        Reduced mass (or the particle's mass on a plate), > 0.
    velocity : float
        Impact speed :math:`v_0`, > 0.
    release : {"overlap", "force"}, optional
        As :func:`kuwabara_kono_dimensionless`.

    Returns
    -------
    AnalyticRebound
        Restitution, contact time (s) and peak overlap (m).

    Raises
    ------
    ValueError
        If a parameter is outside its range (named in the message).

    Examples
    --------
    Undamped, the times and lengths scale by :math:`Z / v_0` and :math:`Z`:

    >>> from fode.contact.calibration import kuwabara_kono_rebound
    >>> r = kuwabara_kono_rebound(1e6, 0.0, 0.01, 2.0)
    >>> Z = (0.01 * 2.0 ** 2 / 1e6) ** 0.4
    >>> round(r.contact_time / (Z / 2.0), 9), round(r.max_overlap / Z, 9)
    (3.21806546, 1.093362074)
    """
    k = check_positive("k (stiffness)", k)
    c = check_positive("c (damping)", c, allow_zero=True)
    m = check_positive("mass", mass)
    v0 = check_positive("velocity", velocity)
    Z = _hertz_length(k, m, v0)
    r = kuwabara_kono_dimensionless(c * v0 / (k * Z), release)
    zmax = None if r.max_overlap is None else r.max_overlap * Z
    return AnalyticRebound(r.restitution, r.contact_time * Z / v0, r.released, zmax)


def calibrate_kuwabara_kono(
    e: float, contact_time: float, mass: float, velocity: float, release: str = "overlap"
) -> KuwabaraKono:
    r"""The ``KuwabaraKono(k, c)`` law with restitution ``e`` and ``contact_time`` at impact
    speed ``velocity`` (the law of equation 8 of the paper).

    :math:`\beta` is found by ``brentq`` on :math:`e(\beta)` (monotone, searched in
    :math:`\log \beta`), then :math:`Z = t_c v_0 / s_c(\beta)`,
    :math:`k = m v_0^2 / Z^{5/2}` and :math:`c = \beta k Z / v_0`.

    Parameters
    ----------
    e : float
        Target restitution, in ``(0, 1]`` (1: no damping).
    contact_time : float
        Target contact time, > 0.
    mass : float
        Reduced mass, or the particle's mass on a plate, > 0.
    velocity : float
        Impact speed, > 0.
    release : {"overlap", "force"}, optional
        As :func:`kuwabara_kono_dimensionless`.

    Returns
    -------
    KuwabaraKono

    Raises
    ------
    ValueError
        If a parameter is outside its range, or ``e`` is out of the reachable range
        (:math:`\beta > 10^4`) or too close to 1 (:math:`\beta < 10^{-6}`).

    Examples
    --------
    :math:`e = 1` has :math:`c = 0` and the Hertz contact time
    :math:`s_c = \frac{4}{5} (5/4)^{2/5} \sqrt{\pi}\, \Gamma(2/5) / \Gamma(9/10)`:

    >>> import math
    >>> from fode.contact.calibration import calibrate_kuwabara_kono, kuwabara_kono_rebound
    >>> law = calibrate_kuwabara_kono(1.0, 1e-3, 0.01, 2.0)
    >>> s_c = 0.8 * 1.25 ** 0.4 * math.sqrt(math.pi) * math.gamma(0.4) / math.gamma(0.9)
    >>> Z = 1e-3 * 2.0 / s_c
    >>> law.c, round(law.k / (0.01 * 2.0 ** 2 / Z ** 2.5), 9)
    (0.0, 1.0)

    A damped target, and the rebound of the law found:

    >>> law = calibrate_kuwabara_kono(0.8, 1e-3, 0.01, 2.0)
    >>> r = kuwabara_kono_rebound(law.k, law.c, 0.01, 2.0)
    >>> round(r.restitution, 9), round(r.contact_time, 12)
    (0.8, 0.001)
    """
    e = float(e)
    if not (0.0 < e <= 1.0):
        raise ValueError(f"e (restitution) must be in (0, 1], got {e!r}")
    tc = check_positive("contact_time", contact_time)
    m = check_positive("mass", mass)
    v0 = check_positive("velocity", velocity)
    check_release(release)
    if e == 1.0:
        beta = 0.0
    else:

        def f(lb):
            return kuwabara_kono_dimensionless(math.exp(lb), release).restitution - e

        lo, hi = math.log(1e-6), math.log(1.0)
        while f(hi) > 0:
            hi += 1.0
            if hi > math.log(1e4):
                raise ValueError(f"e = {e} is below the reachable Kuwabara-Kono range")
        if f(lo) < 0:
            raise ValueError(f"e = {e} is too close to 1 for the calibration (beta < 1e-6)")
        if not kuwabara_kono_dimensionless(math.exp(hi), release).released:  # e(beta) jumps to 0
            reach = kuwabara_kono_dimensionless(math.exp(hi - 1.0), release).restitution
            raise ValueError(
                f"e = {e} is below the reachable Kuwabara-Kono range (down to about {reach:.3g}; "
                "with more damping the contact does not release)"
            )
        beta = math.exp(brentq(f, lo, hi, xtol=1e-13, rtol=4 * np.finfo(float).eps))
    s_c = kuwabara_kono_dimensionless(beta, release).contact_time
    if not math.isfinite(s_c):
        raise ValueError(f"e = {e} is below the reachable Kuwabara-Kono range (the contact never releases)")
    Z = tc * v0 / s_c
    try:
        k = m * v0 * v0 / Z**2.5
        c = beta * k * Z / v0
    except (OverflowError, ZeroDivisionError):
        k = c = math.inf
    if not (math.isfinite(k) and k > 0 and math.isfinite(c) and c >= 0):
        raise ValueError(
            f"the kuwabara-kono calibration target e = {e:g}, contact_time = {tc:g} s, "
            f"mass = {m:g} kg, velocity = {v0:g} m/s gives k = {k:.3g}, c = {c:.3g}, not finite "
            "positive floats: choose a contact_time, mass and velocity whose coefficients are "
            "representable"
        )
    return KuwabaraKono(k, c)


def fit_alpha_to_linear(
    k: float,
    c: float,
    mass: float,
    gap0: float,
    velocity0: float = 0.0,
    gravity: float = 9.81,
    t_end: float = 0.5,
    steps: int = 300,
    alphas=None,
    xtol: float = 1e-3,
    max_steps: int = 5000,
) -> dict:
    """Fractional order whose falling-particle trajectory (paper Eq. 15) best matches the
    linear law's (Eq. 14) with the same k, c (paper Fig. 2).

    The RMS of the height difference on ``[0, t_end]`` (4000 sample times) is scanned over
    ``alphas`` and refined by bounded Brent search between the neighbours of the best one.

    Parameters
    ----------
    k, c : float
        Stiffness and damping of both laws.
    mass : float
        Particle mass, > 0.
    gap0 : float
        Initial height of the particle's lowest point above the plate, > 0.
    velocity0 : float, optional
        Initial downward speed, >= 0, default 0.
    gravity : float, optional
        Gravitational acceleration, > 0, default 9.81.
    t_end : float, optional
        End of the compared span, default 0.5.
    steps : int, optional
        Steps per contact of the trajectories (see
        :func:`fode.contact.rebound.bouncing_trajectory`), default 300.
    alphas : array_like, optional
        Orders scanned; default 20 orders evenly spaced in ``[0, 0.95]``.
    xtol : float, optional
        Tolerance in the order of the Brent refinement, default 1e-3.
    max_steps : int, optional
        Step cap of each trajectory, default 5000.

    Returns
    -------
    dict
        ``"alpha"`` (the best order), ``"rms"`` (its RMS), ``"scan"`` (list of
        ``(alpha, rms)``) and ``"linear"`` (the linear law's trajectory).

    Raises
    ------
    ValueError
        From the laws or :func:`~fode.contact.rebound.bouncing_trajectory` for invalid
        parameters.

    Examples
    --------
    One order scanned (no refinement), a short drop:

    >>> from fode.contact.calibration import fit_alpha_to_linear
    >>> out = fit_alpha_to_linear(1e4, 5.0, 0.01, 0.01, t_end=0.2, steps=100, alphas=[0.5])
    >>> out["alpha"], len(out["scan"]), bool(0 < out["rms"] < 0.01)
    (0.5, 1, True)
    """
    from scipy.optimize import minimize_scalar

    from fode.contact.laws import Fractional, LinearSpringDashpot
    from fode.contact.rebound import bouncing_trajectory

    kw = dict(
        mass=mass,
        gap0=gap0,
        velocity0=velocity0,
        gravity=gravity,
        t_end=t_end,
        steps=steps,
        max_steps=max_steps,
    )
    lin = bouncing_trajectory(LinearSpringDashpot(k, c), **kw)
    grid = np.linspace(0.0, t_end, 4000)
    ref = lin.gap_at(grid)

    def rms(a: float) -> float:
        tr = bouncing_trajectory(Fractional(k, c, float(a)), **kw)
        return float(np.sqrt(np.mean((tr.gap_at(grid) - ref) ** 2)))

    alphas = np.linspace(0.0, 0.95, 20) if alphas is None else np.asarray(alphas, dtype=float)
    scan = [(float(a), rms(a)) for a in alphas]
    i = int(np.argmin([s[1] for s in scan]))
    lo = scan[max(i - 1, 0)][0]
    hi = scan[min(i + 1, len(scan) - 1)][0]
    best_a, best = scan[i]
    if hi > lo:
        opt = minimize_scalar(rms, bounds=(lo, hi), method="bounded", options={"xatol": xtol})
        if opt.fun < best:
            best_a, best = float(opt.x), float(opt.fun)
    return {"alpha": best_a, "rms": best, "scan": scan, "linear": lin}
