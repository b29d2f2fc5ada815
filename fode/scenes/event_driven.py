"""Event-driven (hard-sphere) reference for a 1-D column of particles with restitution ``e``.

Collisions are instantaneous and binary: particles ``i`` and ``i+1`` (masses ``m1``, ``m2``,
velocities ``u1 > u2`` approaching) leave with

    u1' = u1 - (1 + e) m2 / (m1 + m2) (u1 - u2),   u2' = u2 + (1 + e) m1 / (m1 + m2) (u1 - u2),

a particle hitting the plate (infinite mass) with ``u' = -e_plate u``. Between collisions the
particles fly freely (constant gravity ``g`` along the axis allowed). The state keeps the
gaps themselves (not only the positions), so touching stays exactly touching.

**Simultaneous collisions** (a touching column, or several gaps closing at the same instant
within round-off) are resolved *sequentially, from the plate upwards*: the plate contact
first, then the pairs (0, 1), (1, 2), ... in order of increasing position; the sweep is
repeated until no touching pair approaches. Each resolution is one binary collision (counted
in ``n_collisions``). Other orders give other results (the event-driven model is not unique
for multiple contacts; Luding et al. 1994).

**Inelastic collapse** (infinitely many collisions in finite time, e.g. a ball bouncing on a
plate under gravity, or the zero-time sequences inside a touching column): a collision whose
approach speed is below ``collapse_speed`` (default ``1e-10`` times the largest initial
speed) is declared a collapse. It is reported (``collapse_time``, ``collapse_pairs``) and,
with ``on_collapse="stick"`` (default without gravity), resolved perfectly inelastically (the
pair leaves with its common velocity, or at rest on the plate), which is the limit of the
infinite sequence; ``on_collapse="stop"`` ends the run there with status ``"collapse"``.
``max_collisions`` bounds the work in every case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["EventDrivenResult", "event_driven_column", "binary_collision"]


def binary_collision(u1: float, u2: float, m1: float, m2: float, e: float) -> tuple[float, float]:
    """Post-collision velocities of a central collision with restitution ``e`` (momentum
    conserved, relative velocity reversed and scaled by ``e``)."""
    du = (1.0 + e) * (u1 - u2) / (m1 + m2)
    return u1 - m2 * du, u2 + m1 * du


@dataclass
class EventDrivenResult:
    """Final state of :func:`event_driven_column`.

    ``status``: "separated" (no collision can happen any more; only without gravity),
    "t_end", "collapse" (``on_collapse="stop"``) or "max_collisions". ``collisions``: list of
    ``(t, i, j)`` with ``j = -1`` for the plate."""

    t: float
    positions: np.ndarray
    velocities: np.ndarray
    masses: np.ndarray
    kinetic_initial: float
    kinetic_final: float
    n_collisions: int
    status: str
    message: str
    collisions: list[tuple[float, int, int]] = field(default_factory=list)
    collapse_time: float | None = None
    collapse_pairs: list[tuple[int, int]] = field(default_factory=list)

    @property
    def energy_ratio(self) -> float:
        """Final over initial kinetic energy, the quantity of figure 7 of the paper."""
        return self.kinetic_final / self.kinetic_initial if self.kinetic_initial > 0 else math.inf

    def as_dict(self) -> dict:
        return {
            "t": self.t,
            "energy_ratio": self.energy_ratio,
            "n_collisions": self.n_collisions,
            "status": self.status,
            "message": self.message,
            "collapse_time": self.collapse_time,
            "n_collapse_pairs": len(self.collapse_pairs),
            "velocities": self.velocities.tolist(),
        }


def _check(name: str, arr: np.ndarray, positive: bool) -> None:
    if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0)):
        raise ValueError(f"{name} must be finite{' and > 0' if positive else ''}, got {arr}")


def event_driven_column(
    positions,
    velocities,
    radii,
    masses,
    e: float,
    *,
    plate: float | None = 0.0,
    e_plate: float | None = None,
    gravity: float = 0.0,
    t_end: float = math.inf,
    max_collisions: int = 1_000_000,
    collapse_speed: float | None = None,
    on_collapse: str | None = None,
    record: bool = False,
) -> EventDrivenResult:
    """Event-driven simulation of particles on a line, ``positions`` ascending, above an
    optional plate at ``plate`` (None: no plate). See the module doc for the model.

    ``e`` (particle-particle) and ``e_plate`` (particle-plate, default ``e``) in [0, 1];
    ``gravity`` the acceleration along the axis (e.g. -9.81). Without gravity the run ends
    when the particles separate for good (velocities non-decreasing upwards and the lowest
    one leaving the plate); with gravity it needs a finite ``t_end``.
    """
    x = np.array(positions, dtype=float).ravel()
    u = np.array(velocities, dtype=float).ravel()
    r = np.broadcast_to(np.asarray(radii, dtype=float), x.shape).copy()
    m = np.broadcast_to(np.asarray(masses, dtype=float), x.shape).copy()
    n = x.size
    if n == 0 or u.size != n:
        raise ValueError(
            f"positions and velocities must be non-empty of equal length, got {x.size} and {u.size}"
        )
    _check("positions", x, False)
    _check("velocities", u, False)
    _check("radii", r, True)
    _check("masses", m, True)
    e = float(e)
    e_plate = e if e_plate is None else float(e_plate)
    for name, val in (("e", e), ("e_plate", e_plate)):
        if not (0.0 <= val <= 1.0):
            raise ValueError(f"{name} (restitution) must be in [0, 1], got {val!r}")
    g = float(gravity)
    if not math.isfinite(g):
        raise ValueError(f"gravity must be finite, got {gravity!r}")
    if g != 0.0 and not math.isfinite(t_end):
        raise ValueError(
            "t_end must be finite when gravity is non-zero (the column never separates for good)"
        )
    if on_collapse is None:
        on_collapse = "stick" if g == 0.0 else "stop"
    if on_collapse not in ("stick", "stop"):
        raise ValueError(f"on_collapse must be 'stick' or 'stop', got {on_collapse!r}")
    if on_collapse == "stick" and g != 0.0:
        raise ValueError(
            "on_collapse='stick' needs gravity = 0 (a particle resting on the "
            "plate under gravity is a collapse that event-driven cannot go past)"
        )
    if int(max_collisions) < 1:
        raise ValueError(f"max_collisions must be >= 1, got {max_collisions!r}")
    # speed scale of the run: the largest speed, or the speed gained falling across the column
    height = float(x[-1] - x[0] + 2 * r.max() + (x[0] - plate if plate is not None else 0.0))
    scale = max(float(np.max(np.abs(u))), math.sqrt(2.0 * abs(g) * abs(height)), 1e-300)
    if collapse_speed is None:
        collapse_speed = 1e-10 * scale
    # relative speeds below `rest` count as resting (round-off of stuck pairs)
    rest = 1e-3 * float(collapse_speed)
    gaps = x[1:] - x[:-1] - r[1:] - r[:-1]
    tol = 1e-9 * float(np.min(r))
    if np.any(gaps < -tol):
        k = int(np.argmin(gaps))
        raise ValueError(
            f"particles {k} and {k + 1} overlap (gap {gaps[k]:.3g} m) or the positions are not ascending"
        )
    gaps = np.maximum(gaps, 0.0)
    has_plate = plate is not None
    wall_gap = float(x[0] - r[0] - plate) if has_plate else math.inf
    if has_plate and wall_gap < -tol:
        raise ValueError(f"particle 0 overlaps the plate (gap {wall_gap:.3g} m)")
    wall_gap = max(wall_gap, 0.0)
    x0 = float(x[0])
    ke0 = float(0.5 * np.sum(m * u * u))
    t = 0.0
    count = 0
    log: list[tuple[float, int, int]] = []
    collapse_time = None
    collapse_pairs: list[tuple[int, int]] = []
    status, message = "", ""

    def resolve() -> str | None:
        """Sweep touching, approaching pairs from the plate upwards until none approaches."""
        nonlocal count, collapse_time
        while True:
            hit = False
            if has_plate and wall_gap == 0.0 and u[0] < -rest:
                if -u[0] < collapse_speed:
                    collapse_time = t if collapse_time is None else collapse_time
                    collapse_pairs.append((0, -1))
                    if on_collapse == "stop":
                        return "collapse"
                    u[0] = 0.0
                else:
                    u[0] = -e_plate * u[0]
                count += 1
                hit = True
                if record:
                    log.append((t, 0, -1))
            touching = np.nonzero((gaps == 0.0) & (u[:-1] - u[1:] > rest))[0]
            for k in touching:
                if not u[k] - u[k + 1] > rest:  # changed by the previous pair of this sweep
                    continue
                if u[k] - u[k + 1] < collapse_speed:
                    collapse_time = t if collapse_time is None else collapse_time
                    collapse_pairs.append((int(k), int(k + 1)))
                    if on_collapse == "stop":
                        return "collapse"
                    u[k], u[k + 1] = binary_collision(u[k], u[k + 1], m[k], m[k + 1], 0.0)
                else:
                    u[k], u[k + 1] = binary_collision(u[k], u[k + 1], m[k], m[k + 1], e)
                count += 1
                hit = True
                if record:
                    log.append((t, int(k), int(k + 1)))
            if count >= max_collisions:
                return "max_collisions"
            if not hit:
                return None

    while True:
        stop = resolve()
        if stop:
            status = stop
            message = (
                f"inelastic collapse at t = {collapse_time:.6g} between {collapse_pairs[-1]}"
                if stop == "collapse"
                else f"max_collisions = {max_collisions} reached at t = {t:.6g}"
            )
            break
        # next collision: pairs close linearly (equal accelerations), the plate gap quadratically
        du = u[:-1] - u[1:]
        with np.errstate(divide="ignore", invalid="ignore"):
            dt_pairs = np.where(du > rest, gaps / du, math.inf)
        dt = float(np.min(dt_pairs)) if dt_pairs.size else math.inf
        dt_wall = math.inf
        if has_plate:
            a, b, c = 0.5 * g, u[0], wall_gap  # c + b s + a s^2 = 0, smallest s > 0
            if c == 0.0 and abs(b) <= rest and a < 0.0:
                # resting on the plate under gravity: the end of an inelastic collapse
                collapse_time = t if collapse_time is None else collapse_time
                collapse_pairs.append((0, -1))
                status = "collapse"
                message = f"inelastic collapse: particle 0 comes to rest on the plate at t = {t:.6g}"
                break
            if a == 0.0:
                dt_wall = c / -b if b < -rest else math.inf
            else:
                disc = b * b - 4.0 * a * c
                if disc >= 0.0:
                    sq = math.sqrt(disc)
                    roots = [s for s in ((-b - sq) / (2 * a), (-b + sq) / (2 * a)) if s > 0.0]
                    dt_wall = min(roots) if roots else math.inf
        dt = min(dt, dt_wall)
        if not math.isfinite(dt):
            status, message = "separated", f"all particles separate for good at t = {t:.6g}"
            break
        if t + dt > t_end:
            dt = t_end - t
            final = True
        else:
            final = False
        # advance
        gaps = np.maximum(gaps - du * dt, 0.0)
        x0 += u[0] * dt + 0.5 * g * dt * dt
        if has_plate:
            wall_gap = max(wall_gap + u[0] * dt + 0.5 * g * dt * dt, 0.0)
        u += g * dt
        t += dt
        if final:
            status, message = "t_end", f"reached t_end = {t_end}"
            break
        # the colliding gaps (and any closed to round-off) are exactly zero
        gaps[(dt_pairs <= dt * (1.0 + 1e-12)) | (gaps <= 1e-3 * tol)] = 0.0
        if has_plate and (dt_wall <= dt * (1.0 + 1e-12) or wall_gap <= 1e-3 * tol):
            wall_gap = 0.0
    pos = x0 + np.concatenate([[0.0], np.cumsum(gaps + r[:-1] + r[1:])])
    ke = float(0.5 * np.sum(m * u * u))
    return EventDrivenResult(
        t, pos, u.copy(), m, ke0, ke, count, status, message, log, collapse_time, collapse_pairs
    )
