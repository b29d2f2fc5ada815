"""Single-contact rebound: one particle on a plate (or two particles through the reduced mass).

:func:`rebound` solves one contact from the impact to the release; its docstring holds the
formulation (``help(fode.contact.rebound)`` shows it, since ``fode.contact.rebound`` is the
function). :func:`critical_order` is the fractional order above which a contact under a
given load never releases, from the Mittag-Leffler solution of the contact;
:func:`bouncing_trajectory` chains contacts and free flights (paper Eqs. 14-15).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from fode.contact.laws import (
    ContactLaw,
    Fractional,
    KuwabaraKono,
    LinearSpringDashpot,
    WaltonBraun,
    check_positive,
    check_release,
)

__all__ = [
    "ReboundResult",
    "rebound",
    "contact_time_scale",
    "DEFAULT_STEPS_PER_CONTACT",
    "BouncingTrajectory",
    "bouncing_trajectory",
    "critical_order",
    "trough_overlap",
    "release_overlap_time",
    "ADAPTIVE_SPAN",
]

#: default step: the contact-time scale divided by this
DEFAULT_STEPS_PER_CONTACT = 8000
#: an error-controlled fractional contact (release="overlap", the default t_max) is solved up to
#: this multiple of its Mittag-Leffler contact time, or of the time of its stop where it never
#: releases (:func:`release_overlap_time`), then, if it has not ended, again up to t_max
#: (:func:`rebound`, ``rtol``)
ADAPTIVE_SPAN = 1.2


@dataclass
class ReboundResult:
    """Outcome of one contact. ``restitution`` is ``-zdot(t_c) / velocity`` (0 and
    ``contact_time = inf`` when the contact never released before ``t_max``).

    The run's record uses the names of :class:`fode.solvers.result.FodeResult`: ``status``
    (1: stopped at a terminal event, the release or the proof that the contact never releases
    (``trapped``); 0: reached ``t_max``; a failed solve raises ``RuntimeError``), ``success``
    (``status >= 0``), ``message``, ``nsteps``, ``nrejected`` (rejected steps of an
    error-controlled run) and ``nfev``; ``h`` is the fixed step, ``None`` for an
    error-controlled run (then ``rtol`` is recorded). Whether the particle left the contact is
    ``released``."""

    restitution: float
    contact_time: float
    max_overlap: float
    released: bool
    energy_dissipated: float
    t: np.ndarray
    overlap: np.ndarray
    overlap_rate: np.ndarray
    force: np.ndarray
    status: int
    message: str
    law: ContactLaw
    mass: float
    velocity: float
    gravity: float
    release: str
    h: float | None
    method: str
    nsteps: int = 0
    nrejected: int = 0
    nfev: int = 0
    #: tolerances of an error-controlled run (None: fixed step ``h``)
    rtol: float | None = None
    memory: np.ndarray | None = field(default=None, repr=False)
    #: why the contact did not release ("" when it did); see :func:`rebound`
    reason: str = ""
    #: True when the run stopped early because the contact can provably never release
    trapped: bool = False
    #: fractional law: the order above which this load never releases (None otherwise)
    critical_order: float | None = None

    @property
    def success(self) -> bool:
        """The solve ran to a terminal event or to ``t_max`` (``status >= 0``)."""
        return self.status >= 0

    @property
    def release_velocity(self) -> float:
        """Overlap rate at the release (negative: separating), nan-free: 0 if not released."""
        return -self.restitution * self.velocity

    @property
    def kinetic_energy_lost(self) -> float:
        """``m (v0^2 - v_c^2) / 2`` plus the gravity work ``m g z_c`` (``z_c`` the overlap at
        the end): equals the work of the contact force by the energy balance."""
        zc = float(self.overlap[-1])
        v_end = float(self.overlap_rate[-1])
        return 0.5 * self.mass * (self.velocity**2 - v_end**2) + self.mass * self.gravity * zc

    def as_dict(self) -> dict:
        return {
            "restitution": self.restitution,
            "contact_time": self.contact_time if self.released else None,
            "max_overlap": self.max_overlap,
            "released": self.released,
            "energy_dissipated": self.energy_dissipated,
            "status": self.status,
            "success": self.success,
            "message": self.message,
            "h": self.h,
            "method": self.method,
            "nsteps": self.nsteps,
            "nrejected": self.nrejected,
            "nfev": self.nfev,
            "trapped": self.trapped,
            "reason": self.reason or None,
            "critical_order": self.critical_order,
        }


def contact_time_scale(law: ContactLaw, mass: float, velocity: float) -> float:
    """A scale of the contact duration (used for the default step and ``t_max``)."""
    if isinstance(law, Fractional):
        K = law.stiffness_factor
        g = 2.0 - law.alpha
        return math.pi * (K / mass) ** (-1.0 / g)
    if isinstance(law, LinearSpringDashpot):
        w0 = math.sqrt(law.k / mass)
        gamma = law.c / (2.0 * mass)
        if gamma < w0:
            return math.pi / math.sqrt(w0 * w0 - gamma * gamma)
        # overdamped (gamma >= w0): twice the time of the peak, where the force c z' + k z
        # reaches 0 (the overlap itself never returns to 0, see _overdamped)
        slow, fast = _overdamped_rates(law, mass)
        if not (slow > 0 and math.isfinite(fast)):
            raise ValueError(
                f"c = {law.c:g} with k = {law.k:g} and mass = {mass:g}: the damping ratio "
                f"c / (2 sqrt(k m)) = {gamma / w0:.3g} is beyond double precision (the slow decay "
                "rate k / c underflows); give a smaller c or a larger mass"
            )
        return 2.0 * (math.log(fast / slow) / (fast - slow) if fast > slow else 1.0 / slow)
    if isinstance(law, KuwabaraKono):
        Z = (mass * velocity**2 / law.k) ** 0.4
        return 3.2 * Z / velocity
    if isinstance(law, WaltonBraun):
        from fode.contact.analytic import walton_braun_contact_time

        return walton_braun_contact_time(law.k, law.k_unload, mass, "overlap")
    raise ValueError(f"law must be one of the fode.contact laws, got {type(law).__name__}")


@dataclass(frozen=True)
class _Counts:
    """``nsteps``, ``nrejected``, ``nfev`` of one or more solves."""

    nsteps: int = 0
    nrejected: int = 0
    nfev: int = 0

    @classmethod
    def of(cls, res) -> _Counts:
        return cls(int(res.nsteps), int(res.nrejected), int(res.nfev))

    def __add__(self, other: _Counts) -> _Counts:
        return _Counts(self.nsteps + other.nsteps, self.nrejected + other.nrejected, self.nfev + other.nfev)


def _overdamped_rates(law: LinearSpringDashpot, mass: float) -> tuple[float, float]:
    """``(slow, fast)``: the decay rates ``gamma -+ sqrt(gamma^2 - w0^2)`` of an overdamped or
    critically damped linear contact (``gamma = c / 2m >= w0 = sqrt(k/m)``), the slow one
    from ``w0^2 / fast`` (no cancellation)."""
    w0sq = law.k / mass
    gamma = law.c / (2.0 * mass)
    fast = gamma + math.sqrt(max(gamma * gamma - w0sq, 0.0))
    return w0sq / fast, fast


def _overdamped(law: ContactLaw, mass: float) -> bool:
    """A linear contact with damping ratio ``c / (2 sqrt(k m)) >= 1``. Its overlap never returns
    to 0 under a load ``g >= 0``: with the rates ``s, f`` of :func:`_overdamped_rates`,
    ``m z'' + c z' + k z = m g`` is ``(D + s)(D + f) z = g``; ``v = z' + f z`` obeys
    ``v' + s v = g >= 0`` with ``v(0) = v0 > 0``, so ``v > 0`` for all ``t``, and then
    ``z(t) = int_0^t e^(-f (t - u)) v(u) du > 0``."""
    return isinstance(law, LinearSpringDashpot) and law.c * law.c >= 4.0 * law.k * mass


def _default_step(law: ContactLaw, mass: float, scale: float) -> float:
    """The default step: ``scale / DEFAULT_STEPS_PER_CONTACT``, and for a linear law at most
    ``0.05 / r`` with ``r`` its fastest rate (``sqrt(k/m)`` underdamped, the fast decay rate
    overdamped), so that the explicit default method stays well inside its stability limit
    (``h r`` about 2) even where the contact time is long against ``1/r`` (damping ratio near 1;
    this bound binds only for ratios above 0.99997 or overdamped ones)."""
    h = scale / DEFAULT_STEPS_PER_CONTACT
    if isinstance(law, LinearSpringDashpot):
        rate = _overdamped_rates(law, mass)[1] if _overdamped(law, mass) else math.sqrt(law.k / mass)
        h = min(h, 0.05 / rate)
    return h


def _event(fun, terminal: bool, direction: float):
    fun.terminal = terminal
    fun.direction = direction
    return fun


def _solve_phase(
    law: ContactLaw,
    mass: float,
    gravity: float,
    y0: np.ndarray,
    t0: float,
    t_end: float,
    h: float | None,
    method: str,
    release_fun,
    max_overlap,
    solve_kwargs,
    trapped=None,
):
    """One phase of a contact; returns (t, Y, status, message, counts, peak (t, z) or None,
    trapped (t, z) or None), ``counts`` the :class:`_Counts` of the solve, ``Y`` the rows
    ``z, zdot, E`` (and ``w`` with a memory). ``trapped``: ``(function of y, direction)`` of a
    terminal event that proves the contact never releases (see :func:`rebound`).

    With a fixed step the work ``E`` is a component of the solved system; an error-controlled
    run (``rtol`` in ``solve_kwargs``) solves ``z, zdot (, w)`` only and adds ``E`` afterwards
    as the trapezoid rule of ``P zdot`` over the accepted steps (:func:`_work_rows`), so that
    the work, which does not act on the motion, does not set the steps."""
    import fode

    order = law.memory_order
    work = "rtol" not in solve_kwargs  # E solved as a component
    iw = 3 if work else 2  # index of the memory w in the solved state
    n = iw + (1 if order is not None else 0)

    K = 0.0
    if isinstance(law, Fractional) and order is not None:  # (the only laws with a memory)
        K = law.stiffness_factor

        def contact_force(y):
            return K * y[iw]  # (Fractional.force: K w)

    elif isinstance(law, LinearSpringDashpot):
        k, c = law.k, law.c

        def contact_force(y):
            return c * y[1] + k * y[0]  # (LinearSpringDashpot.force)

    else:

        def contact_force(y):
            return float(law.force(y[0], y[1], max_overlap=max_overlap))

    # the right-hand side of the components z, zdot, [E], [w], and the adaptive run's float twin
    # of it (fode.solvers.adaptive.FLOAT_TWIN) where there is one
    float_twin: Any = None
    if work and order is not None:

        def fun(t, y):
            zd = y[1]
            p = contact_force(y)
            return np.array((zd, gravity - p / mass, p * zd, zd))

    elif work:

        def fun(t, y):
            zd = y[1]
            p = contact_force(y)
            return np.array((zd, gravity - p / mass, p * zd))

    elif order is not None:  # (a fractional law's memory: contact_force is K w)

        def fun(t, y):
            _, zd, w = y.tolist()
            p = K * w
            return np.array((zd, gravity - p / mass, zd))

        # (fun's float twin: the same operations on Python floats; its constants made floats, which
        # numpy scalars would slow, not change)
        Kf, gf, mf = float(K), float(gravity), float(mass)

        def memory_floats(t, z, zd, w):
            p = Kf * w
            return zd, gf - p / mf, zd

        float_twin = memory_floats

    elif isinstance(law, LinearSpringDashpot):  # (contact_force in float arithmetic: one tolist, no indexing)

        def fun(t, y):
            z, zd = y.tolist()
            return np.array((zd, gravity - (c * zd + k * z) / mass))

        cf, kf, gf, mf = float(c), float(k), float(gravity), float(mass)  # (as memory_floats')

        def linear_floats(t, z, zd):
            return zd, gf - (cf * zd + kf * z) / mf

        float_twin = linear_floats

    else:

        def fun(t, y):
            return np.array((y[1], gravity - contact_force(y) / mass))

    alpha = [1.0] * iw + ([order] if order is not None else [])
    state0 = np.asarray(y0[:n] if work else np.delete(y0, 2)[:n], dtype=float)
    release = _event(lambda t, y: release_fun(y, contact_force), True, -1.0)
    peak = _event(lambda t, y: y[1], False, -1.0)
    events = [release, peak]
    if trapped is not None:
        events.append(_event(lambda t, y: trapped[0](y), True, trapped[1]))
    if not work:  # events that are one component (or a form) marked; the fast extra: a twin of fun
        from .rebound_twin import attach_twins, mark_events

        marks = [getattr(release_fun, "component", None), 1] + (
            [getattr(trapped[0], "component", getattr(trapped[0], "form", None))] if trapped else []
        )
        mark_events(events, marks)
        attach_twins(fun, law, mass, gravity)
        if float_twin is not None:  # (the numpy path's float twin)
            from fode.solvers.adaptive import FLOAT_TWIN

            setattr(fun, FLOAT_TWIN, float_twin)
    res = fode.solve(fun, (t0, t_end), state0, alpha, h=h, method=method, events=events, **solve_kwargs)
    Y = res.y if work else _work_rows(law, res.t, res.y, float(y0[2]), max_overlap)
    if res.status < 0:
        return res.t, Y, res.status, res.message, _Counts.of(res), None, None
    peak_at = trough_at = None
    if res.t_events is not None and len(res.t_events) > 1 and len(res.t_events[1]):
        peak_at = (float(res.t_events[1][0]), float(res.y_events[1][0][0]))
    if trapped is not None and res.t_events is not None and len(res.t_events[2]) and not len(res.t_events[0]):
        trough_at = (float(res.t_events[2][0]), float(res.y_events[2][0][0]))
    return res.t, Y, res.status, res.message, _Counts.of(res), peak_at, trough_at


def _work_rows(law: ContactLaw, t: np.ndarray, Y: np.ndarray, E0: float, max_overlap) -> np.ndarray:
    """The rows ``z, zdot, E (, w)`` from a solution ``z, zdot (, w)``: the work
    ``E = E0 + int P zdot dt`` by the trapezoid rule over the steps ``t`` (the rule the
    solver's own order-1 components follow, at second order)."""
    from scipy.integrate import cumulative_trapezoid

    w = Y[2] if Y.shape[0] > 2 else None
    rate = np.asarray(law.force(Y[0], Y[1], w=w, max_overlap=max_overlap), dtype=float) * Y[1]
    E = E0 + cumulative_trapezoid(rate, t, initial=0.0) if t.size > 1 else np.full(t.shape, E0)
    return np.vstack([Y[:2], E[None, :], Y[2:]])


# --------------------------------------------------------------------------- cohesion
def _fractional_scales(law: Fractional, mass: float, velocity: float, gravity: float, a: float):
    """``(T, G)``: the time scale ``(K/m)^(-1/(2-a))`` and the dimensionless load ``g T / v0``
    of the fractional law at order ``a`` (same k, c)."""
    K = law.c**a * law.k ** (1.0 - a)
    T = (K / mass) ** (-1.0 / (2.0 - a))
    return T, gravity * T / velocity


def _unconstrained_contact(a: float, G: float):
    """``(z, zd)``: the dimensionless overlap and overlap rate of the Mittag-Leffler solution of
    :func:`trough_overlap` as functions of ``tau`` (the fast
    :func:`fode.special.mittag_leffler.mittag_leffler`)."""
    from fode.special.mittag_leffler import mittag_leffler as ml

    g = 2.0 - a

    def zd(tau):
        x = -(np.asarray(tau, float) ** g)
        return ml(x, g, 1.0) + G * tau * ml(x, g, 2.0)

    def z(tau):
        x = -(np.asarray(tau, float) ** g)
        return tau * ml(x, g, 2.0) + G * tau * tau * ml(x, g, 3.0)

    return z, zd


def _first_rise(rate: np.ndarray, start: int = 0) -> int | None:
    """The grid interval ``[i, i + 1]`` of the overlap's first minimum after its peak: the first
    ``i >= start`` with ``rate[i] < 0 <= rate[i + 1]`` after the rate first falls below zero
    (from ``start``); None where it does not turn back on the grid."""
    down = np.flatnonzero(rate[start:] < 0.0) + start
    if not down.size:
        return None
    up = np.flatnonzero(rate[down[0] :] >= 0.0)
    return int(up[0] + down[0]) - 1 if up.size else None


@lru_cache(maxsize=256)
def release_overlap_time(
    alpha: float, load: float = 0.0, tau_max: float | None = None, trapped: bool = False
) -> float:
    """Dimensionless contact time ``t_c / T`` of the unconstrained fractional contact of
    :func:`trough_overlap` (``T = (K/m)^(-1/(2-a))``): where its Mittag-Leffler overlap first
    returns to zero, bracketed on a grid of spacing 0.25 and interpolated linearly on one of
    spacing 0.01 inside the bracket (a span, not a reference); ``+inf`` where the overlap stays
    positive on the grid up to ``tau_max`` (default ``12 + 6 load``). With ``trapped``, the
    first minimum of the overlap after its peak instead where it comes first (the overlap
    turns back before reaching zero: where :func:`rebound`'s run stops, ``stop_when_trapped``).

    Examples
    --------
    An order near 0 is nearly a spring, ``z = sin(tau)``: the contact lasts about ``pi``.

    >>> import math
    >>> from fode.contact.rebound import release_overlap_time
    >>> abs(release_overlap_time(1e-9) - math.pi) < 1e-3
    True
    """
    a, G = float(alpha), float(load)
    if a >= 1.0:
        return math.inf
    tau_max = 12.0 + 6.0 * G if tau_max is None else float(tau_max)
    z, zd = _unconstrained_contact(a, G)
    tau = np.arange(1, max(2, int(tau_max / 0.25) + 1) + 1) * 0.25
    below = np.flatnonzero(np.asarray(z(tau), float) <= 0.0)
    k, f = (int(below[0]) if below.size else tau.size), z
    if trapped:
        rise = _first_rise(np.asarray(zd(tau), float))
        if rise is not None and rise + 1 < k:
            k, f = rise + 1, zd
    if k == tau.size:
        return math.inf
    if k == 0:  # (the first grid point: the overlap is positive just after the impact)
        return float(tau[0])
    fine = np.linspace(tau[k - 1], tau[k], 26)  # (the bracket, at spacing 0.01)
    value = np.asarray(f(fine), float)
    flip = np.flatnonzero(np.sign(value) != np.sign(value[0]))
    j = max(int(flip[0]), 1) if flip.size else 25
    if value[j - 1] == value[j]:
        return float(fine[j])
    return float(fine[j - 1] + (fine[j] - fine[j - 1]) * value[j - 1] / (value[j - 1] - value[j]))


@lru_cache(maxsize=256)
def trough_overlap(alpha: float, load: float = 0.0, tau_max: float | None = None) -> float:
    """Dimensionless overlap ``z / (v0 T)`` of the unconstrained fractional contact
    ``z'' + D^a z = load`` (``z(0) = 0``, ``z'(0) = 1``) at its first local minimum after the
    peak; ``+inf`` where the overlap has no such minimum within ``tau_max`` (it decays
    monotonically or never peaks).

    The solution is ``z = tau E_{g,2}(-tau^g) + load tau^2 E_{g,3}(-tau^g)`` with ``g = 2 - a``
    (the Mittag-Leffler solution of :mod:`fode.contact.analytic`); a negative value means the
    overlap crossed zero before it (the contact releases with ``release="overlap"``), a
    positive one that it turned back before reaching zero (it never releases). Evaluated with
    the fast :func:`fode.special.mittag_leffler.mittag_leffler` on a grid of spacing 0.05 and
    refined by brentq on the overlap rate; remembered per arguments (a rebound under gravity asks
    it at every call).
    """
    from scipy.optimize import brentq

    a, G = float(alpha), float(load)
    if a >= 1.0:
        return math.inf
    tau_max = 12.0 + 6.0 * G if tau_max is None else float(tau_max)
    z, zd = _unconstrained_contact(a, G)
    tau = np.linspace(1e-6, tau_max, int(tau_max / 0.05) + 1)
    rate = np.asarray(zd(tau), float)
    rising = np.flatnonzero(rate > 0.0)  # (the peak comes after the rate was positive)
    k = _first_rise(rate, int(rising[0])) if rising.size else None
    if k is None:
        return math.inf
    t_min = brentq(lambda t: float(zd(t)), tau[k], tau[k + 1], xtol=1e-13)
    return float(z(t_min))


def critical_order(
    law: Fractional, mass: float, velocity: float, gravity: float = 0.0, xtol: float = 1e-6
) -> float:
    """Order above which the fractional contact of ``law`` (its ``k``, ``c``), hit at
    ``velocity`` under ``gravity``, never releases (``release="overlap"``).

    At the critical order the first minimum of the Mittag-Leffler overlap touches zero
    (:func:`trough_overlap` changes sign); the dimensionless load ``g T / v0`` depends on the
    order through ``T``, so the root is found in the order itself, by bisection on the sign
    over [0, 1] (a pure spring, order 0, always releases; a dashpot, order 1, never does).
    Unloaded this is about 0.4009 (:func:`fode.contact.analytic.critical_alpha`)."""
    m = check_positive("mass", mass)
    v0 = check_positive("velocity", velocity)
    g = check_positive("gravity", gravity, allow_zero=True)
    return _critical_order(float(law.k), float(law.c), m, v0, g, float(xtol))


@lru_cache(maxsize=256)
def _critical_order(k: float, c: float, m: float, v0: float, g: float, xtol: float) -> float:
    law = Fractional(k, c, 0.5)
    lo, hi = 0.0, 1.0
    while hi - lo > xtol:
        mid = 0.5 * (lo + hi)
        if trough_overlap(mid, _fractional_scales(law, m, v0, g, mid)[1]) > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def rebound(
    law: ContactLaw,
    mass: float,
    velocity: float,
    gravity: float = 0.0,
    release: str = "overlap",
    h: float | None = None,
    method: str = "pece",
    t_max: float | None = None,
    cluster_size: int = 1,
    stop_when_trapped: bool = True,
    rtol: float | None = None,
    atol=None,
    **solve_kwargs,
) -> ReboundResult:
    """Solve one contact from the impact to the release.

    The contact phase starts at the impact (``t* = 0``, ``z = 0``, ``z' = velocity > 0``) and
    is solved with :func:`fode.solve` as a multi-order Caputo system::

        z'  = zdot                                  (order 1)
        zdot' = gravity - P / m                     (order 1)
        E'  = P zdot                                (order 1: the work of the contact force)
        D^(1-a) w = zdot,  w(0) = 0                 (fractional law with 0 < a < 1 only)

    with ``P = law.force(z, zdot, w)`` and a terminal release event: the overlap returns to
    zero (``release="overlap"``, the paper's criterion) or the force reaches zero
    (``release="force"``, Schwager & Poschel 2007). A peak event (``zdot = 0``) locates the
    maximum overlap. Walton-Braun runs in two phases, loading until ``zdot = 0`` and unloading
    from the located maximum down to the plastic overlap; with ``release="overlap"`` the free
    flight across the plastic dent (no force there) is added in closed form.

    Parameters
    ----------
    law : a :mod:`fode.contact` law (a variable order is fixed at the onset).
    mass : the particle's mass on a plate, the reduced mass for two particles [kg].
    velocity : the impact speed, > 0 [m/s].
    gravity : the acceleration pressing the particle into the contact, >= 0 (9.81 for a
        particle on a plate) [m/s^2].
    h : the step (default: the contact-time scale / :data:`DEFAULT_STEPS_PER_CONTACT`, which
        gives e and t_c to about 3e-7 relative with ``pece``). Not with ``rtol``/``atol``.
    rtol, atol : error control instead of a fixed step: :func:`fode.solve` runs adaptive
        (``pece``, ``pi-trap``, ``pi-rect``) on ``z``, ``zdot`` and, with a fractional law's
        memory, ``w``, and holds the local error of each, weighted per unit step (the
        "Controller" of :mod:`fode.solvers.adaptive`), below ``atol + rtol |y|``. The work
        ``E`` does not act on the motion, so it does not set the steps: it is the trapezoid
        rule of ``P zdot`` over the accepted steps. ``atol`` defaults to ``rtol`` times the
        scale of each controlled component (overlap ``v T``, rate ``v``, memory
        ``v T^(1-a)``, ``T`` the contact-time scale), or is a scalar or one value per
        controlled component (2, or 3 with a fractional law's memory); the rules of
        :mod:`fode.solvers.tolerances` (a ``ToleranceError`` otherwise). The local errors add
        up over the contact, so the error of e and t_c is a small multiple of ``rtol``
        (``benchmarks/bench_adaptive_rebound.py`` prints it against the Mittag-Leffler and
        closed-form values). Then ``ReboundResult.h`` is ``None`` and ``rtol`` is recorded.
        The solver spreads that budget over the span it solves, so a fractional law's contact
        (``release="overlap"``, the default ``t_max``) is solved up to :data:`ADAPTIVE_SPAN`
        times its Mittag-Leffler contact time, or the time of its stop at a positive minimum of
        the overlap (:func:`release_overlap_time`), and again up to ``t_max`` if it has not
        ended by then (the counts then add both solves).
    t_max : the longest contact solved (default ``4 (1 + G)`` contact-time scales,
        ``G = gravity * scale / velocity``).
    cluster_size : passed to a variable-order law at the onset.
    stop_when_trapped : stop as soon as the contact provably never releases (below).
    **solve_kwargs : passed to :func:`fode.solve` (e.g. ``corrector_iterations``; not ``t_eval``).

    Notes
    -----
    **No release (cohesion).** ``released=False`` comes with ``reason``: the overlap at the end and, for a fractional
    law, whether its order is above :func:`critical_order` for this load (``critical_order``).
    With ``release="overlap"`` and ``stop_when_trapped`` (linear, Kuwabara-Kono and fractional
    laws) the run stops (``trapped=True``) at the first local minimum of the overlap after
    the peak when it is still positive:

    * linear and Kuwabara-Kono: ``V(z) = U(z) - m g z`` (``U`` the spring's energy) plus
      ``m zdot^2 / 2`` never grows (its rate is ``-c zdot^2`` or ``-c sqrt(z) zdot^2``);
      at the minimum ``zdot = 0``, so afterwards ``V(z) <= V(z_min)`` and, ``V`` being convex,
      ``z`` stays in ``[z_min, z_max]`` with ``z_min > 0``: it never reaches 0;
    * fractional: the overlap is the Mittag-Leffler solution (see :func:`trough_overlap`);
      the critical order is where its first minimum touches zero, and a positive first
      minimum is the analysis's criterion of no release (the oscillating part of the
      solution decays while the load's creep ``~ tau^a`` grows). Under a load so large that
      the overlap never turns back, the fractional run stops after the window the analysis
      examines, ``tau = t / T <= 12 + 6 G`` (``G = gravity T / velocity``), when the analysis
      predicts no release.
    """
    if not isinstance(law, ContactLaw):
        raise ValueError(f"law must be one of the fode.contact laws, got {type(law).__name__}")
    if "t_eval" in solve_kwargs:
        # the result's last time is the located release, and the work is summed over the steps:
        # output times in place of the steps would give a wrong contact time, e and work
        raise ValueError(
            "t_eval is not an option of rebound: the contact time, e and the work are read from the "
            "solver's own steps (ReboundResult.t); interpolate ReboundResult.t / overlap instead"
        )
    m = check_positive("mass", mass)
    v0 = check_positive("velocity", velocity)
    g = check_positive("gravity", gravity, allow_zero=True)
    check_release(release)
    law = law.at_onset(v0, cluster_size)
    scale = contact_time_scale(law, m, v0)
    adaptive = rtol is not None or atol is not None
    if adaptive:
        if h is not None:
            raise ValueError("give either h (a fixed step) or rtol/atol (error control), not both")
        solve_kwargs = dict(solve_kwargs)
        solve_kwargs.update(_tolerances(law, m, v0, scale, rtol, atol))
        h = None
    else:
        h = _default_step(law, m, scale) if h is None else check_positive("h (step)", h)
    fractional = isinstance(law, Fractional) and law.memory_order is not None
    window = None
    t_max_default = t_max is None
    if t_max is None:
        t_max = 4.0 * scale * (1.0 + g * scale / v0)
        if stop_when_trapped and fractional and release == "overlap" and g > 0:
            T, G = _fractional_scales(law, m, v0, g, float(law.alpha))
            if (12.0 + 6.0 * G) * T < t_max and trough_overlap(float(law.alpha), G) > 0:
                window = (12.0 + 6.0 * G) * T  # the analysis predicts no release
                t_max = window
    else:
        t_max = check_positive("t_max", t_max)
    span = t_max
    if adaptive and fractional and release == "overlap" and t_max_default:
        # the solver spreads its error budget over the span it solves (rtol above): up to the
        # release, or the stop of a contact that never releases
        assert isinstance(law, Fractional)  # (fractional: a Fractional law with a memory)
        a = float(law.alpha)
        T, G = _fractional_scales(law, m, v0, g, a)
        end = release_overlap_time(a, G, t_max / T, trapped=stop_when_trapped)
        span = min(t_max, ADAPTIVE_SPAN * T * end)

    if isinstance(law, WaltonBraun):
        res = _rebound_walton_braun(law, m, v0, g, release, h, method, t_max, solve_kwargs)
        if adaptive:
            res.h, res.rtol = None, solve_kwargs["rtol"]
        return res

    if release == "overlap":

        def release_fun(y, force):
            return y[0]

        release_fun.component = 0  # type: ignore[attr-defined]  # (rebound_twin.attach_twins)
    else:
        # release="force": the contact ends where its force reaches zero, or its overlap if that
        # comes first; the particle leaves force-free from the residual overlap overlap[-1] (the
        # force would turn tensile). A later re-approach is a new contact with its own lower
        # terminal, starting from the overlap it has then (the rule of fode.scenes.simulate).
        def release_fun(y, force):
            return min(force(y), y[0])

    y0 = np.zeros(4)
    y0[1] = v0
    trapped = _trapped_event(law, m, g) if stop_when_trapped and release == "overlap" else None
    t, Y, status, message, counts, peak, trapped_at = _solve_phase(
        law, m, g, y0, 0.0, span, h, method, release_fun, None, solve_kwargs, trapped=trapped
    )
    if status == 0 and span < t_max:  # not released within the span: solve up to t_max
        t, Y, status, message, more, peak, trapped_at = _solve_phase(
            law, m, g, y0, 0.0, t_max, h, method, release_fun, None, solve_kwargs, trapped=trapped
        )
        counts = counts + more
    res = _finish(
        law,
        m,
        v0,
        g,
        release,
        h,
        method,
        t,
        Y,
        status,
        message,
        counts,
        peak,
        None,
        trapped_at,
    )
    res.rtol = solve_kwargs.get("rtol") if adaptive else None
    if not res.released:
        _explain_no_release(res, t_max, window)
    return res


def _tolerances(law: ContactLaw, m: float, v0: float, scale: float, rtol, atol) -> dict:
    """``rtol``/``atol`` for :func:`fode.solve` on the error-controlled components ``z, zdot``
    (and ``w`` with a memory), by the rules of :mod:`fode.solvers.tolerances`; ``atol`` scaled
    per component by default (``rtol`` times each component's scale)."""
    from fode.solvers.tolerances import validate_rtol, validate_tolerances

    order = law.memory_order
    n = 3 if order is not None else 2
    r = 1e-6 if rtol is None else rtol
    if atol is None:
        scales = [v0 * scale, v0] + ([v0 * scale**order] if order is not None else [])
        atol = validate_rtol(r) * np.asarray(scales)
    y0 = np.zeros(n)
    y0[1] = v0
    r, a = validate_tolerances(r, atol, n, y_scale=y0)
    return {"rtol": r, "atol": a}


def _component(i: int):
    """``y -> y[i]``, marked as that component (for :func:`.rebound_twin.attach_twins`)."""

    def value(y):
        return y[i]

    value.component = i  # type: ignore[attr-defined]
    return value


def _trapped_event(law: ContactLaw, m: float, g: float):
    """The event proving that a contact never releases with ``release="overlap"``: the
    energy ``m zdot^2/2 + U(z) - m g z`` falling below 0 (linear, Kuwabara-Kono) or a
    positive minimum of the overlap (fractional); None for the other laws."""
    if _overdamped(law, m) and g == 0.0:
        # never releases (_overdamped); without a load the energy below never falls below 0,
        # so the run stops at the peak (under a load the energy criterion comes first)
        return (_component(1), -1.0)
    if isinstance(law, LinearSpringDashpot):
        k = law.k

        def energy(y):
            return 0.5 * m * y[1] ** 2 + 0.5 * k * y[0] ** 2 - m * g * y[0]

        energy.form = ((0.5 * m, 1, 2), (0.5 * k, 0, 2), (-(m * g), 0, 1))  # type: ignore[attr-defined]
        return (energy, -1.0)
    if isinstance(law, KuwabaraKono):
        k = law.k
        return (lambda y: 0.5 * m * y[1] ** 2 + 0.4 * k * max(y[0], 0.0) ** 2.5 - m * g * y[0], -1.0)
    if isinstance(law, Fractional) and law.memory_order is not None:
        return (_component(1), 1.0)  # the overlap rate turning positive: a minimum
    return None


def _explain_no_release(res: ReboundResult, t_max: float, window: float | None = None) -> None:
    """Fill ``reason`` (and ``critical_order`` for a fractional law) of a contact that did not
    release: trapped at a positive minimum of the overlap, or still overlapping at t_max."""
    z_end = float(res.overlap[-1])
    if _overdamped(res.law, res.mass):
        law = res.law
        ratio = law.c / (2.0 * math.sqrt(law.k * res.mass))
        why = (
            f"the contact is overdamped (damping ratio c/(2 sqrt(k m)) = {ratio:.4g} >= 1): the overlap "
            f"stays positive for all t and decays to 0 without reaching it, so it never releases with "
            f"release='overlap' (z = {z_end:.4g} m at t = {res.t[-1]:.4g} s"
            + ("; stopped there)" if res.trapped else ")")
            + "; release='force' ends it where the force reaches 0"
        )
    elif res.trapped and isinstance(res.law, Fractional):
        why = (
            f"the overlap passed a minimum z = {z_end:.4g} m > 0 at t = {res.t[-1]:.4g} s "
            "without reaching 0: the contact never releases (stopped there)"
        )
    elif res.trapped:
        why = (
            f"at t = {res.t[-1]:.4g} s (z = {z_end:.4g} m) the energy m zdot^2/2 + U(z) - m g z "
            "fell below its value at z = 0, which it can never regain: the contact never "
            "releases (stopped there)"
        )
    elif window is not None:
        res.trapped = True
        why = (
            f"the overlap grows under the load without turning back (z = {z_end:.4g} m at "
            f"t = {res.t[-1]:.4g} s); stopped at the end of the window t <= (12 + 6 G) T that "
            "the Mittag-Leffler analysis examines, which predicts no release"
        )
    else:
        why = f"the overlap is still positive (z = {z_end:.4g} m) at t_max = {t_max:.4g} s"
    law = res.law
    if isinstance(law, Fractional) and res.release == "overlap":
        a = float(law.alpha)
        a_c = critical_order(law, res.mass, res.velocity, res.gravity)
        res.critical_order = a_c
        load = (
            f"gravity {res.gravity:g} m/s^2 at impact speed {res.velocity:g} m/s"
            if res.gravity
            else "no load"
        )
        if a > a_c:
            why += (
                f"; alpha = {a:g} is above the critical order {a_c:.4f} for this load "
                f"({load}): the contact is cohesive"
            )
        else:
            why += (
                f"; alpha = {a:g} is below the critical order {a_c:.4f} for this load "
                f"({load}), so it should release later: raise t_max"
            )
    res.reason = why
    res.message = why


def _finish(
    law, m, v0, g, release, h, method, t, Y, status, message, counts, peak, max_overlap, trough_at=None
) -> ReboundResult:
    z, zd, E = Y[0], Y[1], Y[2]
    w = Y[3] if Y.shape[0] > 3 else None
    force = np.asarray(law.force(z, zd, w=w, max_overlap=max_overlap), dtype=float)
    trapped = trough_at is not None
    released = status == 1 and not trapped
    if status < 0:
        raise RuntimeError(f"fode.solve failed during the contact: {message}")
    if released and not (zd[-1] < 0.0 and t[-1] > t[0]):
        # a release needs the overlap to be shrinking: a release located at the impact, or with
        # z' >= 0, is a step that does not resolve the contact (it would give e <= 0)
        raise RuntimeError(
            f"the release was located at t = {t[-1] - t[0]:.4g} s with the overlap rate "
            f"{zd[-1]:.4g} m/s >= 0 (not separating): the step h = {h:.4g} s does not resolve the "
            "contact; use a smaller h"
        )
    if released and -zd[-1] / v0 > 1.05:
        # every law of fode.contact is passive: a release faster than the impact gained energy
        # (5% is beyond the discretisation error of any resolved contact: 0.7% for a spring
        # with 100 steps per contact)
        raise RuntimeError(
            f"the release speed {-zd[-1]:.4g} m/s exceeds the impact speed {v0:.4g} m/s (restitution "
            f"{-zd[-1] / v0:.4g} > 1, energy gained, impossible for a passive contact law): the step "
            f"h = {h:.4g} s does not resolve the contact; use a smaller h"
        )
    zmax = peak[1] if peak is not None else float(np.max(z))
    return ReboundResult(
        restitution=float(-zd[-1] / v0) if released else 0.0,
        contact_time=float(t[-1] - t[0]) if released else math.inf,
        max_overlap=float(zmax),
        released=released,
        energy_dissipated=float(E[-1]),
        t=np.asarray(t),
        overlap=np.asarray(z),
        overlap_rate=np.asarray(zd),
        force=force,
        status=status,
        message=message if released else (message or "no release before t_max"),
        law=law,
        mass=m,
        velocity=v0,
        gravity=g,
        release=release,
        h=h,
        method=method,
        nsteps=counts.nsteps,
        nrejected=counts.nrejected,
        nfev=counts.nfev,
        memory=w,
        trapped=trapped,
    )


def _rebound_walton_braun(law: WaltonBraun, m, v0, g, release, h, method, t_max, solve_kwargs):
    """Loading until zdot = 0, unloading to the plastic overlap, free flight (overlap release)."""
    y0 = np.array([0.0, v0, 0.0])

    def peak_fun(y, force):
        return y[1]

    t1, Y1, status, msg, c1, _, _ = _solve_phase(
        law, m, g, y0, 0.0, t_max, h, method, peak_fun, None, solve_kwargs
    )
    if status != 1:
        raise RuntimeError(f"Walton-Braun loading phase did not reach the peak: {msg}")
    zmax = float(Y1[0, -1])
    zp = float(law.plastic_overlap(zmax))
    # unloading: force k_u (z - z_p) > 0 down to z_p (the force release)
    t2, Y2, status, msg, c2, _, _ = _solve_phase(
        law, m, g, Y1[:, -1], float(t1[-1]), t_max, h, method, lambda y, force: y[0] - zp, zmax, solve_kwargs
    )
    t = np.concatenate([t1, t2[1:]])
    Y = np.concatenate([Y1, Y2[:, 1:]], axis=1)
    force = np.concatenate([law.force(Y1[0], Y1[1]), law.force(Y2[0, 1:], Y2[1, 1:], max_overlap=zmax)])
    if status == 1 and release == "overlap":
        # free flight across the dent: z = z_p + v s + g s^2 / 2 reaches 0
        v = float(Y[1, -1])
        if g > 0:
            disc = v * v - 2.0 * g * zp
            if disc < 0:
                status, msg = 0, "the particle falls back into the plastic dent before leaving it"
            else:
                s = (-v - math.sqrt(disc)) / g
        else:
            s = zp / -v
        if status == 1:
            ts = float(t[-1]) + np.linspace(0.0, s, 21)[1:]
            ss = ts - float(t[-1])
            zs = zp + v * ss + 0.5 * g * ss**2
            vs = v + g * ss
            t = np.concatenate([t, ts])
            Y = np.concatenate([Y, np.vstack([zs, vs, np.full_like(ss, Y[2, -1])])], axis=1)
            force = np.concatenate([force, np.zeros_like(ss)])
            Y[0, -1] = 0.0
    released = status == 1
    return ReboundResult(
        restitution=float(-Y[1, -1] / v0) if released else 0.0,
        contact_time=float(t[-1]) if released else math.inf,
        max_overlap=zmax,
        released=released,
        energy_dissipated=float(Y[2, -1]),
        t=t,
        overlap=Y[0],
        overlap_rate=Y[1],
        force=np.asarray(force, dtype=float),
        status=status,
        message=msg,
        law=law,
        mass=m,
        velocity=v0,
        gravity=g,
        release=release,
        h=h,
        method=method,
        nsteps=(c1 + c2).nsteps,
        nrejected=(c1 + c2).nrejected,
        nfev=(c1 + c2).nfev,
    )


@dataclass
class BouncingTrajectory:
    """A particle dropped on a plate: ``gap = x - r`` (negative = overlap) against time, with the
    :class:`ReboundResult` of every contact (each contact's memory starts at its own onset)."""

    t: np.ndarray
    gap: np.ndarray
    contacts: list

    def gap_at(self, t) -> np.ndarray:
        return np.interp(t, self.t, self.gap)


def bouncing_trajectory(
    law: ContactLaw,
    mass: float,
    gap0: float,
    velocity0: float = 0.0,
    gravity: float = 9.81,
    t_end: float = 0.5,
    steps: int | None = None,
    max_contacts: int = 40,
    flight_points: int = 60,
    max_steps: int = 20000,
) -> BouncingTrajectory:
    """Paper Eqs. 14-15: free flights in closed form, every contact by :func:`rebound` with
    gravity (``steps`` per contact-time scale; default as in :func:`rebound`). ``velocity0 >= 0``
    is the initial downward speed, ``gap0 > 0`` the initial height of the particle's lowest point.
    A contact that does not release before ``t_end`` ends the trajectory resting on the plate;
    its step is coarsened to at most ``max_steps`` steps over the remaining time."""
    m = check_positive("mass", mass)
    gap0 = check_positive("gap0", gap0)
    v = check_positive("velocity0", velocity0, allow_zero=True)
    g = check_positive("gravity", gravity)
    t_end = check_positive("t_end", t_end)
    ts, gaps, contacts = [np.array([0.0])], [np.array([gap0])], []
    t, gap = 0.0, gap0
    while t < t_end and len(contacts) < max_contacts:
        # flight down from the height gap with downward speed v: gap - v s - g s^2/2 = 0
        s = (-v + math.sqrt(v * v + 2.0 * g * gap)) / g if gap > 0 else 0.0
        ss = np.linspace(0.0, s, flight_points)[1:]
        ts.append(t + ss)
        gaps.append(gap - v * ss - 0.5 * g * ss**2)
        t += s
        v_imp = v + g * s
        if t >= t_end or v_imp <= 0:
            break
        contact_law = law.at_onset(v_imp, 1)
        scale = contact_time_scale(contact_law, m, v_imp)
        h = scale / (DEFAULT_STEPS_PER_CONTACT if steps is None else steps)
        h = max(h, (t_end - t) / max_steps)
        # the trajectory goes on to t_end while resting: no early stop of a trapped contact
        r = rebound(
            contact_law, m, v_imp, gravity=g, h=h, t_max=max(t_end - t, 2 * scale), stop_when_trapped=False
        )
        contacts.append(r)
        ts.append(t + r.t[1:])
        gaps.append(-r.overlap[1:])
        t += float(r.t[-1])
        if not r.released:
            break
        u = -float(r.overlap_rate[-1])  # upward speed leaving the plate
        if u <= 0:
            break
        # flight up and back down to the plate: closed form, next impact at speed u
        s = 2.0 * u / g
        ss = np.linspace(0.0, s, 2 * flight_points)[1:-1]
        ts.append(t + ss)
        gaps.append(u * ss - 0.5 * g * ss**2)
        t += s
        gap, v = 0.0, u
        # next contact starts at the plate with impact speed u (loop: zero flight, then contact)
    tt = np.concatenate(ts)
    gg = np.concatenate(gaps)
    keep = tt <= t_end
    return BouncingTrajectory(tt[keep], gg[keep], contacts)
