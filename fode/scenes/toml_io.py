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

    [simulation]                   # optional settings of the run, for `fode run` and for
                                   # simulate(read_scene(file)) alike (flags and simulate's
                                   # arguments override them); checked when the file is read
    t_end = 0.2                    # end time [s] (--t-end)
    h = 2e-5                       # step [s] (--h); default t_c / steps_per_contact for the
                                   # shortest binary contact of the scene
    steps_per_contact = 50         # steps per binary contact time when h is not given
                                   # (an integer in [1, <MAX_STEPS_PER_CONTACT>])
    rtol = 1e-5                    # error control instead of fixed steps (--rtol; not with h);
    atol = 1e-9                    # atol (--atol) defaults to rtol times radius/speed scales
    record_every = 1               # keep every k-th step in the output (and the last):
                                   # decimates the trajectories (events: contacts table)
    method = "pece"                # fode.CaputoStepper scheme, one of: <METHODS>
    stop_when_separated = false    # true or false: stop once no contact can ever happen again
                                   # (no gravity, every pair moving apart)
    events = "auto"                # "global": cut and re-take the whole step at each onset
                                   # and release; "local": correct only the pair that has it
                                   # (fixed steps, pece); "auto": local beyond 64 particles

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
touching cluster at the onset).

Types are strict: a number is an int or a float (``true`` or ``"0.01"`` is never a number), a
name is a string, ``stop_when_separated`` a boolean. A file may start with a UTF-8 byte-order
mark. Bounds: at most <MAX_PARTICLES> particles ([[particles]] plus every [[columns]] ``n``),
<MAX_PLATES> plates, arrays and inline tables nested <MAX_NESTING> deep, <MAX_FILE_BYTES> bytes. Before a run starts its work is
estimated (:mod:`fode.scenes.work_estimate`: steps from ``h`` and ``t_end``, bodies,
contacts); a run beyond the limit is refused with the estimate unless allowed (``fode run
--yes``, ``simulate(..., max_work=None)``). TOML is read with :mod:`tomllib` (Python 3.11+) or ``tomli``
(3.10). ``fode run --keys`` prints this text; ``fode run --list`` lists the shipped scenes.
"""

from __future__ import annotations

import math
import re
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
from fode.scenes.settings import MAX_STEPS_PER_CONTACT, SETTING_RULES, SimulationSettings
from fode.solvers.stepper import STEPPER_METHODS as METHODS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib


__all__ = ["read_scene", "scene_from_dict", "load_scene_file", "law_from_table"]

_TOP = {"name", "gravity", "release", "order_scope", "simulation", "laws", "particles", "plates", "columns"}
_SIM = set(SETTING_RULES)

#: bounds of a scene file: bytes, particles ([[particles]] plus every [[columns]] n), plates,
#: and how deep arrays and inline tables may nest
MAX_FILE_BYTES = 16 * 2**20
MAX_PARTICLES = 10_000
MAX_PLATES = 1_000
MAX_NESTING = 8

for _key, _value in {
    "<METHODS>": ", ".join(f'"{m}"' for m in METHODS),
    "<MAX_PARTICLES>": MAX_PARTICLES,
    "<MAX_PLATES>": MAX_PLATES,
    "<MAX_NESTING>": MAX_NESTING,
    "<MAX_FILE_BYTES>": MAX_FILE_BYTES,
    "<MAX_STEPS_PER_CONTACT>": MAX_STEPS_PER_CONTACT,
}.items():  # the limits and methods are stated once, in the code; --keys prints them
    __doc__ = (__doc__ or "").replace(_key, str(_value))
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


def _describe(value: Any) -> str:
    kind = {bool: "a boolean", str: "a string", list: "an array", dict: "a table"}.get(type(value))
    return f"{value!r} ({kind or type(value).__name__})"


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} must be a number (int or float), got {_describe(value)}")
    return float(value)


def _name(where: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{where} must be a string, got {_describe(value)}")
    return value


def _numbers(where: str, value: Any) -> tuple[float, ...]:
    """A TOML array of numbers (never booleans or strings)."""
    if not isinstance(value, list):
        raise ValueError(f"{where} must be an array of numbers, got {_describe(value)}")
    return tuple(_number(f"{where}[{i}]", v) for i, v in enumerate(value))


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
                return StepOrder(
                    _numbers(f"{where}.thresholds", spec.get("thresholds", [])),
                    _numbers(f"{where}.values", spec.get("values", [])),
                )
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


def _real_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < float("inf")


#: a calibration mass may differ from the scene's pair masses by at most this factor
CALIBRATION_MASS_FACTOR = 1e3


def _check_calibration_mass(where: str, table: Any, lo: float, hi: float) -> None:
    """A law calibrated from (e, contact_time, mass) must be calibrated with a mass near the
    reduced masses of the pairs it acts on (within :data:`CALIBRATION_MASS_FACTOR`)."""
    if not isinstance(table, dict) or not _real_number(table.get("mass")):
        return
    m = float(table["mass"])
    if not lo / CALIBRATION_MASS_FACTOR <= m <= hi * CALIBRATION_MASS_FACTOR:
        raise ValueError(
            f"{where}.mass = {m:g} kg is not near the (reduced) masses of the pairs the law acts "
            f"on ({lo:.4g} to {hi:.4g} kg: m/2 for two equal beads, m on a plate); it must be "
            f"within a factor {CALIBRATION_MASS_FACTOR:g} of them"
        )


def _count_particles(source: str, raw: list, columns: list) -> int:
    """The number of particles the file asks for, bounded by :data:`MAX_PARTICLES` (checked
    before any particle is built)."""
    total = len(raw)
    for c_i, col in enumerate(columns):
        if isinstance(col, dict) and "n" in col:
            n = col["n"]
            if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_PARTICLES:
                raise ValueError(
                    f"{source}: columns[{c_i}].n must be an integer in [1, {MAX_PARTICLES}], "
                    f"got {_describe(n)}"
                )
            total += n
    if total > MAX_PARTICLES:
        raise ValueError(
            f"{source}: the scene has {total} particles ([[particles]] and [[columns]] n); "
            f"at most {MAX_PARTICLES} are allowed"
        )
    return total


def scene_from_dict(data: dict, source: str = "scene") -> tuple[Scene, dict]:
    """Build a Scene from parsed TOML data; returns ``(scene, simulation_options)``.

    The scene carries its checked ``[simulation]`` settings (``scene.settings``);
    ``simulation_options`` is the same as a dict of the keys the file sets."""
    data = _table(source, data)
    _unknown(source, data, _TOP)
    release = data.get("release", "overlap")
    if release not in ("overlap", "force"):
        raise ValueError(f"{source}: release must be 'overlap' or 'force', got {_describe(release)}")
    order_scope = data.get("order_scope", "contact")
    if order_scope not in ("contact", "cluster"):
        raise ValueError(
            f"{source}: order_scope must be 'contact' or 'cluster', got {_describe(order_scope)}"
        )
    name = _name(f"{source}: name", data.get("name", source))
    settings = SimulationSettings.from_table(data.get("simulation", {}), f"{source}: [simulation]")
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
    if len(raw_plates) > MAX_PLATES:
        raise ValueError(
            f"{source}: the scene has {len(raw_plates)} plates; at most {MAX_PLATES} are allowed"
        )
    _count_particles(source, raw, columns)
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
        label = _name(f"{where}.name", p.get("name", ""))
        if label:
            where += f" ({label})"
        _check_particle_dims(where, p, dim, why)
        particles.append(
            Particle(
                p["position"],
                p["velocity"],
                _number(f"{where}.radius", p["radius"]),
                _number(f"{where}.mass", p["mass"]),
                label,
            )
        )
    for c_i, col in enumerate(columns):
        where = f"{source}: columns[{c_i}]"
        col = _entry(where, col, _COLUMN, {"n", "radius", "mass", "velocity"})
        n = col["n"]  # (checked by _count_particles)
        r = _number(f"{where}.radius", col["radius"])
        mass = _number(f"{where}.mass", col["mass"])
        velocity = _number(f"{where}.velocity", col["velocity"])
        gap = _number(f"{where}.gap", col.get("gap", 0.0))
        bottom = _number(f"{where}.bottom", col.get("bottom", 0.0))
        label = _name(f"{where}.name", col.get("name", "column"))
        if not (0 < r < math.inf):
            raise ValueError(f"{where}.radius must be finite and > 0 [m], got {r!r}")
        if not (0 <= gap < math.inf and 0 <= bottom < math.inf):
            raise ValueError(f"{where}: gap and bottom must be finite and >= 0 [m], got {gap}, {bottom}")
        top = max((p.position[0] + p.radius for p in particles), default=0.0) if particles else 0.0
        base = top + bottom + r
        for k in range(n):
            particles.append(Particle([base + k * (2 * r + gap)], [velocity], r, mass, f"{label}{k}"))
    if not particles:
        raise ValueError(f"{source}: the scene has no particles ([[particles]] or [[columns]])")
    plates = []
    for i, pl in enumerate(raw_plates):
        where = f"{source}: plates[{i}]"
        pl = _entry(where, pl, _PLATE, {"point", "normal"})
        plates.append(Plate(pl["point"], pl["normal"], _name(f"{where}.name", pl.get("name", ""))))
    if "particle" not in laws:
        raise ValueError(f"{source}: [laws.particle] is required (the particle-particle law)")
    masses = [p.mass for p in particles if _real_number(p.mass)]
    if masses:  # the calibration mass is the pair's: m/2 for two equal beads, m on a plate
        _check_calibration_mass(
            f"{source}: laws.particle", laws["particle"], min(masses) / 2, max(masses) / 2
        )
        _check_calibration_mass(f"{source}: laws.plate", laws.get("plate"), min(masses), max(masses))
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
            order_scope=order_scope,
            name=name,
            meta={"source": source},
            settings=settings,
        )
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    return scene, settings.as_dict()


def _check_nesting(text: str, source: str) -> None:
    """Arrays and inline tables nested at most :data:`MAX_NESTING` deep (``tomllib`` would
    otherwise exhaust Python's recursion limit on a deeply nested value, naming no line)."""
    depth = 0
    for m in _TOKENS.finditer(text):
        tok = m.group()
        if tok in "[{":
            depth += 1
            if depth > MAX_NESTING:
                raise ValueError(
                    f"{source}: line {text.count(chr(10), 0, m.start()) + 1}: arrays and inline "
                    f"tables nested more than {MAX_NESTING} deep (a scene file needs at most 3)"
                )
        elif tok in "]}":
            depth = max(depth - 1, 0)


#: strings and comments (skipped whole) and the brackets of arrays and inline tables
_TOKENS = re.compile(
    r'"""(?:[^\\]|\\.)*?"""|\'\'\'.*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*|[\[\]{}]',
    re.DOTALL,
)


def load_scene_file(path: str | Path) -> tuple[Scene, dict]:
    """Read ``path`` and return ``(scene, simulation_options)``: the scene (with its
    ``[simulation]`` settings on ``scene.settings``) and those settings as a dict of the keys
    the file sets. A UTF-8 byte-order mark is accepted; files larger than
    :data:`MAX_FILE_BYTES` and values nested deeper than :data:`MAX_NESTING` are refused."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ValueError(f"{path}: the scene file has {size} bytes; at most {MAX_FILE_BYTES} are allowed")
        text = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"cannot read scene file {path}: {exc.strerror}") from None
    try:
        decoded = text.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: invalid TOML: not UTF-8 text ({exc})") from None
    _check_nesting(decoded, str(path))
    try:
        data = tomllib.loads(decoded)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise ValueError(f"{path}: invalid TOML: values nested too deep") from None
    return scene_from_dict(data, source=str(path))


def read_scene(path: str | Path) -> Scene:
    """Read a Scene from a TOML file (see the module doc for the layout).

    The file's ``[simulation]`` table comes with it as ``scene.settings``, so
    ``simulate(read_scene(path))`` runs to the file's ``t_end`` with its ``h``,
    ``steps_per_contact``, ... (arguments of :func:`~fode.scenes.simulate` override them), as
    ``fode run path`` does."""
    return load_scene_file(path)[0]
