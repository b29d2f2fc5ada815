"""Paper Fig. 5: three beads under gravity, the order of each contact chosen at its onset from
the impact velocity (0.45 below 0.5 m/s, 0.05 above).

    python examples/fig5_switching_order.py [--t-end 0.12] [--out DIR]
"""
import argparse
from pathlib import Path

from fode.scenes.report import fig5

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--t-end", type=float, default=0.12)
parser.add_argument("--out", default="fode-examples")
args = parser.parse_args()
out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)
print(fig5(out, t_end=args.t_end))
