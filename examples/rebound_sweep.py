"""Restitution coefficient and contact time of the fractional law against its order alpha,
numerical (fode.contact.rebound on fode.solve) against the exact Mittag-Leffler solution, for
both release criteria, and the critical order above which the contact never releases.

    python examples/rebound_sweep.py [--steps 2000] [--count 13] [--out DIR]

Writes rebound_sweep.png into DIR.

(The same sweep from the command line: ``fode rebound --law fractional --k 5000 --c 0.4
--mass 0.0042 --velocity 0.2 --sweep alpha=0:0.6:61``.)
"""

from __future__ import annotations

import numpy as np
from _common import add_out, out_dir, parser, report_written

from fode.contact.analytic import critical_alpha
from fode.reproduce.rebound import alpha_table


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--steps", type=int, default=2000, help="steps per contact-time scale")
    p.add_argument("--count", type=int, default=13, help="number of orders in [0, 0.6]")
    add_out(p)
    args = p.parse_args()
    out = out_dir(args)
    rows = alpha_table(np.linspace(0.0, 0.6, args.count), args.steps)
    print(f"critical order (release='overlap'): {critical_alpha():.10f}")
    print(
        f"{'alpha':>6} {'release':>8} {'e fode':>14} {'e exact':>14} {'rel.err':>9} "
        f"{'t_c fode':>12} {'t_c exact':>12} {'rel.err':>9}"
    )

    def f(x, spec):
        return "-".rjust(int(spec.split(".")[0])) if x is None else format(x, spec)

    def e_text(e, released):  # a contact that never releases has no restitution
        return format(e, "14.8f") if released else "none (trapped)"

    for r in rows:
        print(
            f"{r['alpha']:6.3f} {r['release']:>8} {e_text(r['e'], r['released'])} "
            f"{e_text(r['e_analytic'], r['released_analytic'])} {f(r['e_rel_err'], '9.1e')} "
            f"{f(r['t_c'], '12.8f')} {f(r['t_c_analytic'], '12.8f')} {f(r['t_c_rel_err'], '9.1e')}"
        )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fode.contact.rebound_plot import draw_critical_order, draw_sweep

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for release, mk, col in (("overlap", "o", "tab:blue"), ("force", "s", "tab:green")):
        sel = [r for r in rows if r["release"] == release]
        x = [r["alpha"] for r in sel]
        exact = ([r["e_analytic"] for r in sel], [r["t_c_analytic"] for r in sel])
        released = [r["released_analytic"] for r in sel]
        draw_sweep(a1, a2, x, *exact, released, label=f"exact, {release}", exact=True, color=col)
        draw_sweep(
            a1,
            a2,
            x,
            [r["e"] for r in sel],
            [r["t_c"] for r in sel],
            [r["released"] for r in sel],
            label=f"fode, {release}",
            marker=mk,
            ms=4,
            color=col,
            mfc="none",
        )
    if args.count > 1:
        draw_critical_order((a1, a2), critical_alpha(), release="overlap")
    a1.set_xlabel("alpha")
    a1.set_ylabel("restitution e")
    a1.legend(fontsize=7)
    a2.set_xlabel("alpha")
    a2.set_ylabel("contact time (ms)")
    a2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "rebound_sweep.png", dpi=110)
    report_written(out, ["rebound_sweep.png"])


if __name__ == "__main__":
    main()
