"""Paper Figs. 3 and 4: four beads stacked over a plate, for several fractional orders.

    python examples/fig3_4_stack.py [--alphas 0.01,0.3,0.6,0.9] [--t-end 0.25] [--out DIR]
                                    [--workers N | --scheduler ADDRESS]

Writes fig3_stack.png, fig4_stack_touching.png and fig3_4_stack.csv/json into DIR.
"""
import argparse
from pathlib import Path

from fode.scenes.report import fig3_4
from fode.scenes.sweep import add_executor_arguments

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--alphas", default="0.01,0.3,0.6,0.9")
parser.add_argument("--t-end", type=float, default=0.25)
parser.add_argument("--out", default="fode-examples")
add_executor_arguments(parser)
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)
print(fig3_4(out, alphas=[float(a) for a in args.alphas.split(",")], t_end=args.t_end,
             workers=args.workers, scheduler=args.scheduler))
