"""Paper Fig. 6: four discs in 2-D, the largest moving onto three at rest, for several
fractional orders; thick lines where discs move as one body.

    python examples/fig6_2d.py [--alphas 0.01,0.3,0.6,0.9] [--t-end 0.25] [--out DIR]
                               [--workers N | --scheduler ADDRESS]

Writes fig6_planar.png and fig6_planar.csv/json into DIR.
"""

import csv

from _common import add_out, out_dir, parser, report_written

from fode.reproduce.scenes import PLANAR_ALPHAS, fig6
from fode.scenes.sweep import add_executor_arguments

p = parser(__doc__)
p.add_argument(
    "--alphas",
    default=",".join(map(str, PLANAR_ALPHAS)),
    help="comma-separated fractional orders, one panel each",
)
p.add_argument("--t-end", type=float, default=0.25, help="simulated time in seconds")
add_out(p)
add_executor_arguments(p)
args = p.parse_args()
out = out_dir(args)
fig6(
    out,
    alphas=[float(a) for a in args.alphas.split(",")],
    t_end=args.t_end,
    workers=args.workers,
    scheduler=args.scheduler,
)
print("Fig. 6: four discs in 2-D")
with open(out / "fig6_planar.csv") as fh:
    for row in csv.DictReader(fh):
        print(
            f"  alpha = {float(row['alpha']):g}: {row['n_contacts']} contacts, "
            f"{row['n_one_body']} moving as one body"
        )
report_written(out, ["fig6_planar.png", "fig6_planar.csv", "fig6_planar.json"])
