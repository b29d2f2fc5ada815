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

__all__ = [
    "report_section",
    "trajectory_task",
    "fig3_4",
    "fig5",
    "fig6",
    "fig7",
    "order_matching",
    "plot_fig7",
    "step_check",
    "alpha_sweep",
]

STACK_ALPHAS = (0.01, 0.3, 0.6, 0.9)
#: the paper's exponent of alpha' ~ np^b
PAPER_B = 0.468
PLANAR_ALPHAS = (0.01, 0.3, 0.6, 0.9)
#: Fig. 7: column lengths of the laws' curves
FIG7_NPS = (1, 2, 3, 5, 8, 12, 18, 25, 35, 50)
#: Fig. 7: column lengths at which alpha'(np) is matched, overlap release (the paper's)
FIG7_MATCH_NPS = (1, 2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 25, 30, 35, 40, 45, 50)
#: Fig. 7: column lengths at which alpha'(np) is matched with force release
FIG7_FORCE_NPS = (1, 2, 5, 12, 25, 40, 50)
#: the upper end of the order bracket of a match: below the critical order 0.4009 with
#: overlap release (above it an unloaded contact never releases); with force release every
#: order below 1 releases
MATCH_HI = {"overlap": 0.4, "force": 0.9}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def first_cascade_end(contacts) -> float | None:
    """End of the first cascade: the first time after the first onset at which no contact is
    active (``None`` when a contact of the first cascade never releases)."""
    intervals = sorted(((c.t_on, c.t_off) for c in contacts), key=lambda iv: iv[0])
    if not intervals:
        return None
    end = intervals[0][1]
    for on, off in intervals[1:]:
        if end is None or on > end:
            break
        end = None if off is None else max(end, off)
    return end


def trajectory_task(
    kind: str,
    alpha: float = 0.3,
    gap: float = 0.0,
    t_end: float = 0.25,
    steps_per_contact: int = 50,
    record_every: int = 4,
    order_scope: str = "cluster",
) -> dict:
    """Simulate one paper scene (``kind``: "stack", "switching", "planar"); picklable.

    Besides the trajectories: ``v_after_first_cascade``, every velocity at the end of the first
    cascade (:func:`first_cascade_end`; the recorded sample after it, taken back to that time
    by the free flight under gravity)."""
    from fode.scenes.simulate import binary_contact_time, simulate

    if kind == "stack":
        scene = paper.stack_scene(alpha, gap)
    elif kind == "switching":
        scene = paper.switching_scene(order_scope=order_scope)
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
    t_cascade = first_cascade_end(res.contacts)
    v_cascade = None
    if t_cascade is not None and t_cascade < res.t[-1]:
        k = int(np.searchsorted(res.t, t_cascade))
        gravity = np.asarray(scene.gravity, float)
        v_cascade = (res.v[k] - gravity * (res.t[k] - t_cascade)).tolist()
    return {
        "t": res.t.tolist(),
        "x": res.x.tolist(),
        "v_final": res.v[-1].tolist(),
        "t_first_cascade": t_cascade,
        "v_after_first_cascade": v_cascade,
        "order_scope": scene.order_scope,
        "contacts": contacts,
        "radii": scene.radii.tolist(),
        **res.summary(),
    }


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


