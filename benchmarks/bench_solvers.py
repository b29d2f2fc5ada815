"""Speed claims of fode's solver, measured in one run (issue 2).

1. fode PECE against pycaputo PECE on ``D^0.5 y = -y``, y(0) = 1, T = 1, N = 2^15 (same grid,
   same process; target: fode at least 20x faster). Both errors at T against E_0.5(-1) (mpmath).
2. fode PECE from N = 2^14 to 2^20: every run finishes; wall time against N log2 N (local
   exponent log2(t_2N/t_N) close to 1, i.e. far from the O(N^2) of direct summation).

Usage: ``python benchmarks/bench_solvers.py [--peer-log2n 15] [--max-log2n 20] [--json FILE]``
(a few minutes on 2 shared cores, most of it pycaputo).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys

from fode.commands.bench import headline, headline_markdown, scaling, scaling_markdown


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--peer-log2n", type=int, default=15, help="N = 2^K for the pycaputo comparison")
    parser.add_argument("--min-log2n", type=int, default=14)
    parser.add_argument("--max-log2n", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs per N in the scaling table")
    parser.add_argument("--json", default=None, metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)

    result: dict = {"python": sys.version.split()[0], "machine": platform.machine(),
                    "load_average_before": os.getloadavg()}
    print("# fode solver speed (D^0.5 y = -y, T = 1, error at T)\n")
    head = headline(args.peer_log2n)
    result["headline"] = head
    print(headline_markdown(head) + "\n")
    table = scaling(args.min_log2n, args.max_log2n, repeats=args.repeats, min_seconds=math.inf)
    result["scaling"] = table
    print(scaling_markdown(table))
    exps = [d["local_exponent"] for d in table if d["local_exponent"] is not None]
    overall = math.log(table[-1]["seconds"] / table[0]["seconds"]) / math.log(table[-1]["N"] / table[0]["N"])
    nlogn = math.log((table[-1]["N"] * math.log2(table[-1]["N"])) / (table[0]["N"] * math.log2(table[0]["N"])))
    nlogn /= math.log(table[-1]["N"] / table[0]["N"])
    result["overall_exponent"] = overall
    print(f"\nOverall exponent d log t / d log N from 2^{args.min_log2n} to 2^{args.max_log2n}: {overall:.3f} "
          f"(N log2 N alone gives {nlogn:.3f}, N^2 gives 2); mean local exponent {sum(exps) / len(exps):.3f}.")
    result["load_average_after"] = os.getloadavg()
    print(f"\nLoad average (1, 5, 15 min) before {result['load_average_before']}, after {result['load_average_after']} "
          f"({os.cpu_count()} CPUs; other jobs on a shared machine inflate single timings).")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
