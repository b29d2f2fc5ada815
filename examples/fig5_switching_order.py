"""Paper Fig. 5: three beads under gravity, the order of each contact chosen at its onset from
the impact velocity (0.45 below 0.5 m/s, 0.05 above); the third bead's order applies to the
touching cluster and breaks the cohesive pair.

    python examples/fig5_switching_order.py [--t-end 0.12] [--out DIR]

Writes fig5_switching.png and fig5_contacts.csv/json into DIR.
"""

import csv

from _common import add_out, out_dir, parser, report_written

from fode.reproduce.scenes import fig5

p = parser(__doc__)
p.add_argument("--t-end", type=float, default=0.12, help="simulated time in seconds")
add_out(p)
args = p.parse_args()
out = out_dir(args)
fig5(out, t_end=args.t_end)
print("Fig. 5: order switching with the impact velocity")
with open(out / "fig5_contacts.csv") as fh:
    for c in csv.DictReader(fh):
        off = "never releases" if not c["t_off"] else f"releases at {float(c['t_off']):.4f} s"
        print(
            f"  contact {c['pair']}: onset {float(c['t_on']):.4f} s at "
            f"{float(c['impact_velocity']):.3f} m/s, alpha {float(c['order']):g}, {off}"
        )
with open(out / "fig5_contacts_contact_scope.csv") as fh:
    rows = list(csv.DictReader(fh))
broke = any(float(c["order"]) == 0.45 and c["t_off"] for c in rows)
print(
    '  with order_scope = "contact" (each contact keeps its onset order) the cohesive pair '
    + ("separates too" if broke else "stays bonded")
)
report_written(
    out,
    [
        "fig5_switching.png",
        "fig5_contacts.csv",
        "fig5_contacts.json",
        "fig5_contacts_contact_scope.csv",
        "fig5_contacts_contact_scope.json",
    ],
)
