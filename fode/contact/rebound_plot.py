"""Drawing rebound sweeps: e and t_c against a parameter, with contacts that never release
shown as such.

A contact above the critical order (or trapped under a load) never releases: it has no
restitution coefficient and no contact time. :func:`draw_sweep` gives such points their own
marker on the axes' edges and never joins them to a curve; :func:`draw_critical_order` draws
the critical order and shades the orders above it. Used by ``fode rebound --sweep``, the
report's rebound section and ``examples/rebound_sweep.py``.
"""

from __future__ import annotations

__all__ = ["TRAPPED_STYLE", "TRAPPED_LABEL", "draw_sweep", "draw_critical_order"]

#: how a contact that never releases is drawn in a sweep (e and t_c are undefined there)
TRAPPED_STYLE = {"marker": "x", "ls": "none", "color": "tab:red", "ms": 6, "mew": 1.5}
#: its legend entry
TRAPPED_LABEL = "never releases (trapped): no e, no t_c"


def draw_sweep(ax_e, ax_t, x, e, t_c, released, *, label: str, exact: bool = False, **style) -> None:
    """Draw one sweep of ``e`` and ``t_c`` (s) against ``x`` on two axes.

    Released points (``released[i]``) are drawn as points, or for ``exact`` as a line broken
    wherever the contact does not release; a contact that never releases has no e and no
    t_c, so it gets its own marker (:data:`TRAPPED_STYLE`) on the bottom edge of the e axes
    and the top edge of the t_c axes (t_c is infinite), never joined to the curve.
    """
    import numpy as np

    x = np.asarray(x, float)
    ok = np.asarray(released, bool)
    e_ok = np.where(ok, np.asarray([np.nan if v is None else v for v in e], float), np.nan)
    t_ok = np.where(ok, np.asarray([np.nan if v is None else v for v in t_c], float) * 1e3, np.nan)
    if exact:
        style = {"ls": "-", **style}
        ax_e.plot(x, e_ok, label=label, **style)
        ax_t.plot(x, t_ok, label=label, **style)
    else:
        style = {"marker": "o", "ms": 3, "ls": "none", **style}
        ax_e.plot(x[ok], e_ok[ok], label=label, **style)
        ax_t.plot(x[ok], t_ok[ok], label=label, **style)
    if not exact and not ok.all():
        for ax, y in ((ax_e, 0.0), (ax_t, 1.0)):  # on the axes' edges: off the value scale
            ax.plot(
                x[~ok],
                np.full(int((~ok).sum()), y),
                transform=ax.get_xaxis_transform(),
                label=TRAPPED_LABEL if TRAPPED_LABEL not in ax.get_legend_handles_labels()[1] else None,
                clip_on=False,
                **TRAPPED_STYLE,
            )


def draw_critical_order(axes, alpha_c: float, release: str = "") -> None:
    """A dashed vertical line at the critical order, the orders above it shaded (there the
    contact never releases; ``release`` names the criterion it holds for, if several are drawn)."""
    on = f" on {release}" if release else ""
    for ax in axes:
        ax.axvline(alpha_c, color="0.4", ls="--", lw=1, label=f"critical order {alpha_c:.4f}")
        ax.axvspan(alpha_c, ax.get_xlim()[1], color="0.9", zorder=0, label=f"orders without release{on}")
        ax.set_xlim(right=ax.get_xlim()[1])
