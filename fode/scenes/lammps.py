"""Export a scene as a LAMMPS input, the cross-check against a DEM engine (``fode export lammps``).

:func:`export_lammps` writes two files: ``NAME.data`` (the atoms: ``atom_style sphere``,
diameter, density chosen so that LAMMPS's ``4/3 pi r^3 rho`` is the bead's mass, position,
velocity) and ``NAME.in`` (the input: ``units si``, ``pair_style granular`` with the
``hooke`` normal model and ``damping velocity``, i.e. ``F = k z + c zdot`` with fode's own
``k`` and ``c``, no tangential force, not clipped; one ``fix wall/gran`` with the same model
per plate, ``fix nve/sphere`` (velocity Verlet), ``fix gravity``, the same ``h`` and the number
of steps that reaches ``t_end``). Run it in the folder that holds both::

    lmp -in NAME.in        # (pip install 'lammps[mpi]': LD_LIBRARY_PATH=<venv>/lib)

Its thermo output has the translational kinetic energy (``c_ke_trans``), the quantity of
Fig. 7's energy ratio, and the centre of mass along the scene's last axis (``v_com``: the
height of a packing or a column). 1-D and 2-D scenes are embedded in 3-D (the unused coordinates are 0,
with fixed boundaries there; the forces never leave the scene's line or plane).

What LAMMPS can represent: the linear spring-dashpot law (``laws.particle`` and
``laws.plate``), the overlap release criterion (LAMMPS ends a contact when the beads part),
and plates whose normal is along a coordinate axis. Anything else (the fractional law,
Walton-Braun, Kuwabara-Kono, ``release = "force"``, an oblique plate) is a ValueError that
names it. LAMMPS steps with a fixed ``h`` and has no located contact events: its onsets and
releases fall inside its steps, which is the difference the comparison measures.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from fode.contact.laws import ContactLaw, LinearSpringDashpot
from fode.scenes.model import Scene

__all__ = ["export_lammps", "lammps_steps", "check_lammps_scene"]


def _num(value: float) -> str:
    return repr(float(value))


def _check_law(where: str, law: ContactLaw) -> LinearSpringDashpot:
    if not isinstance(law, LinearSpringDashpot):
        name = law.name or type(law).__name__
        raise ValueError(
            f"{where} is the {name!r} law ({type(law).__name__}), which LAMMPS cannot represent: "
            "the LAMMPS export supports the linear spring-dashpot law only (pair_style granular "
            "hooke); fractional, Walton-Braun and Kuwabara-Kono contacts have no LAMMPS equivalent here"
        )
    return law


def check_lammps_scene(scene: Scene) -> None:
    """ValueError naming what of ``scene`` LAMMPS cannot represent (see the module doc)."""
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a fode.scenes.Scene, got {type(scene).__name__}")
    _check_law("laws.particle", scene.particle_law)
    if scene.plates:
        assert scene.plate_law is not None  # (a Scene with plates has a plate law)
        _check_law("laws.plate", scene.plate_law)
    if scene.release != "overlap":
        raise ValueError(
            f"release = {scene.release!r} cannot be represented in LAMMPS, whose contacts end when "
            "the overlap returns to 0 (release = 'overlap')"
        )
    for k, plate in enumerate(scene.plates):
        _plate_axis(k, plate.normal)


def _plate_axis(k: int, normal) -> tuple[int, float]:
    """``(axis, sign)`` of an axis-aligned plate normal, else a ValueError naming the plate."""
    nrm = np.asarray(normal, dtype=float)
    axis = int(np.argmax(np.abs(nrm)))
    if abs(abs(nrm[axis]) - 1.0) > 1e-12 or np.any(np.delete(nrm, axis) != 0.0):
        raise ValueError(
            f"plates[{k}] has the normal {list(nrm)}, not along a coordinate axis: the LAMMPS export "
            "writes plates as fix wall/gran xplane/yplane/zplane walls"
        )
    return axis, float(np.sign(nrm[axis]))


def lammps_steps(t_end: float, h: float) -> int:
    """Steps of the LAMMPS run: ``t_end / h`` rounded up (fode shortens its last step to land
    on ``t_end``; LAMMPS's steps all have length ``h``, so it may run past by less than h)."""
    return max(1, math.ceil(t_end / h * (1.0 - 1e-12)))


def _write(path: Path, text: str) -> Path:
    from fode.outputs import write_text

    return write_text(path, text)


def export_lammps(
    scene: Scene,
    path: str | os.PathLike,
    *,
    t_end: float | None = None,
    h: float | None = None,
    thermo_every: int | None = None,
) -> tuple[Path, Path]:
    """Write ``path`` (the LAMMPS input; ``.in`` added when it has no suffix) and the atoms
    beside it (``.data``); returns both paths. ``t_end`` and ``h`` as :func:`fode.scenes.simulate`
    resolves them (arguments, then the scene's ``[simulation]``, then the default step); an
    error-controlled scene (``rtol``) needs ``h``. ``thermo_every``: steps between thermo lines
    (default: about 100 lines). Raises ValueError for what LAMMPS cannot represent."""
    from fode.scenes.simulate import plan_run

    check_lammps_scene(scene)
    run, estimate = plan_run(scene, t_end, h=h, max_work=None)
    if run["rtol"] is not None:
        raise ValueError(
            f"the scene asks for error control (rtol = {run['rtol']:g}); LAMMPS steps with a fixed step: give h"
        )
    step = float(estimate.h)
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"no finite step h for this scene (got {step!r}); give h")
    n_steps = lammps_steps(float(run["t_end"]), step)
    if thermo_every is None:
        thermo_every = max(1, n_steps // 100)
    if not (isinstance(thermo_every, int) and thermo_every >= 1):
        raise ValueError(f"thermo_every must be an integer >= 1, got {thermo_every!r}")

    inp = Path(path)
    if not inp.suffix:
        inp = inp.with_suffix(".in")
    data = inp.with_suffix(".data")
    d = scene.dim
    x = np.zeros((scene.n_particles, 3))
    v = np.zeros((scene.n_particles, 3))
    x[:, :d], v[:, :d] = scene.positions, scene.velocities
    r, m = scene.radii, scene.masses
    density = m / (4.0 / 3.0 * math.pi * r**3)
    r_max = float(np.max(r))
    margin = 2.0 * r_max
    points = np.zeros((len(scene.plates), 3))
    points[:, :d] = scene.plate_points
    lo = np.min(np.vstack([x - r[:, None], points]), axis=0) - margin
    hi = np.max(np.vstack([x + r[:, None], points]), axis=0) + margin
    used = np.arange(3) < d
    lo[~used], hi[~used] = -margin, margin

    title = scene.name or inp.stem
    atoms = [
        f"{k + 1} 1 {_num(2.0 * r[k])} {_num(density[k])} {_num(x[k, 0])} {_num(x[k, 1])} {_num(x[k, 2])}"
        for k in range(scene.n_particles)
    ]
    vels = [
        f"{k + 1} {_num(v[k, 0])} {_num(v[k, 1])} {_num(v[k, 2])} 0.0 0.0 0.0"
        for k in range(scene.n_particles)
    ]
    data_text = "\n".join(
        [
            f"LAMMPS data file: fode scene {title!r} (fode export lammps)",
            "",
            f"{scene.n_particles} atoms",
            "1 atom types",
            "",
            *(f"{_num(lo[a])} {_num(hi[a])} {ax}lo {ax}hi" for a, ax in enumerate("xyz")),
            "",
            "Atoms # sphere",
            "",
            *atoms,
            "",
            "Velocities",
            "",
            *vels,
            "",
        ]
    )

    def model(law: LinearSpringDashpot) -> str:
        # F = k z + c zdot along the normal (damping velocity: eta_n = c, not mass-scaled), no
        # tangential force (linear_nohistory with zero damping and friction)
        return f"hooke {_num(law.k)} {_num(law.c)} tangential linear_nohistory 0.0 0.0 damping velocity"

    pp = _check_law("laws.particle", scene.particle_law)
    pw = _check_law("laws.plate", scene.plate_law) if scene.plates and scene.plate_law is not None else None
    lines = [
        f"# LAMMPS input for the fode scene {title!r} (fode export lammps); run it in this folder:",
        f"#   lmp -in {inp.name}",
        f"# laws: linear spring-dashpot, particles k = {pp.k:g} N/m, c = {pp.c:g} kg/s"
        + (f"; plates k = {pw.k:g} N/m, c = {pw.c:g} kg/s" if pw is not None else "")
        + f"; h = {step:g} s, {n_steps} steps (t_end = {float(run['t_end']):g} s)",
        "units si",
        "dimension 3",
        "atom_style sphere",
        "boundary " + " ".join("m" if u else "f" for u in used),
        "newton off",
        "comm_modify vel yes",
        f"read_data {data.name}",
        "pair_style granular",
        f"pair_coeff * * {model(pp)}",
        f"neighbor {_num(r_max)} bin",
        "neigh_modify delay 0 every 1 check yes",
        "fix integrate all nve/sphere",
    ]
    g = np.zeros(3)
    g[:d] = scene.gravity
    g_norm = float(np.linalg.norm(g))
    if g_norm > 0:
        gv = g / g_norm
        lines.append(
            f"fix gravity all gravity {_num(g_norm)} vector {_num(gv[0])} {_num(gv[1])} {_num(gv[2])}"
        )
    for k, plate in enumerate(scene.plates):
        axis, sign = _plate_axis(k, plate.normal)
        at = _num(points[k, axis])
        bounds = f"{at} NULL" if sign > 0 else f"NULL {at}"
        assert pw is not None  # (a scene with plates has a plate law, checked above)
        lines.append(f"fix plate{k} all wall/gran granular {model(pw)} {'xyz'[axis]}plane {bounds}")
    lines += [
        "compute ke_trans all ke",
        f"variable com equal xcm(all,{'xyz'[d - 1]})",
        "thermo_style custom step time c_ke_trans v_com",
        "thermo_modify norm no format float %.17g",
        f"thermo {thermo_every}",
        f"timestep {_num(step)}",
        f"run {n_steps}",
        "",
    ]
    _write(data, data_text)
    _write(inp, "\n".join(lines))
    return inp, data
