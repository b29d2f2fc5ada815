"""Paper Figs. 3 and 4: four beads stacked over a plate under gravity, for several fractional
orders, with gaps of 5e-4 m between the beads (Fig. 3) and touching beads (Fig. 4).

    python examples/fig3_4_stack.py [--alphas 0.01,0.3,0.6,0.9] [--t-end 0.25] [--out DIR]
                                    [--workers N | --scheduler ADDRESS]

Writes fig3_stack.png, fig4_stack_touching.png and fig3_4_stack.csv/json into DIR.
"""

import csv

from _common import add_out, out_dir, parser, report_written

from fode.reproduce.scenes import STACK_ALPHAS, fig3_4
from fode.scenes.sweep import add_executor_arguments

p = parser(__doc__)
p.add_argument(
    "--alphas",
    default=",".join(map(str, STACK_ALPHAS)),
    help="comma-separated fractional orders, one panel each",
)
p.add_argument("--t-end", type=float, default=0.25, help="simulated time in seconds")
add_out(p)
add_executor_arguments(p)
args = p.parse_args()
out = out_dir(args)
fig3_4(
    out,
    alphas=[float(a) for a in args.alphas.split(",")],
    t_end=args.t_end,
    workers=args.workers,
    scheduler=args.scheduler,
)
print("Figs. 3/4: four beads over a plate")
with open(out / "fig3_4_stack.csv") as fh:
    for row in csv.DictReader(fh):
        print(
            f"  l_j = {float(row['gap']):g} m, alpha = {float(row['alpha']):g}: "
            f"{row['n_contacts']} contacts, {row['n_releases']} releases, energy residual "
            f"{float(row['residual_relative']):.2g}"
        )
report_written(out, ["fig3_stack.png", "fig4_stack_touching.png", "fig3_4_stack.csv", "fig3_4_stack.json"])
