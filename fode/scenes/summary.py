"""A summary of a :class:`~fode.scenes.simulate.SceneResult` that means something for any scene.

Energies (J), from the arrays of the result:

* mechanical energy ``E_mech = E_kin + E_grav + E_el``: kinetic, gravity potential
  ``-sum_i m_i g . x_i`` (zero at the origin, so only its changes matter) and the elastic
  energy stored in the contacts active at that time;
* dissipated work ``D = W - E_el``: the work absorbed by the contacts that is not stored;
* energy-balance residual ``E_mech(t) + D(t) - E_mech(0)``, zero for the exact solution; its
  largest magnitude is reported absolute and relative to the largest kinetic energy or
  absorbed work of the run (the scale of the energy that moved), and above
  :data:`ENERGY_RESIDUAL_WARN` the summary warns (a step too coarse for the contacts);
* the kinetic-energy ratio ``E_kin(end) / E_kin(0)`` (paper Fig. 7's quantity), only where the
  initial kinetic energy is non-zero; otherwise it is ``None`` with the reason.

A fractional contact with ``0 < alpha < 1`` has no unique split of its absorbed work into
stored and dissipated energy: its stored energy counts as 0, so for contacts of that kind
still active at the end, ``D`` includes energy they still hold (said in ``notes``).

Contacts are named by their bodies' names (``b1-floor``), the particle's or plate's ``name``
from the scene, else ``particles[i]`` / ``plates[j]``. :func:`json_safe` turns any value
into strict JSON (no Infinity or NaN: ``None``, with the path listed under ``non_finite``).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["scene_summary", "contact_rows", "body_label", "contact_label", "summary_warnings",
           "json_safe", "flat_summary", "ENERGY_RESIDUAL_WARN", "is_interrupted"]

#: relative energy-balance residual above which a run is reported as inaccurate
ENERGY_RESIDUAL_WARN = 1e-2
#: a contact's dissipation below -NEGATIVE_DISSIPATION_TOL * (energy scale) is reported
NEGATIVE_DISSIPATION_TOL = 1e-6


def body_label(scene, index: int, plate: bool = False) -> str:
    """Name of particle ``index`` (or plate ``index``) from the scene, else its entry."""
    if plate:
        name = scene.plates[index].name
        return name or f"plates[{index}]"
    return scene.label(index)


def contact_label(scene, contact) -> str:
    """``"<body i>-<body j>"`` with the bodies' names (a plate for ``contact.plate``)."""
    return f"{body_label(scene, contact.i)}-{body_label(scene, contact.j, contact.plate)}"


def is_interrupted(res) -> bool:
    """True for a result cut short by Ctrl-C (the engine's partial result)."""
    extra = getattr(res, "extra", None) or {}
    return bool(getattr(res, "interrupted", False) or extra.get("interrupted")
                or "interrupt" in str(getattr(res, "message", "")).lower())


def _energy_scale(e: dict) -> float:
    return max(float(np.max(e["kinetic"])), float(np.max(np.abs(e["work"]))), 1e-300)


def contact_rows(res) -> list[dict]:
    """One dict per contact, with the bodies' names (``pair``, ``body_i``, ``body_j``)."""
    scene = res.scene
    rows = []
    for c in res.contacts:
        d = c.as_dict()
        d["pair"] = contact_label(scene, c)
        d["body_i"] = body_label(scene, c.i)
        d["body_j"] = body_label(scene, c.j, c.plate)
        rows.append(d)
    return rows


