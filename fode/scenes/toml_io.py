"""Read a :class:`~fode.scenes.model.Scene` from a TOML file (``fode run scene.toml``).

The scope of the model: spheres (discs in 2-D, segments in 1-D) with normal, central contact
forces only (no friction, no tangential force, no rotation); plates are fixed half-spaces.
Particles knocked sideways on a floor slide forever unless walls (more plates) stop them.

Every key of a scene file (SI units; unknown keys are errors naming the entry; vectors have
one entry per dimension, 1, 2 or 3, the same for every vector of the scene)::

    name = "two beads on a plate"  # optional; shown in the output (default: the file name)
    gravity = [-9.81]              # optional, default zero; acceleration vector [m/s^2]
    release = "overlap"            # optional: a contact ends when its overlap returns to 0
                                   # ("overlap", the default) or its force does ("force")
    order_scope = "contact"        # optional: "contact" (a fractional contact keeps the order
                                   # chosen at its onset) or "cluster" (a new onset's order
                                   # applies to every active contact of its touching cluster)

    [simulation]                   # optional defaults for `fode run` (flags override them)
    t_end = 0.2                    # end time [s] (--t-end)
    h = 2e-5                       # step [s] (--h); default t_c / steps_per_contact for the
                                   # shortest binary contact of the scene
    steps_per_contact = 50         # steps per binary contact time when h is not given
    rtol = 1e-5                    # error control instead of fixed steps (--rtol; not with h);
    atol = 1e-9                    # atol (--atol) defaults to rtol times radius/speed scales
    record_every = 1               # keep every k-th step in the output (and every step with
                                   # an event, and the last): decimates the trajectories
    method = "pece"                # fode.CaputoStepper method: "pece" (default), "pi-rect",
                                   # "pi-trap", "flmm-trap", "flmm-bdf2"
    stop_when_separated = false    # stop once no contact can ever happen again (no gravity,
                                   # every pair moving apart)

    [laws.particle]                # required: particle-particle contacts
    type = "fractional"            # linear | kuwabara-kono | walton-braun | fractional
    k = 5000.0                     # stiffness [N/m] (kuwabara-kono: N/m^1.5)
    c = 0.4                        # damping [kg/s] (linear, kuwabara-kono, fractional)
    alpha = 0.3                    # fractional only: order in [0, 1], or a table (below)
    # walton-braun: k and k_unload [N/m] (loading and unloading stiffness) instead of k, c

    [laws.plate]                   # particle-plate contacts (required when there are plates)
    type = "linear"
    e = 0.949                      # instead of k, c (or k, k_unload): the restitution e,
    contact_time = 1e-4            # the contact time [s] and the (reduced) mass [kg] of
    mass = 1.414e-5                # the pair (m/2 for two equal beads, m on a plate);
                                   # kuwabara-kono also needs velocity [m/s] (calibration)

    [[particles]]                  # one table per particle
    position = [0.04]              # centre [m]
    velocity = [-0.2]              # [m/s]
    radius = 0.01                  # [m]
    mass = 0.0042                  # [kg]
    name = "bottom"                # optional: names the particle in every output

    [[plates]]                     # fixed plates (walls): free space on the normal's side
    point = [0.0]                  # a point of the plate's surface [m]
    normal = [1.0]                 # pointing into the free space (normalised on reading)
    name = "floor"                 # optional: names the plate in every output

    [[columns]]                    # optional, 1-D scenes only: n touching/spaced equal
    n = 10                         # particles stacked upwards from the plate at 0
    radius = 1.5e-3                # [m]
    mass = 1.414e-5                # [kg]
    velocity = -0.5                # one number [m/s], the same for the whole column
    bottom = 0.0                   # gap between the plate (at 0) and the lowest particle [m]
    gap = 0.0                      # gap between neighbours [m]
    name = "column"                # optional: particles are named column0, column1, ...

A variable order: ``alpha = {by = "impact_velocity", thresholds = [0.5], values = [0.45, 0.05]}``
(:class:`~fode.scenes.model.StepOrder`: values[i] on the i-th interval of the impact speed)
or ``alpha = {by = "cluster_size", A = 0.026, b = 0.468, cap = 0.99}``
(:class:`~fode.scenes.model.PowerLawOrder`: ``min(cap, A np^b)`` with np the size of the
touching cluster at the onset). TOML is read with :mod:`tomllib` (Python 3.11+) or ``tomli``
(3.10). ``fode run --keys`` prints this text; ``fode run --list`` lists the shipped scenes.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from fode.contact.laws import (
    LAW_NAMES,
    ContactLaw,
    Fractional,
    KuwabaraKono,
    LinearSpringDashpot,
    WaltonBraun,
)
from fode.scenes.model import Particle, Plate, PowerLawOrder, Scene, StepOrder

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["read_scene", "scene_from_dict", "load_scene_file", "law_from_table"]

_TOP = {"name", "gravity", "release", "order_scope", "simulation", "laws", "particles", "plates", "columns"}
_SIM = {"t_end", "h", "stop_when_separated", "steps_per_contact", "record_every", "method", "rtol", "atol"}
_PARTICLE = {"position", "velocity", "radius", "mass", "name"}
_PLATE = {"point", "normal", "name"}
_COLUMN = {"n", "radius", "mass", "velocity", "bottom", "gap", "name"}
_LAW_KEYS = {
    "linear": ({"k", "c"}, {"e", "contact_time", "mass"}),
    "kuwabara-kono": ({"k", "c"}, {"e", "contact_time", "mass", "velocity"}),
    "walton-braun": ({"k", "k_unload"}, {"e", "contact_time", "mass"}),
    "fractional": ({"k", "c"}, {"e", "contact_time", "mass"}),
}


def _unknown(where: str, table: dict, allowed: set) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise ValueError(f"{where}: unknown key(s) {extra}; allowed: {sorted(allowed)}")


def _entry(where: str, value: Any, allowed: set, required: set) -> dict:
    """One [[array]] entry: a table with only ``allowed`` keys and every ``required`` one."""
    table = _table(where, value)
    _unknown(where, table, allowed)
    missing = sorted(required - set(table))
    if missing:
        raise ValueError(f"{where}: missing key(s) {missing}")
    return table


def _table(where: str, value: Any) -> dict:
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a table, got {type(value).__name__}: {value!r}")
    return value


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} must be a number, got {value!r}")
    return float(value)


def _length(value: Any) -> int | None:
    """Number of components of a TOML vector (None: not a list)."""
    return len(value) if isinstance(value, list) else None


def _scene_dim(source: str, data: dict, particles: list, plates: list) -> tuple[int | None, str]:
    """The scene's dimension by majority over every vector of the file (positions,
    velocities, plate points and normals, gravity), and what set it; None when there is none."""
    from collections import Counter

    votes: Counter = Counter()
    for p in particles:
        for key in ("position", "velocity"):
            n = _length(p.get(key)) if isinstance(p, dict) else None
            if n:
                votes[n] += 1
    for pl in plates:
        for key in ("point", "normal"):
            n = _length(pl.get(key)) if isinstance(pl, dict) else None
            if n:
                votes[n] += 1
    n = _length(data.get("gravity"))
    if n:
        votes[n] += 1
    if not votes:
        return None, ""
    dim, count = max(votes.items(), key=lambda kv: (kv[1], -kv[0]))
    return dim, f"{count} of the file's {sum(votes.values())} vectors have {dim} component(s)"


def _check_particle_dims(where: str, p: dict, dim: int | None, why: str) -> None:
    """Position and velocity of one particle: as many components as each other and the scene."""
    npos, nvel = _length(p["position"]), _length(p["velocity"])
    if npos is None or nvel is None:
        return  # the Scene's validation names a non-list value
    if dim is not None and npos != dim:
        raise ValueError(
            f"{where}.position must have {dim} component(s) (the scene is "
            f"{dim}-D: {why}), got {npos}: {p['position']!r}"
        )
    if nvel != npos:
        raise ValueError(
            f"{where}.velocity must have {npos} component(s) (as its position), got {nvel}: {p['velocity']!r}"
        )


def _order(where: str, spec: Any):
    if isinstance(spec, dict):
        by = spec.get("by")
        if by == "impact_velocity":
            _unknown(where, spec, {"by", "thresholds", "values"})
            try:
                return StepOrder(tuple(spec.get("thresholds", ())), tuple(spec.get("values", ())))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{where}: {exc}") from None
        if by == "cluster_size":
            _unknown(where, spec, {"by", "A", "b", "cap"})
            try:
                return PowerLawOrder(
                    _number(f"{where}.A", spec.get("A")),
                    _number(f"{where}.b", spec.get("b")),
                    _number(f"{where}.cap", spec.get("cap", 0.99)),
                )
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
        raise ValueError(f"{where}.by must be 'impact_velocity' or 'cluster_size', got {by!r}")
    return _number(where, spec)


def law_from_table(where: str, table: dict, release: str = "overlap") -> ContactLaw:
    """A contact law from a TOML table (``type`` plus its parameters; see the module doc)."""
    table = _table(where, table)
    kind = table.get("type")
    if kind not in LAW_NAMES:
        raise ValueError(f"{where}.type must be one of {list(LAW_NAMES)}, got {kind!r}")
    direct, calib = _LAW_KEYS[kind]
    allowed = {"type"} | direct | calib | ({"alpha"} if kind == "fractional" else set())
    _unknown(where, table, allowed)
    given = set(table) - {"type", "alpha"}
    try:
        if given == direct:
            p = {key: _number(f"{where}.{key}", table[key]) for key in direct}
            if kind == "linear":
                return LinearSpringDashpot(p["k"], p["c"])
            if kind == "kuwabara-kono":
                return KuwabaraKono(p["k"], p["c"])
            if kind == "walton-braun":
                return WaltonBraun(p["k"], p["k_unload"])
            if "alpha" not in table:
                raise ValueError(f"{where}.alpha is required for a fractional law")
            return Fractional(p["k"], p["c"], _order(f"{where}.alpha", table["alpha"]))
        if given == calib:
            p = {key: _number(f"{where}.{key}", table[key]) for key in calib}
            if kind == "linear":
                return LinearSpringDashpot.from_restitution(
                    p["e"], p["contact_time"], p["mass"], release=release
                )
            if kind == "kuwabara-kono":
                from fode.contact.calibration import calibrate_kuwabara_kono

                return calibrate_kuwabara_kono(
                    p["e"], p["contact_time"], p["mass"], p["velocity"], release=release
                )
            if kind == "walton-braun":
                return WaltonBraun.from_restitution(p["e"], p["contact_time"], p["mass"], release=release)
            if "alpha" not in table:
                raise ValueError(f"{where}.alpha is required for a fractional law")
            lin = LinearSpringDashpot.from_restitution(p["e"], p["contact_time"], p["mass"], release=release)
            return Fractional(lin.k, lin.c, _order(f"{where}.alpha", table["alpha"]))
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith(where) else f"{where}: {msg}") from None
    raise ValueError(
        f"{where}: a {kind!r} law needs either {sorted(direct)} or {sorted(calib)}, got {sorted(given)}"
    )


def scene_from_dict(data: dict, source: str = "scene") -> tuple[Scene, dict]:
    """Build a Scene from parsed TOML data; returns ``(scene, simulation_options)``."""
    data = _table(source, data)
    _unknown(source, data, _TOP)
    release = data.get("release", "overlap")
    if release not in ("overlap", "force"):
        raise ValueError(f"{source}: release must be 'overlap' or 'force', got {release!r}")
    sim = _table(f"{source}: [simulation]", data.get("simulation", {}))
    _unknown(f"{source}: [simulation]", sim, _SIM)
    laws = _table(f"{source}: [laws]", data.get("laws", {}))
    _unknown(f"{source}: [laws]", laws, {"particle", "plate"})
    particles: list[Particle] = []
    raw = data.get("particles", [])
    if not isinstance(raw, list):
        raise ValueError(f"{source}: particles must be an array of tables ([[particles]])")
    raw_plates = data.get("plates", [])
    if not isinstance(raw_plates, list):
        raise ValueError(f"{source}: plates must be an array of tables ([[plates]])")
    columns = data.get("columns", [])
    if not isinstance(columns, list):
        raise ValueError(f"{source}: columns must be an array of tables ([[columns]])")
    dim, why = _scene_dim(source, data, raw, raw_plates)
    if columns and dim is not None and dim != 1:
        raise ValueError(
            f"{source}: columns[0]: [[columns]] builds a 1-D column (positions "
            f"along one axis), but this scene is {dim}-D ({why}); in 2-D and 3-D "
            "give each particle as a [[particles]] table"
        )
    for i, p in enumerate(raw):
        where = f"{source}: particles[{i}]"
        p = _entry(where, p, _PARTICLE, {"position", "velocity", "radius", "mass"})
        if p.get("name"):
            where += f" ({p['name']})"
        _check_particle_dims(where, p, dim, why)
        particles.append(
            Particle(p["position"], p["velocity"], p["radius"], p["mass"], str(p.get("name", "")))
        )
    for c_i, col in enumerate(columns):
        where = f"{source}: columns[{c_i}]"
        col = _entry(where, col, _COLUMN, {"n", "radius", "mass", "velocity"})
        n = col["n"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"{where}.n must be an integer >= 1, got {n!r}")
        r = _number(f"{where}.radius", col["radius"])
        gap = _number(f"{where}.gap", col.get("gap", 0.0))
        bottom = _number(f"{where}.bottom", col.get("bottom", 0.0))
        if gap < 0 or bottom < 0:
            raise ValueError(f"{where}: gap and bottom must be >= 0, got {gap}, {bottom}")
        top = max((p.position[0] + p.radius for p in particles), default=0.0) if particles else 0.0
        base = top + bottom + r
        for k in range(n):
            particles.append(
                Particle(
                    [base + k * (2 * r + gap)],
                    [col["velocity"]],
                    r,
                    col["mass"],
                    f"{col.get('name', 'column')}{k}",
                )
            )
    if not particles:
        raise ValueError(f"{source}: the scene has no particles ([[particles]] or [[columns]])")
    plates = []
    for i, pl in enumerate(raw_plates):
        where = f"{source}: plates[{i}]"
        pl = _entry(where, pl, _PLATE, {"point", "normal"})
        plates.append(Plate(pl["point"], pl["normal"], str(pl.get("name", ""))))
    if "particle" not in laws:
        raise ValueError(f"{source}: [laws.particle] is required (the particle-particle law)")
    particle_law = law_from_table(f"{source}: laws.particle", laws["particle"], release)
    plate_law = None
    if "plate" in laws:
        plate_law = law_from_table(f"{source}: laws.plate", laws["plate"], release)
    elif plates:
        raise ValueError(f"{source}: [laws.plate] is required when the scene has plates")
    try:
        scene = Scene(
            particles,
            particle_law,
            plates=plates,
            plate_law=plate_law,
            gravity=data.get("gravity"),
            release=release,
            order_scope=data.get("order_scope", "contact"),
            name=str(data.get("name", source)),
        )
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    return scene, dict(sim)


def load_scene_file(path: str | Path) -> tuple[Scene, dict]:
    """Read ``path`` and return ``(scene, simulation_options)``."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read scene file {path}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: invalid TOML: {exc}") from None
    return scene_from_dict(data, source=str(path))


def read_scene(path: str | Path) -> Scene:
    """Read a Scene from a TOML file (see the module doc for the layout)."""
    return load_scene_file(path)[0]
