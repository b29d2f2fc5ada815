"""Simulation settings of a scene: the ``[simulation]`` table of a scene file, checked once.

A :class:`SimulationSettings` holds what a scene file says about its run (``t_end``, ``h``,
``steps_per_contact``, ``record_every``, ``method``, ``rtol``, ``atol``,
``stop_when_separated``, ``events``; ``None`` where the file says nothing). :func:`fode.scenes.read_scene`
puts it on the scene (``scene.settings``) and :func:`fode.scenes.simulate` uses it wherever an
argument is not given, so ``simulate(read_scene(f))`` and ``fode run f`` take the same steps.

Every key is checked when the file is read, with its type (a boolean or a string is never a
number) and its range: :data:`SETTING_RULES` says what each key allows. Precedence
(:meth:`SimulationSettings.resolve`): an explicit argument wins over the file; an explicit
``h`` (fixed steps) drops the file's ``rtol``/``atol``, an explicit ``rtol``/``atol`` (error
control) drops the file's ``h``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import Any

from fode.solvers.stepper import STEPPER_METHODS as METHODS
from fode.solvers.tolerances import RTOL_MAX, RTOL_MIN, validate_rtol, validate_tolerances

__all__ = [
    "SimulationSettings",
    "SETTING_RULES",
    "DEFAULTS",
    "MAX_STEPS_PER_CONTACT",
    "check_setting",
    "EVENT_MODES",
]

#: the largest ``steps_per_contact`` accepted (a million steps per binary contact time)
MAX_STEPS_PER_CONTACT = 1_000_000

#: the value a setting takes when neither an argument nor the scene file gives it
DEFAULTS: dict[str, Any] = {
    "steps_per_contact": 50,
    "record_every": 1,
    "method": "pece",
    "stop_when_separated": False,
    "events": "auto",
}

#: how contact events are located (:func:`fode.scenes.simulate`): ``"global"`` cuts and
#: re-takes the whole system's step at each onset and release, ``"local"`` corrects the pair
#: that has the event only (:mod:`fode.scenes.local_events`), ``"auto"`` picks local for
#: fixed-step scenes of more than ``LOCAL_EVENTS_FROM`` particles that it can run
EVENT_MODES = ("auto", "global", "local")

#: key -> what it allows (the text of the error message)
SETTING_RULES: dict[str, str] = {
    "t_end": "a number (int or float), finite and > 0 [s]",
    "h": "a number (int or float), finite and > 0 [s]",
    "steps_per_contact": f"an integer in [1, {MAX_STEPS_PER_CONTACT}]",
    "record_every": "an integer >= 1",
    "method": "one of " + ", ".join(repr(m) for m in METHODS) + " (the scene stepper's schemes)",
    "rtol": f"0 or a number in [{RTOL_MIN:g}, {RTOL_MAX:g}) (fode.solvers.tolerances)",
    "atol": "a finite number >= 0 (fode.solvers.tolerances)",
    "stop_when_separated": "a boolean (true or false)",
    "events": "one of 'auto', 'global', 'local' (how contact events are located)",
}


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and type(value).__name__ != "bool_"


def _is_int(value: Any) -> bool:
    return (
        isinstance(value, numbers.Integral)
        and not isinstance(value, bool)
        and type(value).__name__ != "bool_"
    )


def _describe(value: Any) -> str:
    kind = {bool: "a boolean", str: "a string", list: "an array", dict: "a table"}.get(type(value))
    return f"{value!r} ({kind or type(value).__name__})"


def check_setting(key: str, value: Any, where: str = "[simulation]") -> Any:
    """``value`` of setting ``key`` if it is allowed (:data:`SETTING_RULES`), else a
    ValueError naming ``where``, the key and what it allows."""
    if key not in SETTING_RULES:
        raise ValueError(f"{where}: unknown key {key!r}; allowed: {sorted(SETTING_RULES)}")
    ok = False
    if key in ("t_end", "h"):
        ok = _is_real(value) and math.isfinite(float(value)) and float(value) > 0
        value = float(value) if ok else value
    elif key in ("rtol", "atol"):  # the one tolerance rule set of fode.solvers.tolerances
        try:
            if key == "rtol":
                value = validate_rtol(value)
            else:
                value = float(validate_tolerances(1e-3, value, 1, per_component=False)[1][0])
            ok = True
        except ValueError:
            ok = False
    elif key == "steps_per_contact":
        ok = _is_int(value) and 1 <= int(value) <= MAX_STEPS_PER_CONTACT
        value = int(value) if ok else value
    elif key == "record_every":
        ok = _is_int(value) and int(value) >= 1
        value = int(value) if ok else value
    elif key == "method":
        ok = isinstance(value, str) and value in METHODS
    elif key == "events":
        ok = isinstance(value, str) and value in EVENT_MODES
    elif key == "stop_when_separated":
        ok = isinstance(value, bool) or type(value).__name__ == "bool_"
        value = bool(value) if ok else value
    if not ok:
        raise ValueError(f"{where} {key} must be {SETTING_RULES[key]}, got {_describe(value)}")
    return value


@dataclass(frozen=True, repr=False)
class SimulationSettings:
    """The ``[simulation]`` settings of a scene (``None``: not set; see the module doc)."""

    t_end: float | None = None
    h: float | None = None
    steps_per_contact: int | None = None
    record_every: int | None = None
    method: str | None = None
    rtol: float | None = None
    atol: float | None = None
    stop_when_separated: bool | None = None
    events: str | None = None

    @classmethod
    def from_table(cls, table: Any, where: str = "[simulation]") -> SimulationSettings:
        """Checked settings from a ``[simulation]`` table (a dict); errors name ``where``."""
        if isinstance(table, SimulationSettings):
            return table
        if not isinstance(table, dict):
            raise ValueError(f"{where} must be a table, got {_describe(table)}")
        values = {key: check_setting(key, value, where) for key, value in table.items()}
        if values.get("atol") is not None and values.get("rtol") is None:
            raise ValueError(f"{where} atol needs rtol (error control)")
        if values.get("rtol") is not None:  # the pair, by the rules of fode.solvers.tolerances
            rtol, atol = values["rtol"], values.get("atol")
            try:
                validate_tolerances(rtol, rtol if atol is None else atol, 1, per_component=False)
            except ValueError as exc:
                raise ValueError(f"{where} {exc}") from None
        if values.get("h") is not None and values.get("rtol") is not None:
            raise ValueError(f"{where} sets both h (fixed steps) and rtol (error control): keep one")
        return cls(**values)

    def __repr__(self) -> str:
        return "SimulationSettings(" + ", ".join(f"{k}={v!r}" for k, v in self.as_dict().items()) + ")"

    def as_dict(self) -> dict[str, Any]:
        """The keys that are set (as in the file)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}

    def resolve(self, where: str = "simulate", **given: Any) -> dict[str, Any]:
        """Every setting for a run: ``given`` (the arguments that are not None, checked),
        else the scene's, else :data:`DEFAULTS`; ``t_end`` is required from one of them."""
        given = {k: check_setting(k, v, f"{where}:") for k, v in given.items() if v is not None}
        own = self.as_dict()
        if "h" in given:
            own.pop("rtol", None)
            own.pop("atol", None)
        if "rtol" in given or "atol" in given:
            own.pop("h", None)
        out = {**DEFAULTS, **own, **given}
        if "t_end" not in out:
            raise ValueError(f"{where}: no end time: give t_end, or set [simulation] t_end in the scene file")
        if out.get("atol") is not None and out.get("rtol") is None:
            raise ValueError(f"{where}: atol needs rtol (error control)")
        for key in ("h", "rtol", "atol"):
            out.setdefault(key, None)
        return out
