"""Random packings as scenes: beads in a box with a floor and walls, 2-D or 3-D, seeded.

:func:`packing` builds a :class:`~fode.scenes.model.Scene` of ``n`` beads between the plates of
an open box: a floor at height 0 (the last axis is vertical, gravity points down it) and two
walls per horizontal axis at 0 and ``width``. Two ways to place the beads:

* ``method="lattice"``: the beads fill a square (2-D) or cubic (3-D) lattice of cells of side
  ``spacing * 2 r_max``, layer by layer from the floor up, each moved from its cell's centre by
  a random offset of at most ``jitter`` times the room it has in the cell (``cell/2 - r_i`` per
  axis): every bead stays inside its own cell, so no two beads and no bead and plate overlap;
* ``method="poured"``: random sequential addition in the box up to the height at which the
  beads fill ``volume_fraction`` of it (each bead drawn uniformly where it overlaps nothing
  placed before, up to ``MAX_TRIES`` draws): a loose cloud that falls and settles.

Polydisperse radii are uniform in ``radius (1 +- polydispersity)``; a bead's mass is
``density 4/3 pi r^3`` (beads are spheres, also when they move in a plane). Without ``law``
the contacts are linear spring-dashpots of restitution ``restitution`` and contact time
``contact_time`` for the mean bead (reduced mass m/2 between beads, m on a plate).
:func:`fode.scenes.toml_write.write_scene` writes the scene as a file that ``fode run`` reads.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from fode.contact.laws import ContactLaw, LinearSpringDashpot
from fode.scenes.model import Particle, Plate, Scene

__all__ = ["packing", "PACKING_METHODS", "MAX_TRIES"]

PACKING_METHODS = ("lattice", "poured")
#: random draws per bead before a poured packing gives up (lower ``volume_fraction`` then)
MAX_TRIES = 2000
#: poured packings: the largest volume fraction accepted (random sequential addition of
#: equal spheres jams near 0.38 in 3-D; beyond ~0.3 the draws get slow)
MAX_POURED_FRACTION = 0.3
_AXES = "xyz"


def _int_in(name: str, value: object, lo: int, hi: int) -> int:
    if not isinstance(value, numbers.Integral) or isinstance(value, bool) or not (lo <= int(value) <= hi):
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return int(value)


def _real_in(name: str, value: object, lo: float, hi: float, *, lo_open: bool, hi_open: bool) -> float:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    v = float(value) if isinstance(value, numbers.Real) and ok else math.nan
    ok = ok and math.isfinite(v)
    ok = ok and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        raise ValueError(f"{name} must be a real number in {interval}, got {value!r}")
    return v


def _lattice(
    n: int, dim: int, radii: np.ndarray, cell: float, per_row: int, jitter: float, rng
) -> np.ndarray:
    """Cell centres layer by layer from the floor, each bead jittered within its own cell."""
    k = np.arange(n)
    per_layer = per_row ** (dim - 1)
    idx = [(k % per_layer) // per_row**a % per_row for a in range(dim - 1)] + [k // per_layer]
    centres = (np.stack(idx, axis=1) + 0.5) * cell
    room = cell / 2.0 - radii  # the bead's centre may move this far along each axis
    return centres + jitter * room[:, None] * rng.uniform(-1.0, 1.0, (n, dim))


def _poured(dim: int, radii: np.ndarray, width: float, height: float, rng) -> np.ndarray:
    """Random sequential addition (largest beads first) in ``[0, width]^(dim-1) x [0, height]``;
    the beads placed are binned in cells of the largest diameter, so a draw is checked against
    the beads of its own and the neighbouring cells only."""
    n = radii.size
    x = np.empty((n, dim))
    size = np.array([width] * (dim - 1) + [height])
    cell = 2.0 * float(np.max(radii))
    bins: dict[tuple[int, ...], list[int]] = {}
    shifts = np.stack(np.meshgrid(*[[-1, 0, 1]] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    for placed, i in enumerate(np.argsort(-radii, kind="stable")):
        r = radii[i]
        for _ in range(MAX_TRIES):
            trial = rng.uniform(r, size - r)
            home = np.floor(trial / cell).astype(int)
            near = [j for s in shifts for j in bins.get(tuple(home + s), ())]
            if near:
                d2 = np.sum((x[near] - trial) ** 2, axis=1)
                if np.any(d2 <= ((r + radii[near]) * (1.0 + 1e-6)) ** 2):
                    continue
            x[i] = trial
            bins.setdefault(tuple(home), []).append(int(i))
            break
        else:
            raise ValueError(
                f"poured packing: bead {placed + 1} of {n} found no free place in {MAX_TRIES} random "
                "draws; lower volume_fraction (or widen the box)"
            )
    return x


def packing(
    n: int,
    *,
    dim: int = 3,
    method: str = "lattice",
    radius: float = 1e-3,
    polydispersity: float = 0.0,
    density: float = 2500.0,
    width: float | None = None,
    spacing: float = 1.1,
    jitter: float = 0.5,
    volume_fraction: float = 0.15,
    speed: float = 0.0,
    gravity: float = 9.81,
    law: ContactLaw | None = None,
    plate_law: ContactLaw | None = None,
    restitution: float = 0.9,
    contact_time: float = 1e-3,
    seed: int = 0,
    name: str = "",
) -> Scene:
    """A seeded random packing of ``n`` beads in a box with a floor and walls (module doc).

    ``dim``: 2 or 3 (the last axis vertical). ``width``: the box's inner width along each
    horizontal axis (default: room for about ``n^(1/dim)`` lattice cells, a roughly square or
    cubic packing). ``spacing``: lattice cell side over the largest diameter (> 1).
    ``speed``: initial speed of every bead, in a random direction (0: at rest). ``gravity``:
    its magnitude [m/s^2], pointing down the last axis. Returns a :class:`Scene` whose
    ``meta`` records the arguments."""
    n = _int_in("n", n, 1, 1_000_000)
    dim = _int_in("dim", dim, 2, 3)
    if method not in PACKING_METHODS:
        raise ValueError(f"method must be one of {PACKING_METHODS}, got {method!r}")
    radius = _real_in("radius", radius, 0.0, math.inf, lo_open=True, hi_open=True)
    poly = _real_in("polydispersity", polydispersity, 0.0, 1.0, lo_open=False, hi_open=True)
    density = _real_in("density", density, 0.0, math.inf, lo_open=True, hi_open=True)
    spacing = _real_in("spacing", spacing, 1.0, math.inf, lo_open=True, hi_open=True)
    jitter = _real_in("jitter", jitter, 0.0, 1.0, lo_open=False, hi_open=True)
    phi = _real_in("volume_fraction", volume_fraction, 0.0, MAX_POURED_FRACTION, lo_open=True, hi_open=False)
    speed = _real_in("speed", speed, 0.0, 1e6, lo_open=False, hi_open=False)
    g = _real_in("gravity", gravity, 0.0, 1e6, lo_open=False, hi_open=False)
    seed = _int_in("seed", seed, 0, 2**63 - 1)
    rng = np.random.default_rng(seed)

    radii = radius * (1.0 + poly * rng.uniform(-1.0, 1.0, n))
    r_max = radius * (1.0 + poly)
    cell = spacing * 2.0 * r_max
    if width is None:
        width = math.ceil(n ** (1.0 / dim)) * cell
    width = _real_in("width", width, 2.0 * r_max, math.inf, lo_open=False, hi_open=True)
    if method == "lattice":
        per_row = int(math.floor(width / cell + 1e-9))  # (a width of exactly k cells holds k)
        if per_row < 1:
            raise ValueError(f"width = {width:g} m holds no lattice cell of side {cell:g} m; widen it")
        x = _lattice(n, dim, radii, cell, per_row, jitter, rng)
        # centre the lattice's rows between the walls
        x[:, : dim - 1] += (width - per_row * cell) / 2.0
    else:
        ball = (4.0 / 3.0) * math.pi if dim == 3 else math.pi
        height = float(np.sum(ball * radii**dim)) / (phi * width ** (dim - 1))
        height = max(height, 2.0 * r_max * (1.0 + 1e-6))
        x = _poured(dim, radii, width, height, rng)
    v = rng.normal(size=(n, dim))
    v = v * (speed / np.linalg.norm(v, axis=1, keepdims=True)) + 0.0  # (no -0.0 in files)
    masses = density * (4.0 / 3.0) * math.pi * radii**3

    m = density * (4.0 / 3.0) * math.pi * radius**3  # the mean bead's mass sets the default laws
    if law is None:
        law = LinearSpringDashpot.from_restitution(restitution, contact_time, m / 2.0)
    if plate_law is None:
        plate_law = LinearSpringDashpot.from_restitution(restitution, contact_time, m)
    beads = [
        Particle(tuple(x[i]), tuple(v[i]), float(radii[i]), float(masses[i]), f"bead{i + 1}")
        for i in range(n)
    ]
    up = np.eye(dim)
    plates = [Plate((0.0,) * dim, tuple(up[dim - 1]), "floor")]
    for a in range(dim - 1):
        plates.append(Plate((0.0,) * dim, tuple(up[a]), f"wall {_AXES[a]}-"))
        plates.append(Plate(tuple(width * up[a]), tuple(-up[a] + 0.0), f"wall {_AXES[a]}+"))
    grav = tuple(-g * up[dim - 1] + 0.0)
    meta = {
        "packing": method,
        "n": n,
        "dim": dim,
        "radius": radius,
        "polydispersity": poly,
        "density": density,
        "width": width,
        "seed": seed,
    }
    label = name or f"{method} packing of {n} beads ({dim}-D, seed {seed})"
    return Scene(beads, law, plates=plates, plate_law=plate_law, gravity=grav, name=label, meta=meta)