def scene_summary(res) -> dict:
    """Energies, residual, ratio and run statistics of ``res`` (see the module doc).

    Every value is finite or ``None``; a ``None`` has its reason under ``<key>_reason``."""
    scene = res.scene
    e = res.energies
    mech = np.asarray(e["kinetic"]) + np.asarray(e["gravity"]) + np.asarray(e["elastic"])
    diss = np.asarray(e["dissipated"])
    resid = mech + diss - mech[0]
    scale = _energy_scale(e)
    k0, k1 = float(e["kinetic"][0]), float(e["kinetic"][-1])
    out: dict[str, Any] = {
        "scene": scene.name, "status": int(res.status), "message": res.message,
        "interrupted": is_interrupted(res),
        "t_end": float(res.t[-1]), "h": float(res.h), "n_steps": int(res.n_steps),
        "nfev": int(res.nfev), "wall_time_s": float(res.wall_time),
        "n_particles": scene.n_particles, "n_plates": len(scene.plates),
        "n_contacts": len(res.contacts),
        "n_active_at_end": sum(c.t_off is None for c in res.contacts),
        "kinetic_start": k0, "kinetic_end": k1,
        "gravity_start": float(e["gravity"][0]), "gravity_end": float(e["gravity"][-1]),
        "elastic_start": float(e["elastic"][0]), "elastic_end": float(e["elastic"][-1]),
        "mechanical_start": float(mech[0]), "mechanical_end": float(mech[-1]),
        "dissipated": float(diss[-1]),
        "residual_end": float(resid[-1]),
        "residual_max_abs": float(np.max(np.abs(resid))),
        "residual_relative": float(np.max(np.abs(resid)) / scale),
        "energy_scale": scale,
        "residual_warn_threshold": ENERGY_RESIDUAL_WARN,
    }
    if k0 > 0:
        out["kinetic_ratio"] = k1 / k0
        out["kinetic_ratio_reason"] = None
    else:
        out["kinetic_ratio"] = None
        out["kinetic_ratio_reason"] = ("the initial kinetic energy is zero (every particle starts "
                                       "at rest), so E_kin(end) / E_kin(0) is undefined")
    notes = []
    if float(np.linalg.norm(scene.gravity)) > 0:
        notes.append("gravity does work: kinetic energy can grow (potential energy converted), "
                     "so compare mechanical energies, not kinetic ones")
    held = [contact_label(scene, c) for c in res.contacts
            if c.t_off is None and c.order is not None and 0.0 < c.order < 1.0]
    if held:
        notes.append(f"{len(held)} fractional contact(s) still active at the end "
                     f"({', '.join(held[:4])}{', ...' if len(held) > 4 else ''}): their stored "
                     "energy is not separable from the dissipated one and counts as dissipated")
    out["notes"] = notes
    out["warnings"] = summary_warnings(res, out)
    return out


def summary_warnings(res, summary: dict | None = None) -> list[str]:
    """The result's own warnings plus an energy residual above :data:`ENERGY_RESIDUAL_WARN`
    and negative dissipation (per contact and in total), each with what to change."""
    s = summary
    e = res.energies
    scale = _energy_scale(e)
    out = list(res.warnings)
    if s is None:
        mech = e["kinetic"] + e["gravity"] + e["elastic"]
        rel = float(np.max(np.abs(mech + e["dissipated"] - mech[0])) / scale)
        total_diss = float(e["dissipated"][-1])
    else:
        rel, total_diss = s["residual_relative"], s["dissipated"]
    if rel > ENERGY_RESIDUAL_WARN:
        out.append(f"energy-balance residual {rel:.2g} of the energy scale exceeds "
                   f"{ENERGY_RESIDUAL_WARN:g}: the step h = {res.h:.3g} s is too coarse for the "
                   "contacts; decrease --h (or raise steps_per_contact)")
    tol = NEGATIVE_DISSIPATION_TOL * scale
    for c in res.contacts:
        if c.dissipated < -tol:
            out.append(f"contact {contact_label(res.scene, c)} dissipated {c.dissipated:.3g} J < 0 "
                       "(a contact cannot create energy): the step is too coarse for it; "
                       "decrease --h")
    if total_diss < -tol:
        out.append(f"total dissipated work {total_diss:.3g} J < 0: decrease --h")
    return out


def flat_summary(summary: dict) -> dict:
    """The scalar entries of a summary, for a table row (``notes``/``warnings`` counted)."""
    row = {k: v for k, v in summary.items() if not isinstance(v, (list, dict))}
    row["n_warnings"] = len(summary.get("warnings", []))
    return row


def json_safe(value: Any, _path: str = "", _bad: list | None = None) -> Any:
    """``value`` with numpy scalars/arrays as Python objects and every non-finite float as
    ``None``; a top-level dict gets ``non_finite``: the paths of those values (strict JSON)."""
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
        out = {str(k): json_safe(v, f"{_path}.{k}" if _path else str(k), bad)
               for k, v in value.items()}
        if top and bad:
            out["non_finite"] = [f"{p} was not finite" for p in bad]
        return out
    if isinstance(value, (list, tuple)):
        return [json_safe(v, f"{_path}[{i}]", bad) for i, v in enumerate(value)]
    return value