def _gap_text(gap: float) -> str:
    """``5e-4 m`` / ``0 m``: a gap as the paper writes it."""
    if gap == 0:
        return "0 m"
    mantissa, exponent = f"{gap:.0e}".split("e")
    return f"{mantissa}e{int(exponent)} m"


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
        | {
            "n_releases": sum(c["t_off"] is not None for c in r["contacts"]),
            "x_final": [p[0] for p in r["x"][-1]],
            "v_final_mean": float(np.mean(np.asarray(r["v_final"])[:, 0])),
            "max_overlap_over_r": max((c["max_overlap"] / 0.01 for c in r["contacts"]), default=0.0),
        }
        for r in rows
    ]
    write_results(summary, out_dir, "fig3_4_stack")
    by = {(r["alpha"], r["gap"]): r for r in summary}
    worst = max(r["residual_relative"] for r in rows)
    hi = [r for r in rows if r["alpha"] == max(alphas)]
    note = ""
    if hi:  # one note for the highest order, the numbers of each gap in it
        per_gap = []
        for r in hi:
            v = np.asarray(r["v_final"])[:, 0]
            n_released = sum(c["t_off"] is not None for c in r["contacts"])
            spread = float(np.max(np.abs(v - v.mean())))
            released = "no contact releases" if n_released == 0 else f"{n_released} contact(s) release"
            per_gap.append(
                f"l_j = {_gap_text(r['gap'])}: {released}, bead velocities within {spread:.2g} m/s "
                f"of the cluster's {v.mean():.3g} m/s"
            )
        note += (
            f" At alpha = {hi[0]['alpha']:g} the beads end clustered but the cluster still moves "
            f"({'; '.join(per_gap)}): under the constant load of the stack the fractional plate "
            "contact creeps (z ~ t^alpha, the springpot's creep), so the cluster sinks slowly into "
            "the plate instead of coming to rest."
        )
        outside = [r for r in hi if r["warnings"]]
        if outside:
            ratios = ", ".join(
                f"{max(c['max_overlap'] / 0.01 for c in r['contacts']):.2g} x the radius "
                f"({len(r['warnings'])} contacts above half the radius) with l_j = {_gap_text(r['gap'])}"
                for r in outside
            )
            note += (
                f" **Outside the model's range:** overlaps grow to {ratios} (`SceneResult.warnings`), "
                "so beads interpenetrate and non-neighbours touch. The paper's trajectories 'tend "
                "to constant values'; with this law under a steady load no equilibrium exists for "
                "alpha > 0."
            )
    lo = min(alphas)
    gapped, touching = by.get((lo, 5e-4)), by.get((lo, 0.0))
    if gapped and touching and gapped["v_after_first_cascade"] and touching["v_after_first_cascade"]:
        vg = [v[0] for v in gapped["v_after_first_cascade"]]
        vt = [v[0] for v in touching["v_after_first_cascade"]]
        note += (
            f" At alpha = {lo:g}, after the first cascade (every contact released), the top bead "
            f"moves up at {vt[-1]:.3f} m/s with l_j = 0 against {vg[-1]:.3f} m/s with l_j = 5e-4 m, "
            f"the bottom bead at {vt[0]:.3f} against {vg[0]:.3f} m/s."
        )
    hi_a = max(alphas)
    if (hi_a, 5e-4) in by and (hi_a, 0.0) in by and lo != hi_a:

        def shift(a: float) -> float:
            xg, xt = np.asarray(by[(a, 5e-4)]["x_final"]), np.asarray(by[(a, 0.0)]["x_final"])
            return float(np.max(np.abs(xg - xt)))

        note += (
            f" Influence of l_j on the final positions (largest difference between Fig. 3 and "
            f"Fig. 4 at t_end): {shift(hi_a) * 1e3:.3g} mm at alpha = {hi_a:g}, "
            f"{shift(lo) * 1e3:.3g} mm at alpha = {lo:g} (r = 10 mm)."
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
    ax.set_title(
        "(a) centres; gravity removed: free flight is a straight line;\nshaded: the time window of (b)",
        fontsize=9,
    )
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
    # the window of the events (onsets, order switches, releases) with a margin on each side
    events = [c["t_on"] for c in row["contacts"]]
    events += [c["t_off"] for c in row["contacts"] if c["t_off"] is not None]
    events += [ts for c in row["contacts"] for ts, _ in c.get("order_changes") or []]
    if events:
        margin = 0.25 * (max(events) - min(events)) + 1e-3
        ax2.set_xlim(max(0.0, min(events) - margin), min(float(t[-1]), max(events) + margin))
        ax.axvspan(*ax2.get_xlim(), color="0.92", lw=0, zorder=0)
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


def pair_breaks(contacts: list[dict]) -> bool:
    """Whether a contact that started cohesive (order 0.45, the slow first impact) releases."""
    return any(c["order"] == 0.45 and c["t_off"] is not None for c in contacts)


def fig5(
    out_dir: Path,
    t_end: float = 0.12,
    steps_per_contact: int = 50,
    workers: int | None = None,
    scheduler: str | None = None,
) -> str:
    """Fig. 5: three beads, alpha chosen at each onset from the impact velocity; the order set
    at the third impact applied to the touching cluster (``order_scope="cluster"``, drawn) and,
    for contrast, to the new contact only (``"contact"``, data only)."""
    out_dir = Path(out_dir)
    row, row_contact = _sweep(
        [
            {
                "kind": "switching",
                "t_end": t_end,
                "steps_per_contact": steps_per_contact,
                "order_scope": scope,
            }
            for scope in ("cluster", "contact")
        ],
        trajectory_task,
        workers,
        scheduler,
        "Fig. 5",
    )
    _plot_fig5(row, out_dir / "fig5_switching.png")
    write_results(row["contacts"], out_dir, "fig5_contacts")
    write_results(row_contact["contacts"], out_dir, "fig5_contacts_contact_scope")

    def changes(c):
        ch = c.get("order_changes") or []
        return "".join(f", switched to alpha {a:g} at {t:.4f} s" for t, a in ch)

    desc = "; ".join(
        f"{c['pair']}: onset {c['t_on']:.4f} s at {c['impact_velocity']:.3f} m/s, "
        f"alpha {c['order']:g}{changes(c)}, "
        + ("never releases" if c["t_off"] is None else f"releases {c['t_off']:.4f} s")
        for c in row["contacts"]
    )
    broke = pair_breaks(row["contacts"])
    broke_contact = pair_breaks(row_contact["contacts"])
    verdict = (
        "the order set by the third bead's impact (0.05) applies to the whole touching "
        'cluster (`order_scope = "cluster"`): the cohesive pair\'s contact keeps its '
        "memory from its own onset, re-read at the new order, and the pair breaks, as "
        "in the paper"
        if broke
        else "the cohesive 0.45 pair does not break when the third bead strikes it"
    ) + (
        '; with `order_scope = "contact"` (each contact keeps its onset order) the pair '
        + ("breaks too" if broke_contact else "stays bonded")
        + " (`fig5_contacts_contact_scope.csv`)"
    )
    return (
        "### Fig. 5: order switching with the impact energy\n\n"
        "Three beads (r = 0.01 m, m = 0.0042 kg, k = 5000 N/m, c = 0.4 kg/s) fall in one "
        "line under gravity (initial heights and speeds in `fode.scenes.paper.switching_scene`)."
        f" Contacts: {desc}. Here {verdict}.\n\n![Fig. 5](fig5_switching.png)\n\n"
        "Data: `fig5_contacts.csv`.\n"
    )


def contact_path_fraction(row: dict) -> float:
    """Share of the discs' total path length travelled while in a contact: between contacts
    (no gravity) a path is a straight line, so a share near 0 means straight trajectories
    joined by kinks, the paper's "linear trajectories"; a long contact bends the path."""
    t = np.asarray(row["t"])
    x = np.asarray(row["x"])
    step = np.linalg.norm(np.diff(x, axis=0), axis=2)  # (samples - 1, discs)
    mid = 0.5 * (t[1:] + t[:-1])
    in_contact = np.zeros_like(step, dtype=bool)
    for c in row["contacts"]:
        t_off = c["t_off"] if c["t_off"] is not None else t[-1]
        sel = (mid >= c["t_on"]) & (mid <= t_off)
        for p in (c["i"], c["j"]):
            in_contact[sel, p] = True
    total = float(step.sum())
    return float(step[in_contact].sum()) / total if total > 0 else 0.0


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
        "Fig. 6: four discs in 2-D, disc 1 at (0, -0.4) m/s onto three at rest, no gravity; "
        "initial positions chosen by fode (the paper gives none)",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1 - 1.9 / fig.get_figwidth(), 1))
    save_figure(fig, out_dir / "fig6_planar.png", dpi=110)
    plt.close(fig)
    summary = [
        {k: v for k, v in r.items() if k not in ("t", "x", "contacts", "radii", "v_final")}
        | {
            "n_one_body": sum(c["one_body"] for c in r["contacts"]),
            "n_contacts": len(r["contacts"]),
            "contact_path_fraction": contact_path_fraction(r),
        }
        for r in rows
    ]
    write_results(summary, out_dir, "fig6_planar")
    counts = ", ".join(
        f"alpha {r['alpha']:g}: {s['n_one_body']} of {len(r['contacts'])}"
        for r, s in zip(rows, summary, strict=False)
    )
    bent = ", ".join(f"alpha {s['alpha']:g}: {s['contact_path_fraction']:.3f}" for s in summary)
    return (
        "### Fig. 6: four discs in 2-D\n\n"
        "Radii (0.012, 0.01, 0.007, 0.005) m, masses (7.24, 4.19, 1.44, 0.52) g, k = 5000 N/m, "
        "c = 0.1 kg/s, disc 1 at (0, -0.4) m/s; **initial centres chosen by fode** (the paper "
        f"gives none): {paper.PLANAR_POSITIONS} m (disc 1 strikes disc 2 off-centre, which "
        "drives discs 3 and 4), no gravity. A contact counts as 'one body' when it lasts more "
        f"than twice the binary contact time of its pair. Contacts moving as one body: {counts}. "
        "Share of the path length travelled in contact (where a path can bend; 0: straight "
        f"lines joined by kinks): {bent}.\n\n"
        "![Fig. 6](fig6_planar.png)\n\nData: `fig6_planar.csv`.\n"
    )


