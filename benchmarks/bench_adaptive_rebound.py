"""Rebound: error-controlled (rtol) against the fixed-step default (contact-time scale / 8000),
accuracy against the Mittag-Leffler / closed-form values and wall time, in one run.

    python benchmarks/bench_adaptive_rebound.py [--rtol 1e-8] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time

from fode.contact import Fractional, LinearSpringDashpot
from fode.contact.analytic import analytic_rebound
from fode.contact.rebound import rebound

K, C, M, V = 1.0e5, 10.0, 0.01, 1.0


def timed(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}; rtol = {args.rtol:g}; best of {args.repeat}")
    print(
        f"{'law':>18} {'g':>5} | {'fixed: e err':>12} {'tc err':>9} {'steps':>6} {'s':>7} | "
        f"{'rtol: e err':>12} {'tc err':>9} {'steps':>6} {'s':>7} | time ratio"
    )
    cases = [(Fractional(K, C, a), g) for a in (0.1, 0.3, 0.38) for g in (0.0, 9.81)]
    cases += [(LinearSpringDashpot(K, C), 0.0), (LinearSpringDashpot(K, C), 9.81)]
    for law, g in cases:
        ref = analytic_rebound(law, M, V, gravity=g)
        fx, tf = timed(lambda law=law, g=g: rebound(law, M, V, gravity=g), args.repeat)
        ad, ta = timed(lambda law=law, g=g: rebound(law, M, V, gravity=g, rtol=args.rtol), args.repeat)
        row = []
        for r in (fx, ad):
            row.append(
                (
                    abs(r.restitution / ref.restitution - 1),
                    abs(r.contact_time / ref.contact_time - 1),
                    r.nsteps,
                )
            )
        name = f"{law.name}" + (f" a={law.alpha:g}" if hasattr(law, "alpha") else "")
        print(
            f"{name:>18} {g:>5g} | {row[0][0]:12.2e} {row[0][1]:9.2e} {row[0][2]:6d} {tf:7.3f} | "
            f"{row[1][0]:12.2e} {row[1][1]:9.2e} {row[1][2]:6d} {ta:7.3f} | {ta / tf:.2f}"
        )


if __name__ == "__main__":
    main()
