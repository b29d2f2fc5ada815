"""A cohesive granular packing: beads with the fractional contact law settling in a box, above
and below the critical order.

    python examples/agglomerate.py [--n 200] [--dim 2] [--alphas 0.2,0.5] [--t-end 0.06]
                                   [--frames 150] [--out DIR]

A seeded lattice packing (:func:`fode.scenes.packing.packing`, lattice plus jitter, beads of
radius 1 mm +- 10 %, density 2500 kg/m^3, at rest) settles under gravity onto the floor of its
box. Every contact (bead-bead and bead-plate) follows the fractional law ``P = c^a k^(1-a)
D^a z`` with the k, c of a linear spring-dashpot of restitution 0.5 and contact time 0.1 ms
for the mean bead, one run per order ``a`` of ``--alphas``. Above the critical order
(:func:`fode.contact.analytic.critical_alpha`, about 0.40) an unloaded binary contact never
releases: the beads stick where they first touch (cohesion); below it they rebound.

The kept states stream to disk (``simulate(..., trajectory_dir=...)``, read back with
:func:`fode.scenes.recording.read_trajectory`). Figures (one line per order):

* ``agglomerate_height.png``: packing height against time, the top of the highest bead and
  the centre of mass (height above the floor);
* ``agglomerate_coordination.png``: mean coordination number (bead-bead contacts per bead,
  ``2 N_bb / n``) and bead-plate contacts per bead, from the contact table;
* ``agglomerate_energy.png``: energy balance: kinetic, gravitational (change since t = 0),
  work absorbed by the contacts and their sum (zero up to the solver error: the beads start
  at rest).

Also ``agglomerate.json`` (per order: steps, contacts, final height and coordination number,
energy-balance residual, largest overlap over the mean radius, the run's warnings, CPU and
wall time). The target size of the issue (about 10^4 beads, 0.1 s)
is ``--n 10000 --dim 3 --t-end 0.1``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from _common import add_out, out_dir, parser, report_written

from fode.contact import Fractional, LinearSpringDashpot
from fode.contact.analytic import critical_alpha
from fode.outputs import save_figure, write_json
from fode.scenes import simulate
from fode.scenes.packing import packing
from fode.scenes.recording import read_trajectory

FILES = [
    "agglomerate_height.png",
    "agglomerate_coordination.png",
    "agglomerate_energy.png",
    "agglomerate.json",
]
RADIUS, DENSITY, RESTITUTION, CONTACT_TIME = 1e-3, 2500.0, 0.5, 1e-4


def laws(alpha: float) -> tuple[Fractional, Fractional]:
    """Bead-bead and bead-plate fractional laws: the k, c of the linear law of restitution 0.5
    and contact time 0.1 ms for the mean bead (reduced mass m/2 between beads, m on a plate)."""
    m = DENSITY * 4.0 / 3.0 * np.pi * RADIUS**3
    out = []
    for mass in (m / 2.0, m):
        lin = LinearSpringDashpot.from_restitution(RESTITUTION, CONTACT_TIME, mass)
        out.append(Fractional(lin.k, lin.c, alpha))
    return out[0], out[1]


def coordination(res, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bead-bead contacts per bead (``2 N_bb / n``) and bead-plate contacts per bead, active at
    each of ``times`` (from the contact table: begun by then, ``t_on <= t``, less ended by
    then, ``t_off <= t``)."""
    n = res.scene.n_particles
    out = []
    for plate in (False, True):
        rows = [c for c in res.contacts if c.plate == plate]
        on = np.sort([c.t_on for c in rows])
        off = np.sort([c.t_off for c in rows if c.t_off is not None])
        active = np.searchsorted(on, times, side="right") - np.searchsorted(off, times, side="right")
        out.append(active / n)
    return 2.0 * out[0], out[1]


def run(alpha: float, args, tmp: Path) -> dict:
    pp, pw = laws(alpha)
    scene = packing(
        args.n,
        dim=args.dim,
        method="lattice",
        radius=RADIUS,
        polydispersity=0.1,
        density=DENSITY,
        spacing=1.1,
        jitter=0.5,
        law=pp,
        plate_law=pw,
        seed=args.seed,
        name=f"agglomerate alpha={alpha:g}",
    )
    # about --frames kept states (the default step is t_c / 50 of the stiffest pair)
    from fode.scenes.simulate import default_step

    every = max(1, round(args.t_end / default_step(scene) / args.frames))
    start, cpu = time.perf_counter(), time.process_time()
    res = simulate(
        scene,
        args.t_end,
        record_every=every,
        events=args.events,
        max_work=None,
        trajectory_dir=tmp / f"a{alpha:g}",
    )
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    tr = read_trajectory(res.extra["trajectory_dir"], allow_partial=True)
    r, m = scene.radii, scene.masses
    z = tr.x[:, :, -1]
    top = np.max(z + r[None, :], axis=1)
    com = z @ m / m.sum()
    bb, bp = coordination(res, tr.t)
    E = tr.energies
    grav = E["gravity"] - E["gravity"][0]
    total = E["kinetic"] + grav + E["work"]
    scale = max(float(np.max(np.abs(grav))), 1e-300)
    return {
        "alpha": alpha,
        "status": res.status,
        "message": res.message,
        "nsteps": res.nsteps,
        "contacts": len(res.contacts),
        "released": sum(c.t_off is not None for c in res.contacts),
        "height_start": float(top[0]),
        "height_end": float(top[-1]),
        "com_end": float(com[-1]),
        "coordination_end": float(bb[-1]),
        "plate_contacts_per_bead_end": float(bp[-1]),
        "energy_residual_relative": float(np.max(np.abs(total)) / scale),
        "max_overlap_over_radius": max((c.max_overlap for c in res.contacts), default=0.0) / RADIUS,
        "warnings": res.warnings,
        "wall_s": wall,
        "cpu_s": cpu,
        "series": {
            "t": tr.t,
            "top": top,
            "com": com,
            "bb": bb,
            "bp": bp,
            "kinetic": E["kinetic"],
            "gravity": grav,
            "work": E["work"],
            "total": total,
        },
    }


