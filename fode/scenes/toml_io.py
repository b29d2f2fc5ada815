"""Read a :class:`~fode.scenes.model.Scene` from a TOML file (``fode run scene.toml``).

Layout (SI units; every key is checked, unknown keys are errors naming the entry)::

    name = "two beads on a plate"
    gravity = [-9.81]              # optional, default zero; one entry per dimension
    release = "overlap"            # or "force"
    order_scope = "contact"        # or "cluster": a new onset's order applies to its cluster

    [simulation]                   # optional defaults for `fode run`
    t_end = 0.2
    h = 2e-5                       # optional, default t_c / 50
    stop_when_separated = false

    [laws.particle]                # particle-particle contacts
    type = "fractional"            # linear | kuwabara-kono | walton-braun | fractional
    k = 5000.0
    c = 0.4
    alpha = 0.3                    # or a table, see below

    [laws.plate]                   # particle-plate contacts (needed when there are plates)
    type = "linear"
    e = 0.949                      # instead of k, c: restitution, contact time and the
    contact_time = 1e-4            # (reduced) mass of the pair (m/2 for two equal beads,
    mass = 1.414e-5                # m on a plate); Kuwabara-Kono also needs `velocity`

    [[particles]]
    position = [0.04]
    velocity = [-0.2]
    radius = 0.01
    mass = 0.0042
    name = "bottom"                # optional

    [[plates]]
    point = [0.0]
    normal = [1.0]

    [[columns]]                    # optional, 1-D: n touching/spaced equal particles upwards
    n = 10
    radius = 1.5e-3
    mass = 1.414e-5
    velocity = -0.5
    bottom = 0.0                   # gap between the plate (at 0) and the lowest particle
    gap = 0.0                      # gap between neighbours

A variable order: ``alpha = {by = "impact_velocity", thresholds = [0.5], values = [0.45, 0.05]}``
(:class:`~fode.scenes.model.StepOrder`) or ``alpha = {by = "cluster_size", A = 0.026, b = 0.468}``
(:class:`~fode.scenes.model.PowerLawOrder`). TOML is read with :mod:`tomllib` (Python 3.11+) or
``tomli`` (3.10).
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from fode.contact.laws import (LAW_NAMES, ContactLaw, Fractional, KuwabaraKono,
                               LinearSpringDashpot, WaltonBraun)
from fode.scenes.model import Particle, Plate, PowerLawOrder, Scene, StepOrder

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["read_scene", "scene_from_dict", "load_scene_file", "law_from_table"]

_TOP = {"name", "gravity", "release", "order_scope", "simulation", "laws", "particles", "plates",
        "columns"}
_SIM = {"t_end", "h", "stop_when_separated", "steps_per_contact", "record_every", "method"}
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
                return PowerLawOrder(_number(f"{where}.A", spec.get("A")),
                                     _number(f"{where}.b", spec.get("b")),
                                     _number(f"{where}.cap", spec.get("cap", 0.99)))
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
                return LinearSpringDashpot.from_restitution(p["e"], p["contact_time"], p["mass"],
                                                            release=release)
            if kind == "kuwabara-kono":
                from fode.contact.calibration import calibrate_kuwabara_kono

                return calibrate_kuwabara_kono(p["e"], p["contact_time"], p["mass"],
                                               p["velocity"], release=release)
            if kind == "walton-braun":
                return WaltonBraun.from_restitution(p["e"], p["contact_time"], p["mass"],
                                                    release=release)
            if "alpha" not in table:
                raise ValueError(f"{where}.alpha is required for a fractional law")
            lin = LinearSpringDashpot.from_restitution(p["e"], p["contact_time"], p["mass"],
                                                       release=release)
            return Fractional(lin.k, lin.c, _order(f"{where}.alpha", table["alpha"]))
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith(where) else f"{where}: {msg}") from None
    raise ValueError(f"{where}: a {kind!r} law needs either {sorted(direct)} or "
                     f"{sorted(calib)}, got {sorted(given)}")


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
    for i, p in enumerate(raw):
        where = f"{source}: particles[{i}]"
        p = _entry(where, p, _PARTICLE, {"position", "velocity", "radius", "mass"})
        particles.append(Particle(p["position"], p["velocity"], p["radius"], p["mass"],
                                  str(p.get("name", ""))))
    for c_i, col in enumerate(data.get("columns", [])):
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
            particles.append(Particle([base + k * (2 * r + gap)], [col["velocity"]], r,
                                      col["mass"], f"{col.get('name', 'column')}{k}"))
    if not particles:
        raise ValueError(f"{source}: the scene has no particles ([[particles]] or [[columns]])")
    plates = []
    for i, pl in enumerate(data.get("plates", [])):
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
        scene = Scene(particles, particle_law, plates=plates, plate_law=plate_law,
                      gravity=data.get("gravity"), release=release,
                      order_scope=data.get("order_scope", "contact"),
                      name=str(data.get("name", source)))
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