def _match_task(
    n_particles: int,
    target: float,
    steps_per_contact: int = 25,
    check_steps: int | None = None,
    rtol: float | None = None,
    guess: float | None = None,
    release: str = "overlap",
) -> dict:
    """alpha'(np) by :func:`paper.matching_order` (orders in [0.001, MATCH_HI[release]]), then
    the ratio at alpha' with the matching step and with ``check_steps`` (step convergence);
    with ``rtol`` the runs are error-controlled and the check run uses ``rtol / 10``.
    Picklable."""
    hi = MATCH_HI[release]
    kw = {"steps_per_contact": steps_per_contact, "rtol": rtol, "release": release}
    try:
        a = paper.matching_order(n_particles, target, hi=hi, xtol=2e-4, guess=guess, **kw)
    except paper.NotFinal as exc:
        return {"alpha_match": None, "release": release, "why": f"a run was not final: {exc}"}
    except paper.NoMatch as exc:  # the search has already run alpha = hi when it ended there
        at_hi = exc.ratios.get(hi)
        if at_hi is None:
            at_hi = paper.fig7_point("fractional", n_particles, alpha=hi, **kw)["energy_ratio"]
        return {
            "alpha_match": None,
            "release": release,
            f"ratio_at_{hi:g}": at_hi,
            "ratio_at_hi": at_hi,
            "hi": hi,
            "why": (
                f"no order below {hi:g} gives the target: at alpha = {hi:g} the ratio is "
                f"{at_hi:.4g} > {target:.4g}"
            ),
        }
    r1 = paper.fig7_point("fractional", n_particles, alpha=a, **kw)
    out = {
        "alpha_match": a,
        "release": release,
        "ratio": r1["energy_ratio"],
        "finality": r1["finality"],
        "n_steps": r1.get("n_steps"),
        "wall_time_s": r1.get("wall_time_s"),
    }
    if check_steps or rtol is not None:
        check = {"steps_per_contact": check_steps or 2 * steps_per_contact, "release": release}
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
    release: str = "overlap",
) -> tuple[list[dict], str]:
    """The alpha'(np) table: matches, local slopes, b over several fit ranges, no-match points
    and the step check (each match re-run at twice the steps); writes
    ``fig7_order_matching.csv/json`` (``release="force"``: ``fig7_order_matching_force``).
    ``rtol``: error-controlled runs (the check at ``rtol / 10``); ``guesses``: ``{np: alpha}``
    starting brackets for :func:`paper.matching_order`."""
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
            "release": release,
        }
        for n in sorted(nps, reverse=True)
    ]
    rows = sorted(
        _sweep(tasks, _match_task, workers, scheduler, f"alpha'(np), {release} release"),
        key=lambda r: r["n_particles"],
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
    name = "fig7_order_matching" + ("" if release == "overlap" else f"_{release}")
    meta = {
        "fits": fits,
        "targets": ed,
        "release": release,
        "hi": MATCH_HI[release],
        "steps_per_contact": steps_per_contact,
        "check_steps": 2 * steps_per_contact,
        "rtol": rtol,
    }
    write_results(rows, out_dir, name, meta=meta)
    lines = [
        f"alpha'(np), release = {release} (orders searched in [0.001, {MATCH_HI[release]:g}]):",
        "",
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


def step_check(steps=(25, 50, 100, 200), alphas=(0.026, 0.2)) -> list[dict]:
    """Step error of a Fig. 7 energy ratio, measured on the one-bead column (a bead touching
    the plate): its ratio is exactly e^2 of the bead-plate law, closed form for the linear and
    Walton-Braun laws, the Mittag-Leffler rebound (:func:`fode.contact.analytic.fractional_rebound`)
    for the fractional law at each alpha. Rows: law, alpha, steps per contact, ratio, exact,
    error."""
    from fode.contact.analytic import fractional_rebound

    m, v = paper.FIG7["mass"], paper.FIG7["velocity"]
    cases: list[tuple[str, float | None, float]] = []
    for law in ("linear", "walton-braun"):
        plate_law = paper.column_laws(law)[1]
        cases.append((law, None, plate_law.restitution(m) ** 2))
    for a in alphas:
        plate_law = paper.column_laws("fractional", a)[1]
        e = fractional_rebound(plate_law.k, plate_law.c, a, m, abs(v)).restitution
        cases.append(("fractional", a, e**2))
    rows = []
    for law, a, exact in cases:
        for n in steps:
            r = paper.fig7_point(law, 1, alpha=a, steps_per_contact=n)
            rows.append(
                {
                    "law": law,
                    "alpha": a,
                    "steps_per_contact": n,
                    "ratio": r["energy_ratio"],
                    "exact": exact,
                    "error": abs(r["energy_ratio"] - exact),
                }
            )
    return rows


def alpha_sweep(n_particles: int, alphas, steps_per_contact: int, workers=None, scheduler=None) -> list[dict]:
    """The fractional column of ``n_particles`` at several fixed orders (the paper: "when we
    increase alpha, energy dissipation is increased too")."""
    tasks = [
        {"law": "fractional", "n_particles": n_particles, "alpha": a, "steps_per_contact": steps_per_contact}
        for a in alphas
    ]
    rows = _sweep(tasks, paper.fig7_point, workers, scheduler, "Fig. 7 alpha sweep")
    return [{"alpha": a, **r} for a, r in zip(alphas, rows, strict=True)]


def _law_label(law: str, alpha: float | None) -> str:
    return law if alpha is None else f"{law} alpha = {alpha:g}"


def _log_ticks(lo: float, hi: float) -> list[float]:
    """Labels for a log axis over [lo, hi] that cannot collide: the decades where it spans
    more than one, else 1-2-5 steps, else tenths of the decade."""
    k0, k1 = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
    for subs in ((1.0,), (1.0, 2.0, 5.0), tuple(range(1, 10))):
        ticks = [m * 10.0**k for k in range(k0, k1 + 1) for m in subs if lo <= m * 10.0**k <= hi]
        if len(ticks) >= 3:
            return ticks if len(ticks) <= 9 else ticks[:: math.ceil(len(ticks) / 9)]
    return ticks


def _log_axis(axis, ticks=None) -> None:
    """A log axis labelled at ``ticks`` only (plain numbers, no minor labels to collide);
    ``None``: :func:`_log_ticks` of the current view."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    if ticks is None:
        ticks = _log_ticks(*sorted(axis.get_view_interval()))
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def _plot_fig7(
    path: Path, all_rows, laws, A, b, A_paper, match, force, a_crit, step_note: str, step_errors: dict
) -> None:
    """(a) energy ratio against np, every law, log scale; (b) the contact laws on a linear
    scale; (c) alpha'(np), overlap and force release, with the no-match columns and the
    critical order; (d) local slopes of alpha'(np)."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(12.0, 9.0))
    (ax, axl), (ax2, ax3) = axes
    markers = {
        "event-driven": "s",
        "linear": "o",
        "kuwabara-kono": "^",
        "walton-braun": "v",
        "fractional": "D",
        "fractional A np^b": "*",
        "fractional paper b": "P",
    }
    colors = {law: f"C{k}" for k, law in enumerate(["linear", "kuwabara-kono", "walton-braun", "fractional"])}
    colors |= {"event-driven": "k", "fractional A np^b": "C4", "fractional paper b": "C5"}
    nmax = max(r["n_particles"] for r in all_rows)
    for law in ["event-driven", *laws, "fractional A np^b", "fractional paper b"]:
        # columns whose ratio is not final (see paper.SettledRatio) are not drawn
        sel = sorted(
            (r for r in all_rows if r["law"] == law and r.get("final", True)), key=lambda r: r["n_particles"]
        )
        if not sel:
            continue
        label = law if law != "fractional" else f"fractional alpha = {paper.FIG7['alpha']}"
        if law == "fractional A np^b":
            label = f"fractional, fitted alpha' = {A:.3g} np^{b:.3f}"
        if law == "fractional paper b":
            label = f"fractional, paper's alpha' = {A_paper:.3g} np^{PAPER_B}"
        kw = {"marker": markers.get(law, "."), "ms": 4, "lw": 1, "label": label, "color": colors.get(law)}
        n_sel = [r["n_particles"] for r in sel]
        e_sel = [r["energy_ratio"] for r in sel]
        ax.loglog(n_sel, e_sel, **kw)
        if law in laws:
            # error bars: the law's step error measured on one bead (:func:`step_check`)
            axl.errorbar(n_sel, e_sel, yerr=step_errors.get(law, 0.0), capsize=2, elinewidth=0.8, **kw)
    ticks_n = [n for n in (1, 2, 5, 10, 20, 50) if n <= nmax]
    ax.set_ylabel("energy ratio E_kin(final) / E_kin(0)")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("(a) energy ratio of a touching column hitting a plate (final values)", fontsize=9)
    axl.set_ylabel("energy ratio (linear scale)")
    axl.legend(fontsize=7, loc="best")
    axl.set_title("(b) the contact laws of (a) on a linear scale; error bars: step error", fontsize=9)
    for a_ in (ax, axl, ax2, ax3):
        a_.set_xscale("log")
        a_.set_xlabel("number of beads np")
        a_.grid(True, which="both", lw=0.3, alpha=0.5)
        _log_axis(a_.xaxis, ticks_n)
    _log_axis(ax.yaxis)
    # (c) alpha'(np)
    styles = {"overlap": ("o", "C3"), "force": ("s", "C0")}
    for release, rows in (("overlap", match), ("force", force)):
        if not rows:
            continue
        mk, col = styles[release]
        ok = [r for r in rows if r["alpha_match"] is not None]
        unfinal = [r for r in rows if r["alpha_match"] is None and "not final" in (r.get("why") or "")]
        none = [r for r in rows if r["alpha_match"] is None and r not in unfinal]
        if unfinal:
            ax2.plot(
                [r["n_particles"] for r in unfinal],
                [MATCH_HI[release]] * len(unfinal),
                "x",
                color=col,
                ms=7,
                label=f"no final ratio on the way ({release} release; a run still changing at its cap)",
            )
        ax2.plot(
            [r["n_particles"] for r in ok],
            [r["alpha_match"] for r in ok],
            mk + "-",
            color=col,
            ms=4,
            lw=0.8,
            label=f"alpha' matching the event-driven ratio, {release} release",
        )
        if none:
            ax2.plot(
                [r["n_particles"] for r in none],
                [MATCH_HI[release]] * len(none),
                "^",
                mfc="none",
                color=col,
                ms=7,
                label=f"no match below {MATCH_HI[release]:g} ({release} release)",
            )
        slopes = [r for r in ok if "local_slope" in r]
        if slopes:
            prev = {r["n_particles"]: q["n_particles"] for q, r in zip(ok, ok[1:], strict=False)}
            mids = [math.sqrt(r["n_particles"] * prev[r["n_particles"]]) for r in slopes]
            ax3.plot(
                mids, [r["local_slope"] for r in slopes], mk + "-", color=col, ms=4, lw=0.8, label=release
            )
    matched = [r for r in match if r["alpha_match"] is not None]
    if matched:
        nn = np.array([r["n_particles"] for r in matched], float)
        grid = np.geomspace(nn.min(), nn.max(), 50)  # the fit over its own data only
        ax2.plot(
            grid, A * grid**b, "-", color="C3", lw=0.6, alpha=0.6, label=f"least squares {A:.3g} np^{b:.3f}"
        )
    grid2 = np.geomspace(1, nmax, 50)
    ax2.plot(
        grid2,
        A_paper * grid2**PAPER_B,
        "--",
        color="C7",
        lw=1,
        label=f"paper's exponent: {A_paper:.3g} np^{PAPER_B}",
    )
    ax2.axhline(a_crit, color="k", lw=0.8, ls=":")
    ax2.text(
        1.05,
        a_crit * 1.04,
        f"critical order {a_crit:.4f}: one unloaded contact, overlap release (no release above)",
        fontsize=6.5,
    )
    ax2.set_yscale("log")
    ax2.set_ylim(0.015, 1.0)
    _log_axis(ax2.yaxis, [0.02, 0.05, 0.1, 0.2, 0.4, 0.9])
    ax2.set_ylabel("fractional order alpha'")
    ax2.legend(fontsize=6.5, loc="lower right")
    ax2.set_title("(c) order alpha'(np) giving the event-driven ratio", fontsize=9)
    ax3.axhline(PAPER_B, color="C7", ls="--", lw=1, label=f"paper: b = {PAPER_B}")
    ax3.set_ylabel("local slope d ln alpha' / d ln np")
    ax3.legend(fontsize=7, title="release", title_fontsize=7)
    ax3.set_title("(d) local slope of alpha'(np) between neighbouring matches", fontsize=9)
    fig.suptitle(
        "Fig. 7: touching column of np beads (r = 1.5 mm) at 0.5 m/s onto a plate, no gravity; "
        "t_c = 1e-4 s, e = 0.949",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.035, 1, 1))
    # the marker's half-height in (b), in data units: are the error bars visible at all?
    fig.canvas.draw()
    lo, hi = axl.get_ylim()
    half_marker = (4 / 2 / 72) * (hi - lo) / (axl.get_position().height * fig.get_figheight())
    worst = max(step_errors.values(), default=0.0)
    import textwrap

    fig.text(
        0.5,
        0.004,
        textwrap.fill(
            step_note
            + f"; largest {worst:.1e} is {'below' if worst < half_marker else 'above'} the marker's "
            f"half-height in (b), {half_marker:.1e}",
            190,
        ),
        ha="center",
        va="bottom",
        fontsize=7,
        color="0.2",
    )
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def plot_fig7(out_dir: Path, laws=paper.FIG7_LAWS) -> Path:
    """Draw ``fig7_energy_ratio.png`` from the data files that :func:`fig7` wrote into
    ``out_dir`` (``fig7_energy_ratio.json``, ``fig7_order_matching[_force].json``)."""
    import json

    out_dir = Path(out_dir)

    def load(name: str) -> tuple[list[dict], dict]:
        path = out_dir / f"{name}.json"
        if not path.exists():
            return [], {}
        data = json.loads(path.read_text())
        return data["rows"], data.get("meta", {})

    all_rows, meta = load("fig7_energy_ratio")
    match, _ = load("fig7_order_matching")
    force, _ = load("fig7_order_matching_force")
    steps = meta["steps_per_contact"]
    at_default = [r for r in meta["step_check"] if r["steps_per_contact"] == steps]
    step_note = (
        f"step error of a ratio at {steps} steps per contact (one bead on the plate against its "
        "exact e^2): "
        + ", ".join(f"{_law_label(r['law'], r['alpha'])} {r['error']:.1e}" for r in at_default)
        + " (Kuwabara-Kono: no closed-form e, no bar)"
    )
    # the error bar of each law in (b): its one-bead error (the fractional law's at Fig. 7's alpha)
    step_errors = {
        r["law"]: r["error"] for r in at_default if r["alpha"] is None or r["alpha"] == paper.FIG7["alpha"]
    }
    fit = meta["fit"]
    path = out_dir / "fig7_energy_ratio.png"
    _plot_fig7(
        path,
        all_rows,
        laws,
        fit["A"],
        fit["b"],
        fit["A_paper"],
        match,
        force,
        meta["critical_order"],
        step_note,
        step_errors,
    )
    return path


def fig7(
    out_dir: Path,
    nps=FIG7_NPS,
    match_nps=FIG7_MATCH_NPS,
    force_nps=FIG7_FORCE_NPS,
    laws=paper.FIG7_LAWS,
    steps_per_contact: int = 50,
    match_steps: int = 25,
    sweep_np: int = 5,
    sweep_alphas=(0.026, 0.1, 0.2, 0.3),
    check_steps=(25, 50, 100, 200),
    workers: int | None = None,
    scheduler: str | None = None,
    match_guesses: dict | None = None,
) -> str:
    """Fig. 7: energy ratio vs np for every law and the event-driven reference; alpha'(np)
    matched with overlap release (``match_nps``) and force release (``force_nps``) with local
    slopes, no-match columns and step check; the fractional law with the fitted order
    alpha' = A np^b and with the paper's exponent; the fractional column at several orders
    (``sweep_alphas`` at ``sweep_np``); the step error on the one-bead column (:func:`step_check`).
    ``match_guesses``: ``{np: alpha}`` starting brackets of the overlap-release matches (a
    bracket that misses is widened: the match does not depend on it)."""
    out_dir = Path(out_dir)
    from fode.contact.analytic import critical_alpha

    a_crit = critical_alpha()
    ed = {n: paper.fig7_point("event-driven", n) for n in sorted(set(nps) | set(match_nps))}
    tasks = [
        {"law": law, "n_particles": n, "steps_per_contact": steps_per_contact}
        for n in sorted(nps, reverse=True)
        for law in laws
    ]
    rows = _sweep(tasks, paper.fig7_point, workers, scheduler, "Fig. 7 laws")
    match, match_text = order_matching(
        out_dir, match_nps, match_steps, workers, scheduler, guesses=match_guesses
    )

    # the force-release search starts from the overlap-release match of the nearest column
    # (or the overlap bound where none matched): runs at high orders settle slowly and may not
    # be final within the cap, so the bracket grows from there only as far as needed
    def force_guess(n: int) -> float:
        if not match:
            return MATCH_HI["overlap"]
        near = min(match, key=lambda r: abs(math.log(r["n_particles"] / n)))
        return near["alpha_match"] or MATCH_HI["overlap"]

    force, force_text = (
        order_matching(
            out_dir,
            force_nps,
            match_steps,
            workers,
            scheduler,
            release="force",
            guesses={n: force_guess(n) for n in force_nps},
        )
        if force_nps
        else ([], "")
    )
    matched = [r for r in match if r["alpha_match"] is not None]
    A, b = paper.fit_power_law([r["n_particles"] for r in matched], [r["alpha_match"] for r in matched])
    # the paper's exponent through the np = 1 match (alpha'(1) fixes A)
    A_paper = next((r["alpha_match"] for r in matched if r["n_particles"] == 1), A)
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
    sweep = alpha_sweep(sweep_np, sweep_alphas, steps_per_contact, workers, scheduler)
    # the figure's own step is always among the checked ones: its error bars and caption use it
    steps_rows = step_check(tuple(sorted({*check_steps, steps_per_contact})))
    fitted_all = fitted + above
    all_rows = [{"law": "event-driven", "n_particles": n, **ed[n]} for n in sorted(nps)] + sorted(
        rows + fitted_all, key=lambda r: (r["law"], r["n_particles"])
    )
    at_default = [r for r in steps_rows if r["steps_per_contact"] == steps_per_contact]
    worst = max(at_default, key=lambda r: r["error"]) if at_default else None
    meta = {
        "mass_note": "coefficients from t_c = 1e-4 s, e = 0.949 with the reduced mass of each "
        "pair type: m/2 for two beads, m for a bead on the plate",
        "fit": {
            "A": A,
            "b": b,
            "paper_b": PAPER_B,
            "A_paper": A_paper,
            "over": "every overlap-release match",
        },
        "critical_order": a_crit,
        "steps_per_contact": steps_per_contact,
        "step_check": steps_rows,
        "alpha_sweep": {"n_particles": sweep_np, "rows": sweep},
    }
    write_results(all_rows, out_dir, "fig7_energy_ratio", meta=meta)
    plot_fig7(out_dir, laws)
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
    steps_table = [
        "| law | alpha | steps per contact | ratio | exact e^2 | error |",
        "|---|---|---|---|---|---|",
    ] + [
        f"| {r['law']} | {'-' if r['alpha'] is None else format(r['alpha'], 'g')} | "
        f"{r['steps_per_contact']} | {r['ratio']:.6f} | {r['exact']:.6f} | {r['error']:.1e} |"
        for r in steps_rows
    ]
    collapse = [n for n in sorted(nps) if ed[n]["collapse"]]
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
    sweep_text = ", ".join(f"alpha = {r['alpha']:g}: {r['energy_ratio']:.4f}" for r in sweep)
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
        "at most 40 np + 100 contact times. **†**: not final (not drawn).\n\n"
        + "\n".join(table)
        + f"\n\n**Orders and dissipation**: the fractional column of np = {sweep_np} at fixed "
        f"orders: {sweep_text}.\n\n"
        f"**Fitted order** alpha'(np): Brent's method on the fixed order of every contact until "
        f"the column's final ratio equals the event-driven one. The **critical order "
        f"{a_crit:.4f}** is the order above which *one unloaded* contact never releases under "
        "*overlap* release (the paper's criterion): it caps the overlap-release search at 0.4; "
        "in a loaded column and under force release (the contact ends when its force reaches "
        "zero, Schwager & Poschel 2007) it is no bound, and the force-release search goes to "
        f"0.9. Least squares over every overlap-release match: alpha' = {A:.4g} np^{b:.3f} "
        f"(the paper reports b ~ {PAPER_B}).{paper_note}\n\n"
        + match_text
        + ("\n\n" + force_text if force_text else "")
        + f"\n\n**Step check**: one bead on the plate against its exact ratio e^2 "
        f"(`step_check`); the figure's runs use {steps_per_contact} steps per contact, the "
        f"matches {match_steps}"
        + (f" (largest error at {steps_per_contact}: {worst['error']:.1e})" if worst else "")
        + ".\n\n"
        + "\n".join(steps_table)
        + f"\n\n![Fig. 7](fig7_energy_ratio.png)\n\nMD cost of the laws' curves: {len(sims)} runs, "
        f"{csteps} contact-steps, {cost:.1f} s of worker time "
        f"({1e6 * cost / max(csteps, 1):.1f} us per contact-step). "
        "Data: `fig7_energy_ratio.csv/json`, `fig7_order_matching.csv/json`, "
        "`fig7_order_matching_force.csv/json`.\n"
    )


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
            fig7(
                out_dir,
                nps=(1, 2, 3, 5),
                match_nps=(1, 2, 4),
                force_nps=(1, 4),
                steps_per_contact=20,
                match_steps=20,
                sweep_np=2,
                sweep_alphas=(0.026, 0.2),
                check_steps=(20, 40),
                workers=workers,
            ),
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
    return head + "\n".join(parts) + "\n"
