"""Report section "Multiparticle scenes (paper Figs. 3-7)": PNGs, CSV/JSON and Markdown.

Every figure function writes its PNG and data into ``out_dir`` and returns a Markdown
paragraph; :func:`report_section` runs them all (``quick``: small grids, a few seconds;
full: the paper's grids, about a minute or two on 2 cores). The simulations go through
:func:`fode.scenes.sweep.run_sweep` (a local process pool, or Dask with ``scheduler``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fode.outputs import save_figure
from fode.scenes import paper
from fode.scenes.sweep import run_sweep, write_results

__all__ = ["report_section", "trajectory_task", "fig3_4", "fig5", "fig6", "fig7"]

STACK_ALPHAS = (0.01, 0.3, 0.6, 0.9)
#: the paper's exponent of alpha' ~ np^b
PAPER_B = 0.468
PLANAR_ALPHAS = (0.01, 0.3, 0.6, 0.9)
FIG7_NPS = (1, 2, 3, 5, 8, 12, 18, 25, 35, 50)
FIG7_FIT_NPS = (1, 2, 4, 8, 16)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def trajectory_task(
    kind: str,
    alpha: float = 0.3,
    gap: float = 0.0,
    t_end: float = 0.25,
    steps_per_contact: int = 50,
    record_every: int = 4,
) -> dict:
    """Simulate one paper scene (``kind``: "stack", "switching", "planar"); picklable."""
    from fode.scenes.simulate import binary_contact_time, simulate

    if kind == "stack":
        scene = paper.stack_scene(alpha, gap)
    elif kind == "switching":
        scene = paper.switching_scene()
    elif kind == "planar":
        scene = paper.planar_scene(alpha)
    else:
        raise ValueError(f"kind must be 'stack', 'switching' or 'planar', got {kind!r}")
    res = simulate(scene, t_end, steps_per_contact=steps_per_contact, record_every=record_every)
    # a contact "moves as one body" when it lasts well beyond a binary contact
    m = scene.masses
    speed = float(np.max(np.linalg.norm(scene.velocities, axis=1))) + 0.5
    contacts = []
    for c, row in zip(res.contacts, res.contact_rows(), strict=True):
        law = scene.plate_law if c.plate else scene.particle_law
        mred = m[c.i] if c.plate else m[c.i] * m[c.j] / (m[c.i] + m[c.j])
        tc = binary_contact_time(law.at_onset(c.impact_velocity, c.cluster_size), mred, speed)
        row["binary_time"] = tc
        row["one_body"] = c.duration(float(res.t[-1])) > 2.0 * tc
        contacts.append(row)
    return {
        "t": res.t.tolist(),
        "x": res.x.tolist(),
        "v_final": res.v[-1].tolist(),
        "contacts": contacts,
        "radii": scene.radii.tolist(),
        **res.summary(),
    }


def _plain_log_ticks(*axes) -> None:
    """Log axes labelled 0.5, 0.6, ... instead of 5 x 10^-1."""
    from matplotlib.ticker import FuncFormatter

    fmt = FuncFormatter(lambda v, _: f"{v:g}")
    for ax in axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() == "log":
                axis.set_major_formatter(fmt)
                lo, hi = sorted(axis.get_view_interval())
                # minor labels (2, 3, ... x 10^k) only where the axis spans less than two
                # decades; beyond that they crowd the decades
                if lo > 0 and hi / lo < 100:
                    axis.set_minor_formatter(fmt)
                    axis.set_tick_params(which="minor", labelsize=7)
                else:
                    axis.set_minor_formatter(FuncFormatter(lambda v, _: ""))


def _sweep(tasks: list[dict], func, workers, scheduler, desc) -> list[dict]:
    return run_sweep(
        func, tasks, workers=workers, scheduler=scheduler, progress=None, desc=desc
    )  # a bar on a terminal only


#: overlap (m) above which a contact counts as loaded in the plots (thick line)
LOADED_OVERLAP = 1e-6


def _overlaps_1d(x: np.ndarray, radii: np.ndarray, plate: bool) -> dict:
    """Overlap against time of neighbouring beads (and of the lowest bead on the plate at
    x = 0) of a 1-D column: ``{(i, j): z(t)}``, ``j = "plate"`` for the plate."""
    order = np.argsort(x[0])
    out = {}
    for a, b in zip(order, order[1:], strict=False):
        out[(int(a), int(b))] = radii[a] + radii[b] - np.abs(x[:, b] - x[:, a])
    if plate:
        out[(int(order[0]), "plate")] = radii[order[0]] - x[:, order[0]]
    return out


def _plot_1d(rows, title, path, labels, plate: bool = True):
    """Bead centres against time, one panel per row (shared axes), the plate and the line
    x = r where a bead touches it, thick where the bead is in a loaded contact (overlap above
    LOADED_OVERLAP), red crosses where an overlap exceeds half a radius."""
    plt = _plt()
    fig, axes = plt.subplots(
        1, len(rows), figsize=(max(3.3 * len(rows) + 2.2, 6.0), 3.9), sharey=True, sharex=True, squeeze=False
    )
    for ax, row, lab in zip(axes[0], rows, labels, strict=False):
        t = np.asarray(row["t"])
        x = np.asarray(row["x"])[:, :, 0]
        radii = np.asarray(row["radii"])
        ov = _overlaps_1d(x, radii, plate)
        for p in range(x.shape[1]):
            (line,) = ax.plot(t, x[:, p], lw=0.9, label=f"bead {p + 1}")
            loaded = np.zeros(len(t), bool)
            for (i, j), z in ov.items():
                if p in (i, j):
                    loaded |= z > LOADED_OVERLAP
            ax.plot(
                t, np.where(loaded, x[:, p], np.nan), lw=3.0, color=line.get_color(), solid_capstyle="butt"
            )
        big = np.zeros(len(t), bool)
        for (i, _j), z in ov.items():
            big_ij = z > LARGE_FRACTION * radii[i]
            if big_ij.any():
                ax.plot(t[big_ij], x[big_ij, i], "x", color="red", ms=3, mew=0.6)
                big |= big_ij
        if plate:
            ax.axhspan(-0.004, 0.0, color="0.75", lw=0)
            ax.axhline(0.0, color="0.3", lw=0.8)
            ax.axhline(float(radii.min()), color="0.3", lw=0.6, ls="--")
        ax.set_title(lab, fontsize=9)
        ax.set_xlabel("time t [s]")
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[0][0].set_ylabel("bead centre x [m]")
    handles, names = axes[0][0].get_legend_handles_labels()
    from matplotlib.lines import Line2D

    extra = [
        Line2D([], [], color="0.4", lw=3.0, label="thick: loaded contact (z > 1 um)"),
        Line2D([], [], color="red", marker="x", ls="", label="overlap > r/2"),
    ]
    if plate:
        extra += [
            Line2D([], [], color="0.3", lw=0.8, label="plate (x = 0)"),
            Line2D([], [], color="0.3", lw=0.6, ls="--", label="x = r: touching the plate"),
        ]
    fig.legend(
        handles + extra, names + [h.get_label() for h in extra], loc="center right", fontsize=7, frameon=False
    )
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1 - 2.1 / fig.get_figwidth(), 1))
    save_figure(fig, path, dpi=110)
    plt.close(fig)


#: overlaps above this fraction of the radius are outside the contact laws' range (marked)
LARGE_FRACTION = 0.5


def fig3_4(
    out_dir: Path,
    alphas=STACK_ALPHAS,
    t_end: float = 0.25,
    steps_per_contact: int = 50,
    workers: int | None = None,
    scheduler: str | None = None,
) -> str:
    """Figs. 3 and 4: the four-bead stack for each alpha, l_j = 5e-4 m and l_j = 0."""
    out_dir = Path(out_dir)
    tasks = [
        {"kind": "stack", "alpha": a, "gap": g, "t_end": t_end, "steps_per_contact": steps_per_contact}
        for g in (5e-4, 0.0)
        for a in alphas
    ]
    rows = _sweep(tasks, trajectory_task, workers, scheduler, "Figs. 3/4")
    lines = []
    for fig_no, gap, name in ((3, 5e-4, "fig3_stack.png"), (4, 0.0, "fig4_stack_touching.png")):
        sel = [r for r in rows if r["gap"] == gap]
        _plot_1d(
            sel,
            f"Fig. {fig_no}: four beads (r = 0.01 m) falling onto a plate under gravity, "
            f"gaps l_j = {gap:g} m",
            out_dir / name,
            [f"alpha = {r['alpha']:g}" for r in sel],
        )
        lines.append(f"![Fig. {fig_no}]({name})")
    summary = [
        {k: v for k, v in r.items() if k not in ("t", "x", "contacts", "radii", "v_final")}
        | {"n_releases": sum(c["t_off"] is not None for c in r["contacts"])}
        for r in rows
    ]
    write_results(summary, out_dir, "fig3_4_stack")
    worst = max(r["residual_relative"] for r in rows)
    hi = [r for r in rows if r["alpha"] == max(alphas)]
    note = ""
    for r in hi:
        v = np.asarray(r["v_final"])[:, 0]
        released_after = [c for c in r["contacts"] if c["t_off"] is not None]
        rel = float(np.max(np.abs(v - v.mean())))
        note += (
            f" At alpha = {r['alpha']:g}, l_j = {r['gap']:g} m: {len(released_after)} "
            f"contact(s) release, the beads end clustered (largest velocity relative to "
            f"the cluster {rel:.2g} m/s) but the cluster still moves at {v.mean():.3g} m/s: "
            "under the constant load of the stack the fractional plate contact creeps "
            "(z ~ t^alpha, the springpot's creep), so the cluster sinks slowly into the "
            "plate instead of coming to rest."
        )
        if r["warnings"]:
            worst_ratio = max(c["max_overlap"] / 0.01 for c in r["contacts"])
            note += (
                f" **Outside the model's range:** overlaps grow to {worst_ratio:.2g} x the "
                f"radius ({len(r['warnings'])} contacts above half the radius; "
                "`SceneResult.warnings`), so beads interpenetrate and non-neighbours touch. "
                "The paper's trajectories 'tend to constant values'; with this law under a "
                "steady load no equilibrium exists for alpha > 0, and the paper's shorter "
                "window hides the creep."
            )
    return (
        "### Figs. 3 and 4: four beads stacked over a plate\n\n"
        "r = 0.01 m, m = 0.0042 kg, k = 5000 N/m, c = 0.4 kg/s, u(0) = -0.2 m/s, gravity, "
        f"l_1 = 0.03 m; l_j = 5e-4 m (Fig. 3) and 0 (Fig. 4, contacts start at t = 0); "
        f"alpha = {', '.join(f'{a:g}' for a in alphas)}; t_end = {t_end} s. Largest energy-"
        f"balance residual {worst:.2g} (relative).{note}\n\n"
        + "\n".join(lines)
        + "\n\nData: `fig3_4_stack.csv`, `fig3_4_stack.json`.\n"
    )


def _plot_fig5(row: dict, path: Path) -> None:
    """(a) centres in the free-falling frame (x + g t^2 / 2: free flight is a straight line),
    (b) the gaps of the two pairs (negative: overlap) with the onsets and the order switch."""
    plt = _plt()
    t = np.asarray(row["t"])
    x = np.asarray(row["x"])[:, :, 0]
    radii = np.asarray(row["radii"])
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11.0, 4.2))
    xf = x + 0.5 * paper.G * t[:, None] ** 2
    for p in range(x.shape[1]):
        ax.plot(t, xf[:, p], lw=1.0, label=f"bead {p + 1}")
    ax.set_ylabel("x + g t^2/2 [m]  (centre in the free-falling frame)")
    ax.set_xlabel("time t [s]")
    ax.set_title("(a) centres; gravity removed: free flight is a straight line", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(True, lw=0.3, alpha=0.5)
    for (i, j), z in _overlaps_1d(x, radii, plate=False).items():
        ax2.plot(t, -z * 1e3, lw=1.0, label=f"gap bead {i + 1} - bead {j + 1}")
    ax2.axhline(0.0, color="0.3", lw=0.6)
    for c in row["contacts"]:
        ax2.axvline(
            c["t_on"],
            color="0.5",
            lw=0.7,
            ls=":",
            label=f"onset {c['i'] + 1}-{c['j'] + 1} at {c['t_on']:.4f} s: "
            f"{c['impact_velocity']:.2f} m/s, alpha = {c['order']:g}",
        )
        for t_sw, a_new in c.get("order_changes") or []:
            ax2.axvline(
                t_sw,
                color="C3",
                lw=1.0,
                label=f"order switch of pair {c['i'] + 1}-{c['j'] + 1} at {t_sw:.4f} s: "
                f"alpha {c['order']:g} -> {a_new:g}",
            )
        if c["t_off"] is not None:
            ax2.plot([c["t_off"]], [0.0], "o", ms=4, color="k")
    z_all = np.concatenate([z for z in _overlaps_1d(x, radii, plate=False).values()])
    first = min(c["t_on"] for c in row["contacts"]) if row["contacts"] else 0.0
    ax2.set_xlim(max(0.0, first - 0.006), t[-1])
    ax2.set_ylim(-1.25e3 * float(np.max(z_all)), 1.5)
    ax2.set_ylabel("gap [mm]  (negative: overlap)")
    ax2.set_xlabel("time t [s]")
    ax2.set_title("(b) pair gaps; black dots: releases", fontsize=9)
    ax2.legend(fontsize=6.5, loc="upper left")
    ax2.grid(True, lw=0.3, alpha=0.5)
    fig.suptitle(
        "Fig. 5: order by impact velocity (0.45 below 0.5 m/s, 0.05 above), "
        "three beads under gravity, no plate",
        fontsize=9,
    )
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def fig5(
    out_dir: Path,
    t_end: float = 0.12,
    steps_per_contact: int = 50,
    workers: int | None = None,
    scheduler: str | None = None,
) -> str:
    """Fig. 5: three beads, alpha chosen at each onset from the impact velocity."""
    out_dir = Path(out_dir)
    (row,) = _sweep(
        [{"kind": "switching", "t_end": t_end, "steps_per_contact": steps_per_contact}],
        trajectory_task,
        1,
        None,
        "Fig. 5",
    )
    _plot_fig5(row, out_dir / "fig5_switching.png")
    write_results(row["contacts"], out_dir, "fig5_contacts")

    def changes(c):
        ch = c.get("order_changes") or []
        return "".join(f", switched to alpha {a:g} at {t:.4f} s" for t, a in ch)

    desc = "; ".join(
        f"{c['pair']}: onset {c['t_on']:.4f} s at {c['impact_velocity']:.3f} m/s, "
        f"alpha {c['order']:g}{changes(c)}, "
        + ("never releases" if c["t_off"] is None else f"releases {c['t_off']:.4f} s")
        for c in row["contacts"]
    )
    broke = any(c["order"] == 0.45 and c["t_off"] is not None for c in row["contacts"])
    verdict = (
        "the order set by the third bead's impact (0.05) applies to the whole touching "
        'cluster (`order_scope = "cluster"`): the cohesive pair\'s contact keeps its '
        "memory from its own onset, re-read at the new order, and the pair breaks, as "
        "in the paper"
        if broke
        else "the cohesive 0.45 pair does not break when the third bead strikes it"
    )
    return (
        "### Fig. 5: order switching with the impact energy\n\n"
        "Three beads (r = 0.01 m, m = 0.0042 kg, k = 5000 N/m, c = 0.4 kg/s) fall in one "
        "line under gravity (initial heights and speeds in `fode.scenes.paper.switching_scene`)."
        f" Contacts: {desc}. Here {verdict}.\n\n![Fig. 5](fig5_switching.png)\n\n"
        "Data: `fig5_contacts.csv`.\n"
    )


def fig6(
    out_dir: Path,
    alphas=PLANAR_ALPHAS,
    t_end: float = 0.25,
    steps_per_contact: int = 50,
    workers: int | None = None,
    scheduler: str | None = None,
) -> str:
    """Fig. 6: four discs in 2-D; thick lines where particles move as one body."""
    out_dir = Path(out_dir)
    tasks = [
        {"kind": "planar", "alpha": a, "t_end": t_end, "steps_per_contact": steps_per_contact} for a in alphas
    ]
    rows = _sweep(tasks, trajectory_task, workers, scheduler, "Fig. 6")
    plt = _plt()
    fig, axes = plt.subplots(
        1, len(rows), figsize=(3.2 * len(rows) + 2.0, 3.9), squeeze=False, sharex=True, sharey=True
    )
    marks = np.arange(0.05, t_end + 1e-12, 0.05)
    for ax, row in zip(axes[0], rows, strict=False):
        t = np.asarray(row["t"])
        x = np.asarray(row["x"])
        for p in range(x.shape[1]):
            (line,) = ax.plot(x[:, p, 0], x[:, p, 1], lw=0.8, label=f"disc {p + 1}")
            col = line.get_color()
            ax.add_patch(plt.Circle(x[0, p], row["radii"][p], fill=False, color=col, lw=0.6, ls="--"))
            ax.add_patch(plt.Circle(x[-1, p], row["radii"][p], fill=True, color=col, alpha=0.35, lw=0))
            for c in row["contacts"]:
                if c["one_body"] and p in (c["i"], c["j"]):
                    t_off = c["t_off"] if c["t_off"] is not None else t[-1]
                    sel = (t >= c["t_on"]) & (t <= t_off)
                    ax.plot(x[sel, p, 0], x[sel, p, 1], lw=3.2, color=col)
            k = np.searchsorted(t, marks)
            k = k[k < len(t)]
            ax.plot(x[k, p, 0], x[k, p, 1], "o", ms=2.2, color=col)
        ax.set_aspect("equal")
        n_body = sum(c["one_body"] for c in row["contacts"])
        ax.set_title(
            f"alpha = {row['alpha']:g}: {len(row['contacts'])} contacts, {n_body} as one body", fontsize=8
        )
        ax.set_xlabel("x [m]")
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[0][0].set_ylabel("y [m]")
    from matplotlib.lines import Line2D

    handles, names = axes[0][0].get_legend_handles_labels()
    extra = [
        Line2D([], [], color="0.4", ls="--", lw=0.6, label="dashed circle: start"),
        Line2D([], [], color="0.4", marker="o", ls="", alpha=0.4, ms=8, label=f"filled: t = {t_end:g} s"),
        Line2D([], [], color="0.4", marker="o", ls="", ms=2.2, label="dots: every 0.05 s"),
        Line2D([], [], color="0.4", lw=3.2, label="thick: moving as one body"),
    ]
    fig.legend(
        handles + extra, names + [h.get_label() for h in extra], loc="center right", fontsize=7, frameon=False
    )
    fig.suptitle(
        "Fig. 6: four discs in 2-D, disc 1 at (0, -0.4) m/s onto three at rest, no gravity", fontsize=9
    )
    fig.tight_layout(rect=(0, 0, 1 - 1.9 / fig.get_figwidth(), 1))
    save_figure(fig, out_dir / "fig6_planar.png", dpi=110)
    plt.close(fig)
    summary = [
        {k: v for k, v in r.items() if k not in ("t", "x", "contacts", "radii", "v_final")}
        | {"n_one_body": sum(c["one_body"] for c in r["contacts"])}
        for r in rows
    ]
    write_results(summary, out_dir, "fig6_planar")
    counts = ", ".join(
        f"alpha {r['alpha']:g}: {s['n_one_body']} of {len(r['contacts'])}"
        for r, s in zip(rows, summary, strict=False)
    )
    return (
        "### Fig. 6: four discs in 2-D\n\n"
        "Radii (0.012, 0.01, 0.007, 0.005) m, masses (7.24, 4.19, 1.44, 0.52) g, k = 5000 N/m, "
        "c = 0.1 kg/s, disc 1 at (0, -0.4) m/s; initial centres chosen here "
        f"{paper.PLANAR_POSITIONS} m (disc 1 strikes disc 2 off-centre, which drives discs 3 "
        "and 4), no gravity. A contact counts as 'one body' when it lasts more than twice "
        f"the binary contact time of its pair. Contacts moving as one body: {counts}.\n\n"
        "![Fig. 6](fig6_planar.png)\n\nData: `fig6_planar.csv`.\n"
    )


def _fit_task(n_particles: int, target: float) -> dict:
    try:
        return {"alpha_match": paper.matching_order(n_particles, target), "why": ""}
    except (paper.NotFinal, ValueError) as exc:  # no match, or a run on the way not final
        return {"alpha_match": None, "why": str(exc)}


def _match_task(
    n_particles: int,
    target: float,
    steps_per_contact: int = 25,
    check_steps: int | None = None,
    rtol: float | None = None,
    guess: float | None = None,
) -> dict:
    """alpha'(np) by :func:`paper.matching_order`, then the ratio at alpha' with the matching
    step and with ``check_steps`` (step convergence); with ``rtol`` the runs are
    error-controlled and the check run uses ``rtol / 10``. Picklable."""
    kw = {"steps_per_contact": steps_per_contact, "rtol": rtol}
    try:
        a = paper.matching_order(n_particles, target, xtol=2e-4, guess=guess, **kw)
    except paper.NotFinal as exc:
        return {"alpha_match": None, "why": f"a run was not final: {exc}"}
    except paper.NoMatch as exc:  # the search has already run alpha = 0.4 when it ended there
        at_hi = exc.ratios.get(0.4)
        if at_hi is None:
            at_hi = paper.fig7_point("fractional", n_particles, alpha=0.4, **kw)["energy_ratio"]
        return {
            "alpha_match": None,
            "ratio_at_0.4": at_hi,
            "why": (
                f"no order below 0.4 gives the target: at alpha = 0.4 the ratio is {at_hi:.4g} > {target:.4g}"
            ),
        }
    r1 = paper.fig7_point("fractional", n_particles, alpha=a, **kw)
    out = {
        "alpha_match": a,
        "ratio": r1["energy_ratio"],
        "finality": r1["finality"],
        "n_steps": r1.get("n_steps"),
        "wall_time_s": r1.get("wall_time_s"),
    }
    if check_steps or rtol is not None:
        check = {"steps_per_contact": check_steps or 2 * steps_per_contact}
        check["rtol"] = None if rtol is None else rtol / 10
        r2 = paper.fig7_point("fractional", n_particles, alpha=a, **check)
        out.update(
            ratio_check=r2["energy_ratio"],
            check_steps=check["steps_per_contact"] if rtol is None else None,
            check_rtol=check["rtol"],
            step_difference=abs(r2["energy_ratio"] - r1["energy_ratio"]),
        )
    return out


def order_matching(
    out_dir: Path,
    nps,
    steps_per_contact: int = 25,
    workers=None,
    scheduler=None,
    rtol: float | None = None,
    guesses: dict | None = None,
) -> tuple[list[dict], str]:
    """The alpha'(np) table: matches, local slopes, b over several fit ranges and the ratios
    of the paper's exponent; writes ``fig7_order_matching.csv/json``. ``rtol``:
    error-controlled runs (the check at ``rtol / 10``); ``guesses``: ``{np: alpha}`` starting
    brackets for :func:`paper.matching_order`."""
    out_dir = Path(out_dir)
    ed = {n: paper.fig7_point("event-driven", n)["energy_ratio"] for n in nps}
    tasks = [
        {
            "n_particles": n,
            "target": ed[n],
            "steps_per_contact": steps_per_contact,
            "check_steps": 2 * steps_per_contact,
            "rtol": rtol,
            "guess": (guesses or {}).get(n),
        }
        for n in sorted(nps, reverse=True)
    ]
    rows = sorted(
        _sweep(tasks, _match_task, workers, scheduler, "alpha'(np)"), key=lambda r: r["n_particles"]
    )
    ok = [r for r in rows if r["alpha_match"] is not None]
    for a, b in zip(ok, ok[1:], strict=False):
        b["local_slope"] = math.log(b["alpha_match"] / a["alpha_match"]) / math.log(
            b["n_particles"] / a["n_particles"]
        )
    fits = {}
    for lo, hi in ((1, 4), (1, 8), (1, 16), (4, 16), (8, 50), (1, 50)):
        sel = [r for r in ok if lo <= r["n_particles"] <= hi]
        if len(sel) >= 2:
            A, b = paper.fit_power_law([r["n_particles"] for r in sel], [r["alpha_match"] for r in sel])
            fits[f"{lo}-{hi}"] = {"A": A, "b": b, "points": len(sel)}
    write_results(rows, out_dir, "fig7_order_matching", meta={"fits": fits, "targets": ed})
    lines = [
        "| np | event-driven ratio | alpha' | ratio at alpha' | ratio, check run | local slope |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["alpha_match"] is None:
            lines.append(f"| {r['n_particles']} | {r['target']:.4f} | none | {r['why']} | | |")
        else:
            lines.append(
                f"| {r['n_particles']} | {r['target']:.4f} | {r['alpha_match']:.4f} | "
                f"{r['ratio']:.5f} | {r.get('ratio_check', float('nan')):.5f} | "
                f"{r.get('local_slope', float('nan')):.3f} |"
            )
    lines.append("")
    lines.append(
        "Check run: "
        + (
            f"rtol = {rtol / 10:g} (matching runs rtol = {rtol:g})."
            if rtol is not None
            else f"{2 * steps_per_contact} steps per contact time (matching runs {steps_per_contact})."
        )
    )
    lines.append(
        "Fit ranges: "
        + "; ".join(
            f"np {k}: b = {v['b']:.3f} (A = {v['A']:.4g}, {v['points']} points)" for k, v in fits.items()
        )
    )
    return rows, "\n".join(lines)


def fig7(
    out_dir: Path,
    nps=FIG7_NPS,
    fit_nps=FIG7_FIT_NPS,
    laws=paper.FIG7_LAWS,
    steps_per_contact: int = 50,
    workers: int | None = None,
    scheduler: str | None = None,
) -> str:
    """Fig. 7: energy ratio vs np for every law, the event-driven reference, and the
    fractional law with the fitted order alpha' = A np^b."""
    out_dir = Path(out_dir)
    ed = {n: paper.fig7_point("event-driven", n) for n in sorted(set(nps) | set(fit_nps))}
    tasks = [
        {"law": law, "n_particles": n, "steps_per_contact": steps_per_contact}
        for n in sorted(nps, reverse=True)
        for law in laws
    ]
    rows = _sweep(tasks, paper.fig7_point, workers, scheduler, "Fig. 7 laws")
    fit_rows = _sweep(
        [{"n_particles": n, "target": ed[n]["energy_ratio"]} for n in sorted(fit_nps, reverse=True)],
        _fit_task,
        workers,
        scheduler,
        "Fig. 7 fit",
    )
    fit_rows.sort(key=lambda r: r["n_particles"])
    matched = [r for r in fit_rows if r["alpha_match"] is not None]
    A, b = paper.fit_power_law([r["n_particles"] for r in matched], [r["alpha_match"] for r in matched])
    # the paper's exponent through the np = 1 match (alpha'(1) fixes A)
    A_paper = next((r["alpha_match"] for r in matched if r["n_particles"] == 1), A)
    from fode.contact.analytic import critical_alpha

    a_crit = critical_alpha()
    curves = [(A, b, "fractional A np^b"), (A_paper, PAPER_B, "fractional paper b")]
    # at an order above the critical one no contact releases (cohesion): such a column has no
    # separated final state, and settling takes far longer than the sweep allows: not run
    above = [
        {
            "law": name,
            "n_particles": n,
            "A": a_,
            "b": b_,
            "final": False,
            "energy_ratio": float("nan"),
            "separated": False,
            "finality": f"not run: alpha' = {a_ * n**b_:.3f} is above the critical order "
            f"{a_crit:.4f} (cohesive contacts)",
        }
        for a_, b_, name in curves
        for n in nps
        if a_ * n**b_ >= a_crit
    ]
    fitted = _sweep(
        [
            {"law": "fractional", "n_particles": n, "A": a_, "b": b_, "steps_per_contact": steps_per_contact}
            for a_, b_, _ in curves
            for n in sorted(nps, reverse=True)
            if a_ * n**b_ < a_crit
        ],
        paper.fig7_point,
        workers,
        scheduler,
        "Fig. 7 fitted",
    )
    for r in fitted:
        r["law"] = "fractional A np^b" if r["b"] == b else "fractional paper b"
    fitted_all = fitted + above
    all_rows = [{"law": "event-driven", "n_particles": n, **ed[n]} for n in sorted(nps)] + sorted(
        rows + fitted_all, key=lambda r: (r["law"], r["n_particles"])
    )
    meta = {
        "mass_note": "coefficients from t_c = 1e-4 s, e = 0.949 with the reduced mass of each "
        "pair type: m/2 for two beads, m for a bead on the plate",
        "fit": {"A": A, "b": b, "paper_b": 0.468, "points": fit_rows},
    }
    write_results(all_rows, out_dir, "fig7_energy_ratio", meta=meta)
    write_results(fit_rows, out_dir, "fig7_order_fit", meta={"A": A, "b": b})
    plt = _plt()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.4))
    markers = {
        "event-driven": "s",
        "linear": "o",
        "kuwabara-kono": "^",
        "walton-braun": "v",
        "fractional": "D",
        "fractional A np^b": "*",
        "fractional paper b": "P",
    }
    for law in ["event-driven", *laws, "fractional A np^b", "fractional paper b"]:
        # columns whose ratio is not final (see paper.SettledRatio) are not drawn
        sel = sorted(
            (r for r in all_rows if r["law"] == law and r.get("final", True)), key=lambda r: r["n_particles"]
        )
        if sel:
            label = law if law != "fractional" else f"fractional alpha = {paper.FIG7['alpha']}"
            if law == "fractional A np^b":
                label = f"fractional, fitted alpha' = {A:.3g} np^{b:.3f}"
            if law == "fractional paper b":
                label = f"fractional, paper's alpha' = {A_paper:.3g} np^{PAPER_B}"
            ax.semilogy(
                [r["n_particles"] for r in sel],
                [r["energy_ratio"] for r in sel],
                marker=markers.get(law, "."),
                ms=4,
                lw=1,
                label=label,
                color="k" if law == "event-driven" else None,
            )
    ax.set_xlabel("number of beads np")
    ax.set_ylabel("energy ratio E_kin(final) / E_kin(0)")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("(a) energy ratio of a touching column hitting a plate (final values)", fontsize=9)
    nn = np.array([r["n_particles"] for r in matched], float)
    ax2.loglog(
        nn,
        [r["alpha_match"] for r in matched],
        "o",
        color="C3",
        label="alpha' matching the event-driven ratio",
    )
    grid = np.geomspace(nn.min(), nn.max(), 50)  # the fit over its own data only
    ax2.loglog(grid, A * grid**b, "-", color="C3", lw=1, label=f"least squares {A:.3g} np^{b:.3f}")
    grid2 = np.geomspace(1, max(nps), 50)
    ax2.loglog(
        grid2,
        A_paper * grid2**PAPER_B,
        "--",
        color="C7",
        lw=1,
        label=f"paper's exponent: {A_paper:.3g} np^{PAPER_B}",
    )
    ax2.axhline(a_crit, color="k", lw=0.8, ls=":")
    ax2.text(1.05, a_crit * 1.05, f"critical order {a_crit:.4f} (no release above)", fontsize=7)
    ax2.set_xlabel("number of beads np")
    ax2.set_ylabel("fractional order alpha'")
    ax2.set_ylim(top=0.6)
    ax2.grid(True, which="both", lw=0.3, alpha=0.5)
    ax2.legend(fontsize=7, loc="lower right")
    ax2.set_title("(b) order alpha'(np) giving the event-driven ratio", fontsize=9)
    _plain_log_ticks(ax, ax2)
    fig.tight_layout()
    save_figure(fig, out_dir / "fig7_energy_ratio.png", dpi=110)
    plt.close(fig)
    sims = rows + fitted
    cost = sum(r["wall_time_s"] for r in sims)
    csteps = sum(r["contact_steps"] for r in sims)
    table = [
        "| np | event-driven | " + " | ".join(laws) + " | fractional A np^b | paper's np^0.468 |",
        "|---|---|" + "---|" * (len(laws) + 2),
    ]
    for n in sorted(nps):
        vals = [f"{ed[n]['energy_ratio']:.4f}"]
        for law in [*laws, "fractional A np^b", "fractional paper b"]:
            hit = [r for r in all_rows if r["law"] == law and r["n_particles"] == n]
            if not hit:
                vals.append("-")
            elif "not run" in str(hit[0].get("finality", "")):
                vals.append("cohesive, not run")
            else:  # a dagger: the ratio is not final
                vals.append(f"{hit[0]['energy_ratio']:.4f}" + ("" if hit[0]["final"] else " †"))
        table.append(f"| {n} | " + " | ".join(vals) + " |")
    collapse = [n for n in sorted(nps) if ed[n]["collapse"]]
    n_crit = (a_crit / A) ** (1.0 / b) if A > 0 and b > 0 else math.inf
    crit_note = (
        f" The fitted line would pass the critical order {a_crit:.4f} at np = "
        f"{n_crit:.1f}; that is an extrapolation beyond the matched points, not a "
        "measured match (see `examples/fig7_order_matching.py` for alpha'(np) to np = 50)."
        if n_crit < max(nps) and n_crit > max(nn)
        else ""
    )
    no_match = [f"np = {r['n_particles']}: {r['why']}" for r in fit_rows if r["alpha_match"] is None]
    crit_note += " No match: " + "; ".join(no_match) + "." if no_match else ""
    crit_note += (
        " **†**: the ratio is not final (the run reached its cap, 40 np + 100 "
        "contact times, still changing, or stopped); it is not drawn."
    )
    paper_rows = sorted(
        (r for r in fitted if r["law"] == "fractional paper b"), key=lambda r: r["n_particles"]
    )
    paper_note = (
        f" With the paper's exponent, alpha' = {A_paper:.4g} np^{PAPER_B} (through the "
        "np = 1 match), the ratios are "
        + ", ".join(
            f"np = {r['n_particles']}: {r['energy_ratio']:.4f} (event-driven "
            f"{ed[r['n_particles']]['energy_ratio']:.4f})"
            for r in paper_rows
        )
        + "."
    )
    return (
        "### Fig. 7: energy ratio of a touching column against np\n\n"
        "r = 1.5 mm, m = 1.414e-5 kg, -0.5 m/s, touching beads (the lowest touching the plate), "
        "no gravity. **Coefficients** for t_c = 1e-4 s and e = 0.949 from the reduced mass of "
        "each contact type: m/2 for two beads, m for a bead on the plate (Pournin et al. 2001); "
        "Kuwabara-Kono calibrated at 0.5 m/s; the fractional law (alpha = 0.026) uses the "
        "linear k and c. Event-driven reference: sequential binary collisions from the plate "
        "upwards (`fode.scenes.event_driven`)"
        + (f"; inelastic collapse detected for np = {collapse}" if collapse else "")
        + ". "
        "**Finality**: a run ends when every bead separates for good, or when its ratio has "
        f"settled (changed by at most {paper.RATIO_TOL / 4:g} over the last doubling of the "
        f"run time: final to {paper.RATIO_TOL:g} for tails decaying at least like t^-1/2), "
        "at most 40 np + 100 contact times.\n\n"
        f"**Fitted order**: alpha'(np) matching the event-driven ratio at np = "
        f"{list(fit_nps)}: "
        + ", ".join(f"{r['alpha_match']:.4f}" if r["alpha_match"] else "none" for r in fit_rows)
        + f"; least squares gives alpha' = {A:.4g} np^{b:.3f}, **b = {b:.3f}** "
        "(the paper reports b ~ 0.468)."
        + crit_note
        + paper_note
        + "\n\n"
        + "\n".join(table)
        + f"\n\n![Fig. 7](fig7_energy_ratio.png)\n\nMD cost: {len(sims)} runs, "
        f"{csteps} contact-steps, {cost:.1f} s of worker time "
        f"({1e6 * cost / max(csteps, 1):.1f} us per contact-step). "
        "Data: `fig7_energy_ratio.csv/json`, `fig7_order_fit.csv/json`.\n"
    )


