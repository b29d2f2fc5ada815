"""Single-contact rebound: one particle on a plate (or two particles through the reduced mass).

The contact phase starts at the impact (``t* = 0``, ``z = 0``, ``z' = velocity > 0``) and is
solved with :func:`fode.solve` as a multi-order Caputo system (DESIGN.md)::

    z'  = zdot                                  (order 1)
    zdot' = gravity - P / m                     (order 1)
    E'  = P zdot                                (order 1: the work of the contact force)
    D^(1-a) w = zdot,  w(0) = 0                 (fractional law with 0 < a < 1 only)

with ``P = law.force(z, zdot, w)`` and a terminal release event: the overlap returns to zero
(``release="overlap"``, the paper's criterion) or the force reaches zero (``release="force"``,
Schwager & Poschel 2007). ``gravity >= 0`` is the acceleration pressing the particle into the
contact (9.81 for a particle resting on a plate). A peak event (``zdot = 0``) locates the
maximum overlap. Walton-Braun runs in two phases, loading until ``zdot = 0`` and unloading
from the located maximum down to the plastic overlap; with ``release="overlap"`` the free
flight across the plastic dent (no force there) is added in closed form.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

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

__all__ = ["ReboundResult", "rebound", "contact_time_scale", "DEFAULT_STEPS_PER_CONTACT",
           "BouncingTrajectory", "bouncing_trajectory"]

#: default step: the contact-time scale divided by this
DEFAULT_STEPS_PER_CONTACT = 8000


@dataclass
class ReboundResult:
    """Outcome of one contact. ``restitution`` is ``-zdot(t_c) / velocity`` (0 and
    ``contact_time = inf`` when the contact never released before ``t_max``)."""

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
    h: float
    method: str
    nsteps: int = 0
    memory: np.ndarray | None = field(default=None, repr=False)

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
        return 0.5 * self.mass * (self.velocity ** 2 - v_end ** 2) + self.mass * self.gravity * zc

    def as_dict(self) -> dict:
        return {
            "restitution": self.restitution,
            "contact_time": self.contact_time if self.released else None,
            "max_overlap": self.max_overlap,
            "released": self.released,
            "energy_dissipated": self.energy_dissipated,
            "status": self.status,
            "message": self.message,
            "h": self.h,
            "method": self.method,
            "nsteps": self.nsteps,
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
        return max(math.pi / w0, 2.0 / gamma)
    if isinstance(law, KuwabaraKono):
        Z = (mass * velocity ** 2 / law.k) ** 0.4
        return 3.2 * Z / velocity
    if isinstance(law, WaltonBraun):
        from fode.contact.analytic import walton_braun_contact_time

        return walton_braun_contact_time(law.k, law.k_unload, mass, "overlap")
    raise ValueError(f"law must be one of the fode.contact laws, got {type(law).__name__}")


def _event(fun, terminal: bool, direction: float):
    fun.terminal = terminal
    fun.direction = direction
    return fun


def _solve_phase(law: ContactLaw, mass: float, gravity: float, y0: np.ndarray, t0: float,
                 t_end: float, h: float, method: str, release_fun, max_overlap, solve_kwargs):
    """One phase of a contact; returns (t, Y, status, message, nsteps, peak (t, z) or None)."""
    import fode

    order = law.memory_order
    n = 4 if order is not None else 3

    def contact_force(y):
        w = y[3] if order is not None else None
        return float(law.force(y[0], y[1], w=w, max_overlap=max_overlap))

    def fun(t, y):
        p = contact_force(y)
        out = [y[1], gravity - p / mass, p * y[1]]
        if order is not None:
            out.append(y[1])
        return np.asarray(out)

    alpha = [1.0, 1.0, 1.0] + ([order] if order is not None else [])
    release = _event(lambda t, y: release_fun(y, contact_force), True, -1.0)
    peak = _event(lambda t, y: y[1], False, -1.0)
    res = fode.solve(fun, (t0, t_end), np.asarray(y0[:n], dtype=float), alpha, h=h,
                     method=method, events=[release, peak], **solve_kwargs)
    if res.status < 0:
        return res.t, res.y, res.status, res.message, res.nsteps, None
    peak_at = None
    if res.t_events is not None and len(res.t_events) > 1 and len(res.t_events[1]):
        peak_at = (float(res.t_events[1][0]), float(res.y_events[1][0][0]))
    return res.t, res.y, res.status, res.message, res.nsteps, peak_at


def rebound(law: ContactLaw, mass: float, velocity: float, gravity: float = 0.0,
            release: str = "overlap", h: float | None = None, method: str = "pece",
            t_max: float | None = None, cluster_size: int = 1,
            **solve_kwargs) -> ReboundResult:
    """Solve one contact from the impact to the release (see the module doc).

    ``mass``: the particle's mass on a plate, the reduced mass for two particles;
    ``velocity > 0``: the impact speed; ``h``: the step (default: the contact-time scale /
    :data:`DEFAULT_STEPS_PER_CONTACT`, which gives e and t_c to about 3e-7 relative with
    ``pece``); ``t_max``: the longest contact solved (default ``4 (1 + G)`` contact-time
    scales, ``G = gravity * scale / velocity``); ``cluster_size``: passed to a variable-order law at the onset;
    further keywords go to :func:`fode.solve` (e.g. ``corrector_iterations``).
    """
    if not isinstance(law, ContactLaw):
        raise ValueError(f"law must be one of the fode.contact laws, got {type(law).__name__}")
    m = check_positive("mass", mass)
    v0 = check_positive("velocity", velocity)
    g = check_positive("gravity", gravity, allow_zero=True)
    check_release(release)
    law = law.at_onset(v0, cluster_size)
    scale = contact_time_scale(law, m, v0)
    h = scale / DEFAULT_STEPS_PER_CONTACT if h is None else check_positive("h (step)", h)
    if t_max is None:
        t_max = 4.0 * scale * (1.0 + g * scale / v0)
    else:
        t_max = check_positive("t_max", t_max)

    if isinstance(law, WaltonBraun):
        return _rebound_walton_braun(law, m, v0, g, release, h, method, t_max, solve_kwargs)

    if release == "overlap":
        release_fun = lambda y, force: y[0]
    else:
        # release="force": the contact ends where its force reaches zero, or its overlap if that
        # comes first; the particle leaves force-free from the residual overlap overlap[-1] (the
        # force would turn tensile). A later re-approach is a new contact with its own lower
        # terminal, starting from the overlap it has then (the rule of fode.scenes.simulate).
        release_fun = lambda y, force: min(force(y), y[0])
    y0 = np.zeros(4)
    y0[1] = v0
    t, Y, status, message, nsteps, peak = _solve_phase(
        law, m, g, y0, 0.0, t_max, h, method, release_fun, None, solve_kwargs)
    return _finish(law, m, v0, g, release, h, method, t, Y, status, message, nsteps, peak, None)


def _finish(law, m, v0, g, release, h, method, t, Y, status, message, nsteps, peak,
            max_overlap) -> ReboundResult:
    z, zd, E = Y[0], Y[1], Y[2]
    w = Y[3] if Y.shape[0] > 3 else None
    force = np.asarray(law.force(z, zd, w=w, max_overlap=max_overlap), dtype=float)
    released = status == 1
    if status < 0:
        raise RuntimeError(f"fode.solve failed during the contact: {message}")
    zmax = peak[1] if peak is not None else float(np.max(z))
    return ReboundResult(
        restitution=float(-zd[-1] / v0) if released else 0.0,
        contact_time=float(t[-1] - t[0]) if released else math.inf,
        max_overlap=float(zmax),
        released=released,
        energy_dissipated=float(E[-1]),
        t=np.asarray(t), overlap=np.asarray(z), overlap_rate=np.asarray(zd), force=force,
        status=status, message=message if released else (message or "no release before t_max"),
        law=law, mass=m, velocity=v0, gravity=g, release=release, h=h, method=method,
        nsteps=nsteps, memory=w,
    )


def _rebound_walton_braun(law: WaltonBraun, m, v0, g, release, h, method, t_max, solve_kwargs):
    """Loading until zdot = 0, unloading to the plastic overlap, free flight (overlap release)."""
    y0 = np.array([0.0, v0, 0.0])
    peak_fun = lambda y, force: y[1]
    t1, Y1, status, msg, n1, _ = _solve_phase(law, m, g, y0, 0.0, t_max, h, method,
                                              peak_fun, None, solve_kwargs)
    if status != 1:
        raise RuntimeError(f"Walton-Braun loading phase did not reach the peak: {msg}")
    zmax = float(Y1[0, -1])
    zp = float(law.plastic_overlap(zmax))
    # unloading: force k_u (z - z_p) > 0 down to z_p (the force release)
    t2, Y2, status, msg, n2, _ = _solve_phase(
        law, m, g, Y1[:, -1], float(t1[-1]), t_max, h, method,
        lambda y, force: y[0] - zp, zmax, solve_kwargs)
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
            zs = zp + v * ss + 0.5 * g * ss ** 2
            vs = v + g * ss
            t = np.concatenate([t, ts])
            Y = np.concatenate([Y, np.vstack([zs, vs, np.full_like(ss, Y[2, -1])])], axis=1)
            force = np.concatenate([force, np.zeros_like(ss)])
            Y[0, -1] = 0.0
    released = status == 1
    return ReboundResult(
        restitution=float(-Y[1, -1] / v0) if released else 0.0,
        contact_time=float(t[-1]) if released else math.inf,
        max_overlap=zmax, released=released, energy_dissipated=float(Y[2, -1]),
        t=t, overlap=Y[0], overlap_rate=Y[1], force=np.asarray(force, dtype=float),
        status=status, message=msg, law=law, mass=m, velocity=v0, gravity=g, release=release,
        h=h, method=method, nsteps=n1 + n2,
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


def bouncing_trajectory(law: ContactLaw, mass: float, gap0: float, velocity0: float = 0.0,
                        gravity: float = 9.81, t_end: float = 0.5, steps: int | None = None,
                        max_contacts: int = 40, flight_points: int = 60,
                        max_steps: int = 20000) -> BouncingTrajectory:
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
        gaps.append(gap - v * ss - 0.5 * g * ss ** 2)
        t += s
        v_imp = v + g * s
        if t >= t_end or v_imp <= 0:
            break
        contact_law = law.at_onset(v_imp, 1)
        scale = contact_time_scale(contact_law, m, v_imp)
        h = scale / (DEFAULT_STEPS_PER_CONTACT if steps is None else steps)
        h = max(h, (t_end - t) / max_steps)
        r = rebound(contact_law, m, v_imp, gravity=g, h=h, t_max=max(t_end - t, 2 * scale))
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
        gaps.append(u * ss - 0.5 * g * ss ** 2)
        t += s
        gap, v = 0.0, u
        # next contact starts at the plate with impact speed u (loop: zero flight, then contact)
    tt = np.concatenate(ts)
    gg = np.concatenate(gaps)
    keep = tt <= t_end
    return BouncingTrajectory(tt[keep], gg[keep], contacts)
