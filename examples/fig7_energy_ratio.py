"""Paper Fig. 7: final energy ratio of a touching column hitting a plate against the number of
beads np, for the linear, Kuwabara-Kono, Walton-Braun and fractional laws and the event-driven
method, plus the fractional law with the order alpha' = A np^b fitted to the event-driven
curve and with the paper's exponent b = 0.468.

    python examples/fig7_energy_ratio.py [--nps 1,2,3,5,8,12,18,25,35,50] [--fit-nps 1,2,4,8,16]
                                         [--out DIR] [--workers N | --scheduler ADDRESS]

Writes fig7_energy_ratio.png, fig7_energy_ratio.csv/json and fig7_order_fit.csv/json into DIR.
"""

import json

from _common import add_out, out_dir, parser, report_written

from fode.reproduce.scenes import FIG7_FIT_NPS, FIG7_NPS, fig7
from fode.scenes.sweep import add_executor_arguments

p = parser(__doc__)
p.add_argument(
    "--nps",
    default=",".join(map(str, FIG7_NPS)),
    help="comma-separated column lengths np, one point per law each",
)
p.add_argument(
    "--fit-nps",
    default=",".join(map(str, FIG7_FIT_NPS)),
    help="comma-separated np at which the order alpha' is matched and fitted",
)
p.add_argument("--steps-per-contact", type=int, default=50, help="steps per binary contact time")
add_out(p)
add_executor_arguments(p)
args = p.parse_args()
out = out_dir(args)
fig7(
    out,
    nps=[int(n) for n in args.nps.split(",")],
    fit_nps=[int(n) for n in args.fit_nps.split(",")],
    steps_per_contact=args.steps_per_contact,
    workers=args.workers,
    scheduler=args.scheduler,
)
meta = json.loads((out / "fig7_energy_ratio.json").read_text())
rows = meta["rows"]
fit = meta["meta"]["fit"]
print(f"Fig. 7: fitted alpha' = {fit['A']:.4g} np^{fit['b']:.3f} (paper: b ~ 0.468)")
for law in sorted({r["law"] for r in rows}):
    sel = sorted((r for r in rows if r["law"] == law), key=lambda r: r["n_particles"])
    last = sel[-1]
    not_final = sum(1 for r in sel if not r.get("final", True))
    print(
        f"  {law}: np = {last['n_particles']}: ratio {last['energy_ratio']:.4f}"
        + (f" ({not_final} points not final)" if not_final else "")
    )
report_written(
    out,
    [
        "fig7_energy_ratio.png",
        "fig7_energy_ratio.csv",
        "fig7_energy_ratio.json",
        "fig7_order_fit.csv",
        "fig7_order_fit.json",
    ],
)