def _json_rows(path: Path) -> tuple[list[dict], dict]:
    import json

    if not path.exists():
        return [], {}
    data = json.loads(path.read_text())
    return data.get("rows", []), data.get("meta", {})


def reproduction_table(out_dir: Path) -> str:
    """Claim-by-claim table (claim, paper, fode, verdict, command) from the data files that
    the figure functions wrote into ``out_dir``."""
    out_dir = Path(out_dir)
    rows = []
    st, _ = _json_rows(out_dir / "fig3_4_stack.json")
    hi = [r for r in st if r["alpha"] == max((q["alpha"] for q in st), default=None)]
    if hi:
        warned = any(r.get("warnings") for r in hi)
        rows.append(
            (
                "Figs. 3/4: at alpha = 0.9 the trajectories tend to constant values",
                "beads come to rest",
                "the stack creeps into the plate (z ~ t^alpha); "
                + ("overlaps exceed r/2" if warned else "no rest within t_end"),
                "differs",
                "python examples/fig3_4_stack.py",
            )
        )
    c5, _ = _json_rows(out_dir / "fig5_contacts.json")
    if c5:
        broke = any(c["order"] == 0.45 and c["t_off"] is not None for c in c5)
        rows.append(
            (
                "Fig. 5: the third, faster impact (low order) breaks the cohesive pair",
                "pair separates",
                "pair separates" if broke else "pair stays bonded",
                "reproduced" if broke else "differs",
                "python examples/fig5_switching_order.py",
            )
        )
    f6, _ = _json_rows(out_dir / "fig6_planar.json")
    if f6:
        lo = min(f6, key=lambda r: r["alpha"])
        top = max(f6, key=lambda r: r["alpha"])
        ok = top["n_one_body"] > lo["n_one_body"]
        rows.append(
            (
                "Fig. 6: at high alpha discs move as one body",
                "clusters at high alpha",
                f"one-body contacts: {lo['n_one_body']} at alpha "
                f"{lo['alpha']:g}, {top['n_one_body']} at {top['alpha']:g}",
                "reproduced" if ok else "differs",
                "python examples/fig6_2d.py",
            )
        )
    f7, meta = _json_rows(out_dir / "fig7_energy_ratio.json")
    if f7:
        nmax = max(r["n_particles"] for r in f7)
        get = {(r["law"], r["n_particles"]): r for r in f7}
        fr, wb = get.get(("fractional", nmax)), get.get(("walton-braun", nmax))
        if fr and wb:
            nps = sorted(
                n
                for (law, n) in get
                if law == "fractional" and ("walton-braun", n) in get and get[(law, n)].get("final", True)
            )
            diff = {
                n: abs(get[("fractional", n)]["energy_ratio"] - get[("walton-braun", n)]["energy_ratio"])
                for n in nps
            }
            close = [n for n in nps if all(diff[m] < 0.02 for m in nps if m <= n)]
            n_close = close[-1] if close else None
            verdict = (
                "reproduced"
                if n_close == nps[-1]
                else (f"reproduced to np = {n_close}, differs beyond" if n_close else "differs")
            )
            rows.append(
                (
                    "Fig. 7: fractional alpha = 0.026 behaves like the hysteretic law",
                    "curves close",
                    (f"within 0.02 to np = {n_close}; " if n_close else "")
                    + f"np = {nmax}: {fr['energy_ratio']:.4f} vs Walton-Braun {wb['energy_ratio']:.4f}",
                    verdict,
                    "python examples/fig7_energy_ratio.py",
                )
            )
        fit = meta.get("fit", {})
        if fit:
            b = fit["b"]
            rows.append(
                (
                    "Fig. 7: alpha' ~ np^0.468",
                    "b = 0.468",
                    f"b = {b:.3f} over np = {[q['n_particles'] for q in fit['points']]}; "
                    "local slope not constant (see examples/fig7_order_matching.py)",
                    "reproduced" if abs(b - 0.468) < 0.05 else "differs",
                    "python examples/fig7_order_matching.py",
                )
            )
    if not rows:
        return ""
    lines = ["| claim | paper | fode | verdict | command |", "|---|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | **{d}** | `{e}` |" for a, b, c, d, e in rows]
    return "### Reproducing the paper (from the runs above)\n\n" + "\n".join(lines) + "\n"


def report_section(out_dir: Path, quick: bool) -> str:
    """All of Figs. 3-7 into ``out_dir``; returns the Markdown of the section."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    workers = 2
    if quick:
        parts = [
            fig3_4(out_dir, alphas=(0.01, 0.9), t_end=0.12, steps_per_contact=20, workers=workers),
            fig5(out_dir, t_end=0.08, steps_per_contact=20),
            fig6(out_dir, alphas=(0.01, 0.9), t_end=0.15, steps_per_contact=20, workers=workers),
            fig7(out_dir, nps=(1, 2, 3, 5), fit_nps=(1, 2, 4), steps_per_contact=20, workers=workers),
        ]
        head = "_Quick mode: two orders per figure, short runs, np <= 5, coarse steps (t_c/20)._\n\n"
    else:
        parts = [
            fig3_4(out_dir, workers=workers),
            fig5(out_dir),
            fig6(out_dir, workers=workers),
            fig7(out_dir, workers=workers),
        ]
        head = ""
    return head + "\n".join(parts) + "\n" + reproduction_table(out_dir)