def figures(runs: list[dict], out: Path, args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    crit = critical_alpha()
    title = f"{args.n} beads, {args.dim}-D lattice packing settling (critical order {crit:.3f})"

    def label(a: float) -> str:
        return f"alpha = {a:g} ({'cohesive' if a > crit else 'rebounding'})"

    def two_curves(
        solid: str, dotted: str, names: tuple[str, str], ls: str, scale: float, ylabel: str, path: str
    ) -> None:
        """One figure: per run, series ``solid`` (labelled with the run's order) and ``dotted``,
        both times ``scale``."""
        fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
        for k, r in enumerate(runs):
            s = r["series"]
            ax.plot(s["t"] * 1e3, s[solid] * scale, color=f"C{k}", label=f"{label(r['alpha'])}: {names[0]}")
            ax.plot(s["t"] * 1e3, s[dotted] * scale, color=f"C{k}", ls=ls, label=names[1])
        ax.set_xlabel("time [ms]")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=8)
        save_figure(fig, out / path, dpi=120)
        plt.close(fig)

    two_curves("top", "com", ("top", "centre of mass"), "--", 1e3, "height above the floor [mm]", FILES[0])
    two_curves(
        "bb",
        "bp",
        ("bead-bead (2 N_bb / n)", "bead-plate per bead"),
        ":",
        1.0,
        "active contacts per bead",
        FILES[1],
    )

    fig, axes = plt.subplots(
        1, len(runs), figsize=(5.2 * len(runs), 4.2), layout="constrained", squeeze=False
    )
    for ax, r in zip(axes[0], runs, strict=True):
        s = r["series"]
        t = s["t"] * 1e3
        ax.plot(t, s["kinetic"] * 1e6, label="kinetic")
        ax.plot(t, s["gravity"] * 1e6, label="gravitational (change since t = 0)")
        ax.plot(t, s["work"] * 1e6, label="work absorbed by the contacts")
        ax.plot(t, s["total"] * 1e6, color="k", lw=2, label="sum")
        ax.set_xlabel("time [ms]")
        ax.set_ylabel("energy [µJ]")
        ax.set_title(f"{label(r['alpha'])}: residual {r['energy_residual_relative']:.1e}", fontsize=9)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=9)
    save_figure(fig, out / FILES[2], dpi=120)
    plt.close(fig)


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--n", type=int, default=200, help="number of beads")
    p.add_argument("--dim", type=int, default=2, choices=(2, 3), help="2-D (discs in a plane) or 3-D")
    p.add_argument("--alphas", default="0.2,0.5", help="comma-separated fractional orders, one run each")
    p.add_argument("--t-end", type=float, default=0.06, help="simulated time [s]")
    p.add_argument("--frames", type=int, default=150, help="about this many kept states per run")
    p.add_argument("--seed", type=int, default=1, help="seed of the packing")
    p.add_argument(
        "--events",
        default="local",
        choices=("local", "global", "auto"),
        help="contact events located per pair (local) or by re-taking the whole step (global)",
    )
    add_out(p)
    args = p.parse_args()
    out = out_dir(args)
    alphas = [float(a) for a in args.alphas.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        runs = [run(a, args, Path(tmp)) for a in alphas]
    figures(runs, out, args)
    table = [{k: v for k, v in r.items() if k != "series"} for r in runs]
    write_json(out / FILES[3], {"n": args.n, "dim": args.dim, "t_end": args.t_end, "runs": table}, indent=1)
    print(f"agglomerate: {args.n} beads, {args.dim}-D, t_end = {args.t_end:g} s")
    for r in table:
        print(
            f"  alpha = {r['alpha']:g}: {r['nsteps']} steps, {r['contacts']} contacts ({r['released']} released), "
            f"height {r['height_start'] * 1e3:.2f} -> {r['height_end'] * 1e3:.2f} mm, coordination "
            f"{r['coordination_end']:.2f}, energy residual {r['energy_residual_relative']:.1e}, "
            f"largest overlap {r['max_overlap_over_radius']:.2g} r, {r['cpu_s']:.1f} s CPU, "
            f"{r['wall_s']:.1f} s wall"
        )
        for w in r["warnings"]:
            print(f"    warning: {w}")
    report_written(out, FILES)


if __name__ == "__main__":
    main()
