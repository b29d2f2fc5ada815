"""Plot a scene result: :func:`plot_scene` draws the trajectories of a
:class:`~fode.scenes.SceneResult` (2-D/3-D: the x-y plane; 1-D: x(t)) into a PNG, as
``fode run --plot`` does; :func:`format_time` writes a simulated time with a readable unit.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["plot_scene", "format_time"]


def format_time(t: float, scale: float | None = None) -> str:
    """A simulated time with a readable unit (s, ms or us, chosen from ``scale``)."""
    scale = abs(t) if scale is None else abs(scale)
    if scale >= 1.0:
        return f"{t:.3f} s"
    if scale >= 1e-3:
        return f"{t * 1e3:.2f} ms"
    return f"{t * 1e6:.2f} us"


def plot_scene(res, path: str | Path) -> Path:
    """Trajectories (2-D/3-D: the x-y plane; 1-D: x(t)), initial and final particles, the
    plates, the law in the title and the legend outside the data. The file is written
    atomically (:func:`fode.outputs.save_figure`); returns its path. A streamed run's
    states (``simulate(..., trajectory_dir=...)``) are read back from its folder first
    (:meth:`~fode.scenes.SceneResult.with_trajectory`, a ValueError if they cannot be)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from fode.outputs import save_figure
    from fode.scenes.summary import body_label

    res = res.with_trajectory()
    scene = res.scene
    n = scene.n_particles
    legend = n <= 12
    laws = f"particle law {scene.particle_law.name}"
    if scene.plate_law is not None:
        laws += f", plate law {scene.plate_law.name}"
    alphas = sorted({c.order for c in res.contacts if c.order is not None})
    if alphas:
        laws += ", alpha " + ", ".join(f"{a:g}" for a in alphas[:5])
    title = f"{scene.name}\n{laws}; t = 0 to {format_time(float(res.t[-1]))}"
    if scene.dim == 1:
        fig, ax = plt.subplots(figsize=(8.5 if legend else 7, 4.5))
        for p in range(n):
            ax.plot(res.t, res.x[:, p, 0] * 1e3, lw=1, label=body_label(scene, p))
        for j, pl in enumerate(scene.plates):
            ax.axhline(pl.point[0] * 1e3, color="k", lw=2)
            ax.annotate(
                body_label(scene, j, True),
                (res.t[-1], pl.point[0] * 1e3),
                xytext=(-4, 3),
                textcoords="offset points",
                ha="right",
                fontsize=7,
            )
        ax.set_xlabel("t [s]")
        ax.set_ylabel("centre position x [mm]")
    else:
        x = res.x[:, :, :2] * 1e3
        r = scene.radii * 1e3
        lo = np.min(x.reshape(-1, 2) - r.max(), axis=0)
        hi = np.max(x.reshape(-1, 2) + r.max(), axis=0)
        pts = scene.plate_points[:, :2] * 1e3 if scene.plates else np.zeros((0, 2))
        if len(pts):
            lo = np.minimum(lo, pts.min(axis=0))
            hi = np.maximum(hi, pts.max(axis=0))
        pad = 0.08 * max(hi - lo)
        lo, hi = lo - pad, hi + pad
        span = hi - lo
        aspect = span[1] / max(span[0], 1e-300)
        width = 6.5
        height = float(np.clip(width * aspect, 3.0, 8.0))
        fig, ax = plt.subplots(figsize=(width + (2.2 if legend else 0.0), height + 1.0))
        for p in range(n):
            (line,) = ax.plot(x[:, p, 0], x[:, p, 1], lw=0.9, label=body_label(scene, p))
            col = line.get_color()
            ax.add_patch(plt.Circle(x[0, p], r[p], fill=False, ls=":", color=col, lw=0.8))
            ax.add_patch(plt.Circle(x[-1, p], r[p], fill=False, color=col, lw=1.2))
        for j, pl in enumerate(scene.plates):
            p0 = np.asarray(pl.point[:2]) * 1e3
            nv = np.asarray(pl.normal[:2], float)
            tv = np.array([-nv[1], nv[0]])
            L = 2.0 * float(np.hypot(*span))
            seg = np.array([p0 - L * tv, p0 + L * tv])
            ax.plot(seg[:, 0], seg[:, 1], color="k", lw=2.2)
            back = seg - 0.015 * float(max(span)) * nv  # the solid side of the plate
            ax.fill(
                [seg[0, 0], seg[1, 0], back[1, 0], back[0, 0]],
                [seg[0, 1], seg[1, 1], back[1, 1], back[0, 1]],
                color="0.6",
                lw=0,
            )
            centre = 0.5 * (lo + hi)  # label where the plate passes closest to the centre
            q = centre - float(np.dot(centre - p0, nv)) * nv + 0.025 * float(max(span)) * nv
            angle = float(np.degrees(np.arctan2(tv[1], tv[0])))
            angle = angle - 180.0 if angle > 90.0 else (angle + 180.0 if angle < -90.0 else angle)
            ax.annotate(
                body_label(scene, j, True),
                q,
                fontsize=7,
                ha="center",
                va="center",
                rotation=angle,
                color="0.2",
            )
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        title += " (dotted: start, solid: end)"
    if legend:
        ax.legend(
            fontsize=7,
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            borderaxespad=0.0,
            title="bodies",
            title_fontsize=7,
        )
    ax.set_title(title, fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)
