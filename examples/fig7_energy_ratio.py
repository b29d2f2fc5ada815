"""Paper Fig. 7: energy ratio of a touching column hitting a plate against np, for the
linear, Kuwabara-Kono, Walton-Braun and fractional laws and the event-driven method, plus the
fractional law with the order alpha' = A np^b fitted to the event-driven curve.

    python examples/fig7_energy_ratio.py [--nps 1,2,3,5,8,12,18,25,35,50] [--fit-nps 1,2,4,8,16]
                                         [--out DIR] [--workers N | --scheduler ADDRESS]

Writes fig7_energy_ratio.png, fig7_energy_ratio.csv/json and fig7_order_fit.csv/json.
"""
import argparse
from pathlib import Path

from fode.scenes.report import FIG7_FIT_NPS, FIG7_NPS, fig7
from fode.scenes.sweep import add_executor_arguments

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--nps", default=",".join(map(str, FIG7_NPS)))
parser.add_argument("--fit-nps", default=",".join(map(str, FIG7_FIT_NPS)))
parser.add_argument("--steps-per-contact", type=int, default=50)
parser.add_argument("--out", default="fode-examples")
add_executor_arguments(parser)
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)
print(fig7(out, nps=[int(n) for n in args.nps.split(",")],
           fit_nps=[int(n) for n in args.fit_nps.split(",")],
           steps_per_contact=args.steps_per_contact, workers=args.workers,
           scheduler=args.scheduler))
