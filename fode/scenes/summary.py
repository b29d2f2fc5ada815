"""The one summary of a :class:`~fode.scenes.simulate.SceneResult`: what
``SceneResult.summary()`` returns, what ``fode run`` prints and what ``fode run --json`` writes.

Energies (J), from the arrays of the result:

* mechanical energy ``E_mech = E_kin + E_grav + E_el``: kinetic, gravity potential
  ``-sum_i m_i g . x_i`` (zero at the origin, so only its changes matter) and the elastic
  energy stored in the contacts active at that time;
* ``absorbed = W - E_el``: the work of the contact forces less the elastic energy they hold.
  It splits into ``dissipated`` (the contacts that have released, and the non-fractional ones
  still active: energy lost for good) and ``work_active_fractional``, the work of the
  fractional contacts (0 < alpha < 1) still active at the end: energy dissipated **plus**
  energy stored in the fractional memory, which the contact can give back (so this part, and
  ``absorbed``, can fall with time). A fractional law has no unique split of that work into
  stored and dissipated energy, so fode does not invent one;
* energy-balance residual ``E_mech(t) + absorbed(t) - E_mech(0)``, zero for the exact
  solution; its largest magnitude is reported absolute and relative to the largest kinetic
  energy or absorbed work of the run (the scale of the energy that moved), and above
  :data:`ENERGY_RESIDUAL_WARN` the summary warns (a step too coarse for the contacts);
* the kinetic-energy ratio ``E_kin(end) / E_kin(0)`` (paper Fig. 7's quantity), only where the
  initial kinetic energy is non-zero; otherwise it is ``None`` with the reason
  (:data:`NO_KINETIC_RATIO`).

Contacts are named by their bodies' names (``b1-floor``), the particle's or plate's ``name``
from the scene, else ``particles[i]`` / ``plates[j]``: :func:`contact_label` is the one naming
function. :func:`json_safe` turns any value into strict JSON (no Infinity or NaN: ``None``,
with the path listed under ``non_finite``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "scene_summary",
    "contact_rows",
    "body_label",
    "contact_label",
    "summary_warnings",
    "json_safe",
    "flat_summary",
    "ENERGY_RESIDUAL_WARN",
    "is_interrupted",
    "holds_memory",
    "NO_KINETIC_RATIO",
    "MEMORY_WORK_NOTE",
]

#: relative energy-balance residual above which a run is reported as inaccurate
ENERGY_RESIDUAL_WARN = 1e-2
#: a contact's dissipation below -NEGATIVE_DISSIPATION_TOL * (energy scale) is reported
NEGATIVE_DISSIPATION_TOL = 1e-6
#: why the kinetic-energy ratio is None for a scene that starts at rest
NO_KINETIC_RATIO = (
    "the initial kinetic energy is zero (every particle starts at rest), so "
    "E_kin(end) / E_kin(0) is undefined"
)
#: what the work of an active fractional contact holds
MEMORY_WORK_NOTE = (
    "dissipated + stored in the fractional memory; a fractional contact has no unique split "
    "of the two, and can give the stored part back"
)


def body_label(scene, index: int, plate: bool = False) -> str:
    """Name of particle ``index`` (or plate ``index``) from the scene, else its entry.

    Parameters
    ----------
    scene : Scene
        The scene.
    index : int
        Particle (or plate) index.
    plate : bool, optional
        Whether ``index`` is a plate's, default False.

    Returns
    -------
    str
        The body's ``name``, else ``"particles[i]"`` / ``"plates[j]"``.

    Examples
    --------
    >>> from fode.contact import LinearSpringDashpot
    >>> from fode.scenes.model import Particle, Plate, Scene
    >>> law = LinearSpringDashpot(5000.0, 0.4)
    >>> scene = Scene([Particle([0.011], [-0.2], 0.01, 0.0042, name="bead")], law,
    ...               plates=[Plate([0.0], [1.0])], plate_law=law)
    >>> from fode.scenes.summary import body_label
    >>> body_label(scene, 0), body_label(scene, 0, plate=True)
    ('bead', 'plates[0]')
    """
    return scene.label(index, plate)


def contact_label(scene, contact) -> str:
    """``"<body i>-<body j>"`` with the bodies' names (a plate for ``contact.plate``).

    Parameters
    ----------
    scene : Scene
        The scene.
    contact : object
        A contact record with ``i``, ``j`` and ``plate`` (as in ``SceneResult.contacts``).

    Returns
    -------
    str

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> from fode.contact import LinearSpringDashpot
    >>> from fode.scenes.model import Particle, Plate, Scene
    >>> law = LinearSpringDashpot(5000.0, 0.4)
    >>> scene = Scene([Particle([0.011], [-0.2], 0.01, 0.0042, name="bead")], law,
    ...               plates=[Plate([0.0], [1.0])], plate_law=law)
    >>> from fode.scenes.summary import contact_label
    >>> contact_label(scene, SimpleNamespace(i=0, j=0, plate=True))
    'bead-plates[0]'
    """
    return f"{body_label(scene, contact.i)}-{body_label(scene, contact.j, contact.plate)}"


def is_interrupted(res) -> bool:
    """True for a result cut short by Ctrl-C (the engine's partial result).

    Parameters
    ----------
    res : SceneResult
        Read through ``interrupted``, ``extra["interrupted"]`` or a ``message`` naming an
        interrupt, whichever it has.

    Returns
    -------
    bool

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> from fode.scenes.summary import is_interrupted
    >>> is_interrupted(SimpleNamespace(message="KeyboardInterrupt: run interrupted at t = 0.2"))
    True
    >>> is_interrupted(SimpleNamespace(message="done", extra={}))
    False
    """
    extra = getattr(res, "extra", None) or {}
    return bool(
        getattr(res, "interrupted", False)
        or extra.get("interrupted")
        or "interrupt" in str(getattr(res, "message", "")).lower()
    )


def _energy_scale(e: dict) -> float:
    return max(float(np.max(e["kinetic"])), float(np.max(np.abs(e["work"]))), 1e-300)


def holds_memory(contact) -> bool:
    """True for a fractional contact (0 < alpha < 1) still active: part of its work is stored
    in its memory, not separable from the dissipated part.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> from fode.scenes.summary import holds_memory
    >>> holds_memory(SimpleNamespace(t_off=None, order=0.3)), holds_memory(SimpleNamespace(t_off=0.1, order=0.3))
    (True, False)
    """
    return contact.t_off is None and contact.order is not None and 0.0 < contact.order < 1.0


def contact_rows(res) -> list[dict]:
    """One dict per contact (its ``as_dict()``), with the bodies' names added.

    Parameters
    ----------
    res : SceneResult
        A finished (or partial) run.

    Returns
    -------
    list of dict
        Each with ``pair`` (:func:`contact_label`), ``body_i`` and ``body_j`` besides the
        contact's own fields (``t_on``, ``t_off``, ``work``, ``elastic``, ...); ``absorbed``
        (``work - elastic``) and ``dissipated``: the same number, or ``None`` for a
        fractional contact still active (its work also holds what its memory stores), with
        the reason under ``dissipated_reason``.

    Examples
    --------
    >>> from fode.contact import LinearSpringDashpot
    >>> from fode.scenes.model import Particle, Plate, Scene
    >>> law = LinearSpringDashpot(5000.0, 0.4)
    >>> scene = Scene([Particle([0.011], [-0.2], 0.01, 0.0042, name="bead")], law,
    ...               plates=[Plate([0.0], [1.0])], plate_law=law)
    >>> from fode.scenes.simulate import simulate
    >>> from fode.scenes.summary import contact_rows
    >>> rows = contact_rows(simulate(scene, 0.01, h=2e-5))
    >>> [(r["pair"], r["body_i"], r["body_j"]) for r in rows]
    [('bead-plates[0]', 'bead', 'plates[0]')]
    """
    scene = res.scene
    rows = []
    for c in res.contacts:
        d = {"pair": contact_label(scene, c), "body_i": body_label(scene, c.i)}
        d["body_j"] = body_label(scene, c.j, c.plate)
        d.update(c.as_dict())
        d["absorbed"] = c.work - c.elastic
        memory = holds_memory(c)
        d["dissipated"] = None if memory else d["absorbed"]
        d["dissipated_reason"] = (
            f"active fractional contact: its work is {MEMORY_WORK_NOTE}" if memory else None
        )
        rows.append(d)
    return rows


def scene_summary(res) -> dict:
    r"""Energies, residual, ratio and run statistics of ``res`` (see the module docstring).

    Parameters
    ----------
    res : SceneResult
        A finished (or partial) run, with its ``energies``.

    Returns
    -------
    dict
        Run statistics (``status``, ``t_end``, ``h``, ``nsteps``, ``nrejected``, ``nfev``, ...), energies at
        the start and end (``kinetic_*``, ``gravity_*``, ``elastic_*``, ``mechanical_*``),
        ``dissipated``, the residual (``residual_end``, ``residual_max_abs``,
        ``residual_relative``, ``energy_scale``), ``kinetic_ratio`` (``None`` when the initial
        kinetic energy is zero, with the reason under ``kinetic_ratio_reason``), ``notes``
        and ``warnings`` (:func:`summary_warnings`).

    Examples
    --------
    A linear spring-dashpot bead on a plate, no gravity: the kinetic ratio is
    :math:`e^2` with :math:`e = \exp(-\gamma \pi / \omega)`, :math:`\gamma = c / (2m)`,
    :math:`\omega = \sqrt{k/m - \gamma^2}` (to the step's error, 400 steps per contact):

    >>> import math
    >>> from fode.contact import LinearSpringDashpot
    >>> from fode.scenes.model import Particle, Plate, Scene
    >>> law = LinearSpringDashpot(5000.0, 0.4)
    >>> scene = Scene([Particle([0.011], [-0.2], 0.01, 0.0042, name="bead")], law,
    ...               plates=[Plate([0.0], [1.0])], plate_law=law)
    >>> from fode.scenes.simulate import simulate
    >>> from fode.scenes.summary import scene_summary
    >>> s = scene_summary(simulate(scene, 0.01, h=7e-6))
    >>> gam = 0.4 / (2 * 0.0042)
    >>> e = math.exp(-gam * math.pi / math.sqrt(5000.0 / 0.0042 - gam ** 2))
    >>> round(s["kinetic_ratio"], 4), round(e ** 2, 4)
    (0.76, 0.76)
    >>> s["n_contacts"], s["warnings"], s["residual_relative"] < 1e-6
    (1, [], True)
    """
    scene = res.scene
    e = res.energies
    mech = np.asarray(e["kinetic"]) + np.asarray(e["gravity"]) + np.asarray(e["elastic"])
    absorbed = np.asarray(e["work"]) - np.asarray(e["elastic"])
    resid = mech + absorbed - mech[0]
    scale = _energy_scale(e)
    k0, k1 = float(e["kinetic"][0]), float(e["kinetic"][-1])
    held = [c for c in res.contacts if holds_memory(c)]
    in_memory = float(sum(c.work - c.elastic for c in held))
    gravity = float(np.linalg.norm(scene.gravity)) > 0
    out: dict[str, Any] = {
        "scene": scene.name,
        "status": int(res.status),
        "message": res.message,
        "interrupted": is_interrupted(res),
        "t_end": float(res.t[-1]),
        "h": float(res.h),
        "nsteps": int(res.nsteps),
        "nrejected": int(res.nrejected),
        "nfev": int(res.nfev),
        "contact_steps": int(res.contact_steps),
        "wall_time_s": float(res.wall_time),
        "n_particles": scene.n_particles,
        "n_plates": len(scene.plates),
        "n_contacts": len(res.contacts),
        "n_active_at_end": sum(c.t_off is None for c in res.contacts),
        "n_active_fractional_at_end": len(held),
        "kinetic_start": k0,
        "kinetic_end": k1,
        "gravity_start": float(e["gravity"][0]) + 0.0,  # + 0.0: no -0 without gravity
        "gravity_end": float(e["gravity"][-1]) + 0.0,
        "elastic_start": float(e["elastic"][0]),
        "elastic_end": float(e["elastic"][-1]),
        "mechanical_start": float(mech[0]) + 0.0,
        "mechanical_end": float(mech[-1]) + 0.0,
        "absorbed": float(absorbed[-1]),
        "dissipated": float(absorbed[-1]) - in_memory,
        "work_active_fractional": in_memory,
        "residual_end": float(resid[-1]),
        "residual_max_abs": float(np.max(np.abs(resid))),
        "residual_relative": float(np.max(np.abs(resid)) / scale),
        "energy_scale": scale,
        "residual_warn_threshold": ENERGY_RESIDUAL_WARN,
        "kinetic_ratio": k1 / k0 if k0 > 0 else None,
        "kinetic_ratio_reason": None if k0 > 0 else NO_KINETIC_RATIO,
    }
    notes = []
    if gravity:
        notes.append(
            "gravity does work: kinetic energy can grow (potential energy converted), "
            "so compare mechanical energies, not kinetic ones"
        )
    if held:
        names = [contact_label(scene, c) for c in held]
        notes.append(
            f"{len(held)} fractional contact(s) still active at the end "
            f"({', '.join(names[:4])}{', ...' if len(names) > 4 else ''}): their work "
            f"{in_memory:.3g} J is {MEMORY_WORK_NOTE}"
        )
    out["notes"] = notes
    out["warnings"] = summary_warnings(res, out)
    return out


def summary_warnings(res, summary: dict | None = None) -> list[str]:
    """The result's own warnings plus an energy residual above :data:`ENERGY_RESIDUAL_WARN`
    and negative dissipation (per contact and in total), each with what to change.

    Parameters
    ----------
    res : SceneResult
        The run (its ``warnings``, ``energies``, ``contacts``, ``h`` and ``scene``).
    summary : dict, optional
        Its :func:`scene_summary`, if already computed (the residual is then read from it).

    Returns
    -------
    list of str

    Examples
    --------
    A record whose energy balance is off by 0.05 J, the largest kinetic energy (the scale)
    being 1.05 J: 0.05 / 1.05 = 0.048 of the scale:

    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> from fode.scenes.summary import summary_warnings
    >>> zero = np.zeros(2)
    >>> res = SimpleNamespace(warnings=[], contacts=[], h=1e-4, scene=None,
    ...                       energies={"kinetic": np.array([1.0, 1.05]), "gravity": zero,
    ...                                 "elastic": zero, "dissipated": zero, "work": zero})
    >>> print(summary_warnings(res)[0])
    energy-balance residual 0.048 of the energy scale exceeds 0.01: the step h = 0.0001 s is too coarse for the contacts; decrease --h (or raise steps_per_contact)
    """
    s = summary
    e = res.energies
    scale = _energy_scale(e)
    out = list(res.warnings)
    if s is None:
        mech = e["kinetic"] + e["gravity"] + e["elastic"]
        rel = float(np.max(np.abs(mech + e["work"] - e["elastic"] - mech[0])) / scale)
        total_diss = float(e["work"][-1] - e["elastic"][-1])
    else:
        rel, total_diss = s["residual_relative"], s["absorbed"]
    if rel > ENERGY_RESIDUAL_WARN:
        out.append(
            f"energy-balance residual {rel:.2g} of the energy scale exceeds "
            f"{ENERGY_RESIDUAL_WARN:g}: the step h = {res.h:.3g} s is too coarse for the "
            "contacts; decrease --h (or raise steps_per_contact)"
        )
    tol = NEGATIVE_DISSIPATION_TOL * scale
    for c in res.contacts:
        if c.dissipated < -tol:
            out.append(
                f"contact {contact_label(res.scene, c)} absorbed {c.dissipated:.3g} J < 0 "
                "(a contact cannot create energy): the step is too coarse for it; "
                "decrease --h"
            )
    if total_diss < -tol:
        out.append(
            f"total work of the contact forces less their elastic energy {total_diss:.3g} J < 0 "
            "(the contacts cannot create energy): decrease --h"
        )
    return out


def flat_summary(summary: dict) -> dict:
    """The scalar entries of a summary, for a table row (``notes``/``warnings`` counted).

    Parameters
    ----------
    summary : dict
        A :func:`scene_summary`.

    Returns
    -------
    dict
        Its entries that are not lists or dicts, plus ``n_warnings``.

    Examples
    --------
    >>> from fode.scenes.summary import flat_summary
    >>> flat_summary({"scene": "drop", "dissipated": 0.5, "notes": ["x"], "warnings": ["a", "b"]})
    {'scene': 'drop', 'dissipated': 0.5, 'n_warnings': 2}
    """
    row = {k: v for k, v in summary.items() if not isinstance(v, (list, dict))}
    row["n_warnings"] = len(summary.get("warnings", []))
    return row


def json_safe(value: Any, _path: str = "", _bad: list | None = None) -> Any:
    """``value`` with numpy scalars/arrays as Python objects and every non-finite float as
    ``None``; a top-level dict gets ``non_finite``: the paths of those values (strict JSON).

    Parameters
    ----------
    value : object
        Nested dicts, lists, tuples, numpy arrays and scalars.

    Returns
    -------
    object
        The same structure with lists for arrays and tuples, Python scalars, ``str`` keys.

    Examples
    --------
    >>> import json
    >>> import numpy as np
    >>> from fode.scenes.summary import json_safe
    >>> out = json_safe({"t": np.float64(1.5), "e": [1.0, float("inf")], "y": np.array([np.nan])})
    >>> json.dumps(out)
    '{"t": 1.5, "e": [1.0, null], "y": [null], "non_finite": ["e[1] (inf) was not finite", "y[0] (nan) was not finite"]}'
    """
    top = _bad is None
    bad: list = [] if top else _bad
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        if not math.isfinite(value):
            bad.append(f"{_path or '.'} ({value})")
            return None
        return value
    if isinstance(value, dict):
        out = {str(k): json_safe(v, f"{_path}.{k}" if _path else str(k), bad) for k, v in value.items()}
        if top and bad:
            out["non_finite"] = [f"{p} was not finite" for p in bad]
        return out
    if isinstance(value, (list, tuple)):
        return [json_safe(v, f"{_path}[{i}]", bad) for i, v in enumerate(value)]
    return value
