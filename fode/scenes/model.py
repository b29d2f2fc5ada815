"""Scene data model: particles, plates, gravity and one contact law per pair type.

A :class:`Scene` is the input of :func:`fode.scenes.simulate` (paper Eq. 1 without rotation:
``m_i x_i'' = m_i g + sum_j P_ij e_ij``, central normal forces only). Everything is validated
on construction; a ValueError names the offending entry (``particles[2].radius``, ...).

Geometry: a particle is a sphere (a disc in 2-D, a segment in 1-D) of radius ``r``; the
overlap of two particles is ``z = r_i + r_j - |x_j - x_i|`` (paper Eq. 2), of a particle and
a plate (a fixed half-space ``{x : (x - point) . normal >= 0}``, infinite mass)
``z = r_i - (x_i - point) . normal``. Particles touching at t = 0 (gap 0 within
:data:`TOUCH_TOL` of the radii) start their contacts at t = 0; overlapping beyond that is an
error.

Order rules (:class:`StepOrder`, :class:`PowerLawOrder`) are picklable callables for the
``alpha`` of a :class:`fode.contact.Fractional` law whose order is chosen per contact at its
onset (paper Fig. 5: by impact velocity; Fig. 7: by the size of the touching cluster).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fode.contact.laws import ContactLaw, check_release
from fode.scenes.settings import SimulationSettings

__all__ = ["Particle", "Plate", "Scene", "StepOrder", "PowerLawOrder", "TOUCH_TOL", "SPEED_OF_LIGHT"]

#: initial speeds (and the speed of a fall across the scene) must stay below it [m/s]
SPEED_OF_LIGHT = 299_792_458.0

#: particles whose gap is below TOUCH_TOL * (sum of radii) count as touching (gap 0)
TOUCH_TOL = 1e-9


def _real(value: object) -> bool:
    """A real number: int or float (numpy's too), never a boolean or a string."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _vector(name: str, value: object, dim: int | None = None) -> tuple[float, ...]:
    items = value.tolist() if isinstance(value, np.ndarray) else value
    items = items if isinstance(items, (list, tuple)) else [items]
    if not all(_real(v) for v in items):
        raise ValueError(
            f"{name} must be a list of 1 to 3 real numbers (int or float; not booleans or "
            f"strings), got {value!r}"
        )
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a list of 1 to 3 real numbers, got {value!r}") from None
    if arr.ndim != 1 or not (1 <= arr.size <= 3):
        raise ValueError(f"{name} must be a list of 1 to 3 real numbers, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if dim is not None and arr.size != dim:
        raise ValueError(
            f"{name} must have {dim} component(s) (the scene's dimension), got {arr.size}: {value!r}"
        )
    return tuple(float(v) for v in arr)


def _positive(name: str, value: Any) -> float:
    if not _real(value):
        raise ValueError(
            f"{name} must be a real number (int or float; not a boolean or a string) in "
            f"(0, inf), got {value!r}"
        )
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be finite and in (0, inf), got {value!r}")
    return v


@dataclass(frozen=True)
class Particle:
    """A sphere with centre ``position``, ``velocity``, ``radius`` and ``mass`` (SI units)."""

    position: Sequence[float]
    velocity: Sequence[float]
    radius: float
    mass: float
    name: str = ""

    def validated(self, label: str, dim: int | None = None) -> Particle:
        pos = _vector(f"{label}.position", self.position, dim)
        vel = _vector(f"{label}.velocity", self.velocity, len(pos))
        return Particle(
            pos,
            vel,
            _positive(f"{label}.radius", self.radius),
            _positive(f"{label}.mass", self.mass),
            str(self.name),
        )


@dataclass(frozen=True)
class Plate:
    """A fixed plate (wall): the half-space ``dot(x - point, normal) >= 0`` is free space."""

    point: Sequence[float]
    normal: Sequence[float]
    name: str = ""

    def validated(self, label: str, dim: int) -> Plate:
        point = _vector(f"{label}.point", self.point, dim)
        normal = np.asarray(_vector(f"{label}.normal", self.normal, dim))
        norm = float(np.linalg.norm(normal))
        if norm == 0.0:
            raise ValueError(f"{label}.normal must be a non-zero vector, got {self.normal!r}")
        return Plate(point, tuple(float(v) for v in normal / norm), str(self.name))


@dataclass(frozen=True)
class StepOrder:
    """Order chosen at onset from the impact velocity: ``values[i]`` for the i-th interval of
    ``thresholds`` (ascending), e.g. ``StepOrder((0.5,), (0.45, 0.05))``: 0.45 below 0.5 m/s,
    0.05 from 0.5 m/s on, as in figure 5 of the paper."""

    thresholds: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        th = tuple(float(t) for t in self.thresholds)
        vals = tuple(float(v) for v in self.values)
        if len(vals) != len(th) + 1:
            raise ValueError(
                f"StepOrder needs len(values) = len(thresholds) + 1, got "
                f"{len(vals)} values for {len(th)} thresholds"
            )
        if any(b <= a for a, b in zip(th, th[1:], strict=False)) or any(not math.isfinite(t) for t in th):
            raise ValueError(f"StepOrder thresholds must be finite and ascending, got {th}")
        if any(not (0.0 <= v <= 1.0) for v in vals):
            raise ValueError(f"StepOrder values must be orders in [0, 1], got {vals}")
        object.__setattr__(self, "thresholds", th)
        object.__setattr__(self, "values", vals)

    def __call__(self, impact_velocity: float = 0.0, cluster_size: int = 1) -> float:
        return self.values[int(np.searchsorted(self.thresholds, abs(impact_velocity), "right"))]


@dataclass(frozen=True)
class PowerLawOrder:
    """Order growing with the touching cluster at onset, ``alpha' = A * np^b`` capped at
    ``cap``, as in figure 7 of the paper (which finds b ~ 0.468)."""

    A: float
    b: float
    cap: float = 0.99

    def __post_init__(self) -> None:
        if not (0.0 <= float(self.A) <= 1.0):
            raise ValueError(f"PowerLawOrder.A must be in [0, 1], got {self.A!r}")
        if not math.isfinite(float(self.b)):
            raise ValueError(f"PowerLawOrder.b must be finite, got {self.b!r}")
        if not (0.0 <= float(self.cap) <= 1.0):
            raise ValueError(f"PowerLawOrder.cap must be in [0, 1], got {self.cap!r}")

    def __call__(self, impact_velocity: float = 0.0, cluster_size: int = 1) -> float:
        return float(min(self.cap, self.A * max(int(cluster_size), 1) ** self.b))


@dataclass(frozen=True)
class Scene:
    """Particles, plates, gravity and the contact laws of a multiparticle scene.

    ``particle_law`` acts between two particles, ``plate_law`` between a particle and a plate
    (required when there are plates; coefficients are per pair type because they come from
    the reduced mass of the pair, m/2 for two equal beads, m on a plate). ``release`` is the
    end-of-contact criterion: ``"overlap"`` (the overlap returns to 0) or ``"force"`` (the
    normal force returns to 0). ``order_scope`` says whether an order chosen at an onset stays
    with that contact or applies to its whole cluster (see the field).
    """

    particles: Sequence[Particle]
    particle_law: ContactLaw
    plates: Sequence[Plate] = ()
    plate_law: ContactLaw | None = None
    gravity: Sequence[float] | None = None
    release: str = "overlap"
    name: str = ""
    meta: dict = field(default_factory=dict, compare=False, hash=False)
    #: the run's settings from the scene file's ``[simulation]`` table (``t_end``, ``h``, ...;
    #: :class:`fode.scenes.settings.SimulationSettings`), used by :func:`fode.scenes.simulate`
    #: wherever an argument is not given; a dict is checked and converted
    settings: SimulationSettings = field(default_factory=SimulationSettings, compare=False, hash=False)
    #: ``"contact"``: a fractional contact keeps the order chosen at its onset; ``"cluster"``:
    #: the order chosen at a new onset applies to every active contact of the touching cluster,
    #: each keeping its own lower terminal and history (paper Fig. 5: the harder third impact
    #: lowers the order of the cohesive pair and breaks it)
    order_scope: str = "contact"

    def __post_init__(self) -> None:
        if isinstance(self.particles, Particle) or len(self.particles) == 0:
            raise ValueError("particles must be a non-empty list of Particle")
        parts = []
        first_dim: int | None = None  # the first particle sets the scene's dimension
        for i, p in enumerate(self.particles):
            if not isinstance(p, Particle):
                raise ValueError(f"particles[{i}] must be a Particle, got {type(p).__name__}")
            q = p.validated(f"particles[{i}]" + (f" ({p.name})" if p.name else ""), first_dim)
            first_dim = len(q.position)
            parts.append(q)
        dim = len(parts[0].position)  # (particles is non-empty, checked above)
        plates = []
        for i, pl in enumerate(self.plates):
            if not isinstance(pl, Plate):
                raise ValueError(f"plates[{i}] must be a Plate, got {type(pl).__name__}")
            plates.append(pl.validated(f"plates[{i}]" + (f" ({pl.name})" if pl.name else ""), dim))
        gravity = (0.0,) * dim if self.gravity is None else _vector("gravity", self.gravity, dim)
        if not isinstance(self.particle_law, ContactLaw):
            raise ValueError(f"particle_law must be a fode.contact law, got {self.particle_law!r}")
        if plates and not isinstance(self.plate_law, ContactLaw):
            raise ValueError(
                f"plate_law must be a fode.contact law when the scene has plates, got {self.plate_law!r}"
            )
        check_release(self.release)
        if self.order_scope not in ("contact", "cluster"):
            raise ValueError(f"order_scope must be 'contact' or 'cluster', got {self.order_scope!r}")
        object.__setattr__(self, "particles", tuple(parts))
        object.__setattr__(self, "plates", tuple(plates))
        object.__setattr__(self, "gravity", gravity)
        object.__setattr__(self, "settings", SimulationSettings.from_table(self.settings, "settings"))
        self._check_speeds()
        self._check_overlaps()

    # ----------------------------------------------------------------- arrays
    @property
    def dim(self) -> int:
        return len(self.particles[0].position)

    @property
    def n_particles(self) -> int:
        return len(self.particles)

    @property
    def positions(self) -> np.ndarray:
        return np.array([p.position for p in self.particles], dtype=float)

    @property
    def velocities(self) -> np.ndarray:
        return np.array([p.velocity for p in self.particles], dtype=float)

    @property
    def radii(self) -> np.ndarray:
        return np.array([p.radius for p in self.particles], dtype=float)

    @property
    def masses(self) -> np.ndarray:
        return np.array([p.mass for p in self.particles], dtype=float)

    @property
    def plate_points(self) -> np.ndarray:
        return np.array([p.point for p in self.plates], dtype=float).reshape(-1, self.dim)

    @property
    def plate_normals(self) -> np.ndarray:
        return np.array([p.normal for p in self.plates], dtype=float).reshape(-1, self.dim)

    def kinetic_energy(self) -> float:
        return float(0.5 * np.sum(self.masses * np.sum(self.velocities**2, axis=1)))

    def label(self, i: int, plate: bool = False) -> str:
        """Particle ``i``'s name (plate ``i``'s with ``plate``), else ``particles[i]`` /
        ``plates[i]``: the one naming of bodies, which names contacts too
        (:func:`fode.scenes.summary.contact_label`)."""
        body = self.plates[i] if plate else self.particles[i]
        return body.name or (f"plates[{i}]" if plate else f"particles[{i}]")

    def _check_speeds(self) -> None:
        """Initial speeds, and the speed of a fall across the scene under gravity, below the
        speed of light: the model is Newtonian (this also keeps every energy finite)."""
        v = self.velocities
        # the largest component first: squaring a component beyond 1e154 would overflow
        speed = np.max(np.abs(v), axis=1)
        if np.all(speed < SPEED_OF_LIGHT):
            speed = np.linalg.norm(v, axis=1)
        i = int(np.argmax(speed))
        if speed[i] >= SPEED_OF_LIGHT:
            name = self.particles[i].name
            raise ValueError(
                f"particles[{i}]{f' ({name})' if name else ''}.velocity "
                f"{list(self.particles[i].velocity)!r}: speed {speed[i]:.6g} m/s is not below the "
                f"speed of light ({SPEED_OF_LIGHT:.6g} m/s); fode's contact model is Newtonian"
            )
        grav = np.asarray(self.gravity, dtype=float)
        g = float(np.max(np.abs(grav)))
        if g > 0:
            points = np.vstack([self.positions, self.plate_points])
            size = float(np.linalg.norm(np.ptp(points, axis=0))) + 2.0 * float(np.max(self.radii))
            limit = (SPEED_OF_LIGHT - speed[i]) ** 2 / (2.0 * size)
            if g < limit:
                g = float(np.linalg.norm(grav))
            if g >= limit:
                fall = float(speed[i]) + math.sqrt(2.0 * min(g, 1e300) * size)
                raise ValueError(
                    f"gravity {list(grav)!r}: a body falling across the scene "
                    f"({size:.3g} m) would reach {fall:.3g} m/s, not below the speed of light "
                    f"({SPEED_OF_LIGHT:.6g} m/s); fode's contact model is Newtonian: |gravity| "
                    f"must be below {limit:.3g} m/s^2 for this scene"
                )

    def _check_overlaps(self) -> None:
        from fode.scenes.neighbours import particle_pairs, plate_pairs

        x, r = self.positions, self.radii
        i, j, gap = particle_pairs(x, r, margin=0.0)
        tol = TOUCH_TOL * (r[i] + r[j])
        bad = np.nonzero(gap < -tol)[0]
        if bad.size:
            a, b = int(i[bad[0]]), int(j[bad[0]])
            raise ValueError(
                f"{self.label(a)} and {self.label(b)} overlap at t = 0 by "
                f"{-gap[bad[0]]:.6g} m (gap {gap[bad[0]]:.6g} m); particles may "
                "touch (gap 0) but not overlap"
            )
        if self.plates:
            i, p, gap = plate_pairs(x, r, self.plate_points, self.plate_normals, margin=0.0)
            bad = np.nonzero(gap < -TOUCH_TOL * r[i])[0]
            if bad.size:
                a, q = int(i[bad[0]]), int(p[bad[0]])
                raise ValueError(
                    f"{self.label(a)} overlaps {self.label(q, plate=True)} at t = 0 by "
                    f"{-gap[bad[0]]:.6g} m; a particle may touch a plate but not "
                    "overlap it"
                )
