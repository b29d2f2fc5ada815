"""Paper Fig. 7, the fitted order: alpha'(np), the fixed fractional order for which the column
of np beads has the event-driven energy ratio, with local slopes, the exponent b for several
fit ranges, and the ratios that the paper's alpha' = A np^0.468 would give.

    python examples/fig7_order_matching.py [--nps 1,2,3,5,8,12,16,20,25,30,40,50]
                                           [--steps-per-contact 25 | --rtol 1e-4]
                                           [--out DIR] [--workers N]

Each match is Brent's method on alpha in [0.001, 0.4] (below the critical order 0.4009, above
which one unloaded contact never releases under overlap release; with --release force the
search goes to 0.9); every run goes on until its energy ratio is final
(fode.scenes.paper.SettledRatio) and a match that needs a run that is not final is reported
as such. Each matched order is re-run at twice the steps per contact (or at rtol/10 with
--rtol): the two ratios show the step convergence. Writes fig7_order_matching.csv/json into DIR (default fode-examples/).
"""

from __future__ import annotations

from _common import add_out, out_dir, parser, report_written

from fode.reproduce.scenes import order_matching
from fode.scenes.sweep import add_executor_arguments


def main() -> None:
    p = parser(__doc__)
    p.add_argument(
        "--nps", default="1,2,3,5,8,12,16,20,25,30,40,50", help="comma-separated column lengths np to match "
    )
    p.add_argument(
        "--steps-per-contact",
        type=int,
        default=25,
        help="steps per binary contact time of the matching runs; the check runs use twice as many ",
    )
    p.add_argument(
        "--rtol",
        type=float,
        default=None,
        help="error-controlled runs at this tolerance instead of fixed steps (check runs at rtol/10)",
    )
    p.add_argument(
        "--release",
        choices=("overlap", "force"),
        default="overlap",
        help="contact release criterion: overlap (the paper's; orders searched up to 0.4) or force (up to 0.9)",
    )
    add_out(p)
    add_executor_arguments(p)
    args = p.parse_args()
    out = out_dir(args)
    rows, summary = order_matching(
        out,
        [int(n) for n in args.nps.split(",")],
        steps_per_contact=args.steps_per_contact,
        rtol=args.rtol,
        workers=args.workers,
        scheduler=args.scheduler,
        release=args.release,
    )
    print("alpha'(np) matching the event-driven energy ratio")
    print(summary)
    stem = "fig7_order_matching" + ("" if args.release == "overlap" else f"_{args.release}")
    report_written(out, [f"{stem}.csv", f"{stem}.json"])


if __name__ == "__main__":
    main()
