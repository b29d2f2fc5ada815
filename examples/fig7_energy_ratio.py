"""Paper Fig. 7: final energy ratio of a touching column hitting a plate against the number of
beads np, for the linear, Kuwabara-Kono, Walton-Braun and fractional laws and the event-driven
method; the order alpha'(np) matching the event-driven ratio (overlap and force release, local
slopes, no-match columns, step check), the fractional law with alpha' = A np^b fitted to the
matches and with the paper's exponent b = 0.468, the column at several fixed orders and the
step error on one bead against its exact e^2.

    python examples/fig7_energy_ratio.py [--nps 1,2,3,5,8,12,18,25,35,50]
                                         [--match-nps 1,2,3,4,5,6,8,10,12,16,20,25,30,35,40,45,50]
                                         [--force-nps 1,2,5,12,25,40,50]
                                         [--out DIR] [--workers N | --scheduler ADDRESS]

Writes fig7_energy_ratio.png, fig7_energy_ratio.csv/json, fig7_order_matching.csv/json and
fig7_order_matching_force.csv/json into DIR.
"""

import json

from _common import add_out, out_dir, parser, report_written

from fode.reproduce.scenes import FIG7_FORCE_NPS, FIG7_MATCH_NPS, FIG7_NPS, fig7
from fode.scenes.sweep import add_executor_arguments

p = parser(__doc__)
p.add_argument(
    "--nps",
    default=",".join(map(str, FIG7_NPS)),
    help="comma-separated column lengths np, one point per law each",
)
p.add_argument(
    "--match-nps",
    default=",".join(map(str, FIG7_MATCH_NPS)),
    help="comma-separated np at which the order alpha' is matched (overlap release) and fitted",
)
p.add_argument(
    "--force-nps",
    default=",".join(map(str, FIG7_FORCE_NPS)),
    help="comma-separated np at which alpha' is matched with force release (empty: none)",
)
p.add_argument("--steps-per-contact", type=int, default=50, help="steps per binary contact time")
p.add_argument("--match-steps", type=int, default=25, help="steps per contact time of the matching runs")
add_out(p)
add_executor_arguments(p)
args = p.parse_args()
out = out_dir(args)
fig7(
    out,
    nps=[int(n) for n in args.nps.split(",")],
    match_nps=[int(n) for n in args.match_nps.split(",")],
    force_nps=[int(n) for n in args.force_nps.split(",") if n],
    steps_per_contact=args.steps_per_contact,
    match_steps=args.match_steps,
    workers=args.workers,
    scheduler=args.scheduler,
)
meta = json.loads((out / "fig7_energy_ratio.json").read_text())
rows = meta["rows"]
fit = meta["meta"]["fit"]
print(f"Fig. 7: alpha' = {fit['A']:.4g} np^{fit['b']:.3f} fitted to every match (paper: b ~ 0.468)")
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
        "fig7_order_matching.csv",
        "fig7_order_matching.json",
        "fig7_order_matching_force.csv",
        "fig7_order_matching_force.json",
    ],
)
