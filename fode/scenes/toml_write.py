"""Write a :class:`~fode.scenes.model.Scene` as a scene file that ``fode run`` reads.

:func:`scene_to_toml` gives the text (the keys of :mod:`fode.scenes.toml_io`: name, gravity,
release, order scope, the ``[simulation]`` settings, both laws by their parameters, one
``[[particles]]`` and one ``[[plates]]`` table per body); numbers are written with ``repr``, so
that :func:`fode.scenes.read_scene` gives back the same scene to the last bit.
:func:`write_scene` writes it atomically. A law whose order rule is not a
:class:`~fode.scenes.model.StepOrder` or :class:`~fode.scenes.model.PowerLawOrder` (an
arbitrary callable) has no file form: a ValueError names it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from fode.contact.laws import ContactLaw, Fractional, KuwabaraKono, LinearSpringDashpot, WaltonBraun
from fode.scenes.model import PowerLawOrder, Scene, StepOrder

__all__ = ["scene_to_toml", "write_scene"]


def _num(value: float) -> str:
    return repr(float(value))


def _vec(values) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


def _str(value: str) -> str:
    return json.dumps(value)  # a TOML basic string is a JSON string


def _order(where: str, alpha) -> str:
    if isinstance(alpha, StepOrder):
        return f'{{by = "impact_velocity", thresholds = {_vec(alpha.thresholds)}, values = {_vec(alpha.values)}}}'
    if isinstance(alpha, PowerLawOrder):
        return f'{{by = "cluster_size", A = {_num(alpha.A)}, b = {_num(alpha.b)}, cap = {_num(alpha.cap)}}}'
    if callable(alpha):
        raise ValueError(
            f"{where}.alpha is a callable ({alpha!r}) with no scene-file form; only StepOrder and "
            "PowerLawOrder rules (or a number) can be written"
        )
    return _num(alpha)


def _law(where: str, law: ContactLaw) -> list[str]:
    if isinstance(law, LinearSpringDashpot):
        return ['type = "linear"', f"k = {_num(law.k)}", f"c = {_num(law.c)}"]
    if isinstance(law, KuwabaraKono):
        return ['type = "kuwabara-kono"', f"k = {_num(law.k)}", f"c = {_num(law.c)}"]
    if isinstance(law, WaltonBraun):
        return ['type = "walton-braun"', f"k = {_num(law.k)}", f"k_unload = {_num(law.k_unload)}"]
    if isinstance(law, Fractional):
        return [
            'type = "fractional"',
            f"k = {_num(law.k)}",
            f"c = {_num(law.c)}",
            f"alpha = {_order(where, law.alpha)}",
        ]
    raise ValueError(f"{where}: a {type(law).__name__} law has no scene-file form")


def scene_to_toml(scene: Scene) -> str:
    """The scene file's text (see the module doc)."""
    lines = []
    if scene.name:
        lines.append(f"name = {_str(scene.name)}")
    lines += [
        f"gravity = {_vec(scene.gravity)}",
        f"release = {_str(scene.release)}",
        f"order_scope = {_str(scene.order_scope)}",
    ]
    settings = scene.settings.as_dict()
    if settings:
        lines += ["", "[simulation]"]
        for key, value in settings.items():
            if isinstance(value, bool):
                text = "true" if value else "false"
            elif isinstance(value, str):
                text = _str(value)
            elif isinstance(value, int):
                text = str(value)
            else:
                text = _num(value)
            lines.append(f"{key} = {text}")
    lines += ["", "[laws.particle]", *_law("laws.particle", scene.particle_law)]
    if scene.plate_law is not None:
        lines += ["", "[laws.plate]", *_law("laws.plate", scene.plate_law)]
    for p in scene.particles:
        lines += [
            "",
            "[[particles]]",
            f"position = {_vec(p.position)}",
            f"velocity = {_vec(p.velocity)}",
            f"radius = {_num(p.radius)}",
            f"mass = {_num(p.mass)}",
        ]
        if p.name:
            lines.append(f"name = {_str(p.name)}")
    for pl in scene.plates:
        lines += ["", "[[plates]]", f"point = {_vec(pl.point)}", f"normal = {_vec(pl.normal)}"]
        if pl.name:
            lines.append(f"name = {_str(pl.name)}")
    return "\n".join(lines) + "\n"


def write_scene(scene: Scene, path: str | os.PathLike) -> Path:
    """Write ``scene`` to ``path`` as a scene file (atomically); returns the path."""
    from fode.outputs import write_text

    return write_text(Path(path), scene_to_toml(scene))
