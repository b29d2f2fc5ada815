"""Log-log plot of convergence tables: error (or successive difference) against N, slopes annotated."""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from fode.outputs import save_figure
from fode.studies.convergence import ConvergenceTable

__all__ = ["plot_convergence"]

_STYLE = {"exact": ("-", "o"), "successive": ("--", "s"), "richardson": ("-.", "^"), "finest": (":", "D")}
_LEGEND = {
    "exact": "error vs exact",
    "successive": "|y_N - y_2N|",
    "richardson": "error vs Richardson",
    "finest": "error vs finer run",
}


def _ratio(t: ConvergenceTable) -> int:
    """The refinement factor r of a successive-differences table (row N is compared with rN)."""
    return int(t.against[0].split("=")[1]) // int(t.n_steps[0])


def _quantity(tables: list[ConvergenceTable]) -> str:
    norms = {t.norm for t in tables}
    where = "at T" if norms == {"final"} else ("max over the grid" if norms == {"max"} else "")
    refs = {t.reference for t in tables}
    ratios = {_ratio(t) for t in tables if t.reference == "successive"}
    rn = f"y_{ratios.pop()}N" if len(ratios) == 1 else "y_rN"
    if refs == {"successive"}:
        what = f"difference |y_N - {rn}|"
    elif "successive" in refs:
        what = f"error |y_N - y_ref| or difference |y_N - {rn}|"
    else:
        what = "error |y_N - y_ref|"
    return f"{what} {where}".strip()


def plot_convergence(tables: Iterable[ConvergenceTable], path: str | Path, title: str | None = None) -> Path:
    r"""Write a log-log PNG of every table's error against N, with the slopes annotated.

    Each line is labelled with its method, reference and the EOC of its two finest rows, also
    written beside its last point.

    Parameters
    ----------
    tables : iterable of ConvergenceTable
        At least one table (a :class:`~fode.studies.convergence.ConvergenceStudy` works too).
    path : str or pathlib.Path
        PNG file to write (overwritten).
    title : str, optional
        First title line (default: the first table's problem name).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        If ``tables`` is empty.

    Examples
    --------
    >>> import os, tempfile
    >>> from fode.studies.convergence import ConvergenceTable
    >>> from fode.studies.convergence_plot import plot_convergence
    >>> t = ConvergenceTable(method="demo", norm="final", n_steps=[10, 20, 40], h=[0.1, 0.05, 0.025],
    ...                      errors=[4e-3, 1e-3, 2.5e-4], times=[0.0, 0.0, 0.0])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = plot_convergence([t], os.path.join(d, "eoc.png"))
    ...     print(p.name, p.read_bytes()[:4] == b"\x89PNG")
    eoc.png True
    >>> plot_convergence([], "unused.png")
    Traceback (most recent call last):
        ...
    ValueError: tables must hold at least one ConvergenceTable
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    tables = list(tables)
    if not tables:
        raise ValueError("tables must hold at least one ConvergenceTable")
    path = Path(path)
    methods = list(dict.fromkeys(t.method for t in tables))
    colors = {m: plt.cm.tab10(i % 10) for i, m in enumerate(methods)}
    rows = math.ceil(len(tables) / (2 if len(tables) > 3 else 1))
    fig, ax = plt.subplots(figsize=(9.0, 5.2 + 0.2 * rows))
    several = len({t.problem for t in tables}) > 1
    labels = []  # (log10 y of the last point, text, colour): slope labels right of each line
    for t in tables:
        ls, marker = _STYLE[t.reference]
        n = t.n_steps.astype(float)
        e = t.errors
        keep = e > 0
        p = t.final_order
        slope = "n/a" if math.isnan(p) else f"{p:.2f}"
        legend = _LEGEND[t.reference]
        if t.reference == "successive":
            legend = f"|y_N - y_{_ratio(t)}N|"
        prefix = f"{t.problem}: " if several else ""
        ax.loglog(
            n[keep],
            e[keep],
            ls=ls,
            marker=marker,
            color=colors[t.method],
            lw=1.6,
            ms=5,
            label=f"{prefix}{t.method}, {legend}: EOC {slope}",
        )
        if keep.sum() >= 2 and not math.isnan(p):
            labels.append((float(n[keep][-1]), math.log10(e[keep][-1]), slope, colors[t.method]))
    n_all = np.unique(np.concatenate([t.n_steps for t in tables])).astype(float)
    ax.set_xlim(n_all[0] / 1.25, n_all[-1] * 1.9)
    if labels:  # beside each line's last point, spread vertically where they would overlap
        lo, hi = (math.log10(v) for v in ax.get_ylim())
        gap = 0.045 * (hi - lo)
        for x_end in sorted({x for x, *_ in labels}):
            column = sorted(lab[1:] for lab in labels if lab[0] == x_end)
            placed: list[float] = []
            for y, _, _ in column:
                placed.append(max(y, placed[-1] + gap) if placed else y)
            for (_, text, colour), y in zip(column, placed, strict=False):
                ax.text(
                    x_end * 1.12,
                    10**y,
                    text,
                    color=colour,
                    fontsize=8.5,
                    va="center",
                    bbox={"fc": "white", "ec": "none", "pad": 0.6, "alpha": 0.85},
                )
    ax.set_xlabel("N, number of steps on [t0, T] (h = (T - t0) / N)")
    ax.set_ylabel(_quantity(tables))
    norm_text = {"final": "at the final time T", "max": "max norm on the coarse grid"}
    head = title or (tables[0].problem or "convergence study")
    ax.set_title(
        f"{head}\n{norm_text.get(tables[0].norm, '')}; numbers beside the last points: EOC of the two finest rows",
        fontsize=10,
    )
    ax.grid(True, which="major", alpha=0.4)
    ax.grid(True, which="minor", axis="y", alpha=0.12)
    ax.set_xticks(n_all)
    ax.set_xticklabels([str(int(v)) for v in n_all])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.13),
        fontsize=8,
        frameon=False,
        ncol=2 if len(tables) > 3 else 1,
    )
    fig.tight_layout()
    save_figure(fig, path, dpi=130)
    plt.close(fig)
    return path
