"""Compressed (sum-of-exponentials) history against direct sums in the CaputoStepper.

Prints, for D^a y = sin(3t) - y/2 stepped with h = 1e-3 up to N steps:
the relative difference SOE vs direct at N (the SOE's stated kernel tolerance is soe_tol),
the wall time per step of the last 1000 steps, as the memory grows, and the number of history
terms (exponentials plus exact intervals) each SOE step works with.

    python benchmarks/bench_stepper_history.py [--max-steps 32000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fode import CaputoStepper


def fun(t, y):
    return np.sin(3 * t) - 0.5 * y


def run(history: str, n_steps: int, checkpoints, a: float, tol: float):
    st = CaputoStepper(fun, 0.0, [1.0], a, history=history, soe_tol=tol)
    out = {}
    h = 1e-3
    t_last = time.perf_counter()
    for k in range(1, n_steps + 1):
        st.step(h)
        if k in checkpoints:
            now = time.perf_counter()
            out[k] = (st.y[0], (now - t_last) / 1000, st.n_history_terms)
        if k + 1000 in checkpoints:
            t_last = time.perf_counter()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--max-steps", type=int, default=32000)
    p.add_argument("--alpha", type=float, default=0.5)
    p.add_argument("--soe-tol", type=float, default=1e-10)
    args = p.parse_args()
    checkpoints = [c for c in (2000, 4000, 8000, 16000, 32000, 64000, 128000) if c <= args.max_steps]
    soe = run("soe", args.max_steps, set(checkpoints), args.alpha, args.soe_tol)
    direct = run("direct", args.max_steps, set(checkpoints), args.alpha, args.soe_tol)
    print(f"D^{args.alpha} y = sin(3t) - y/2, h = 1e-3, soe_tol = {args.soe_tol:g}")
    print(
        f"{'steps':>8} {'rel. diff SOE/direct':>22} {'us/step SOE':>12} {'us/step direct':>15} {'ratio':>7}"
        f" {'SOE terms':>10}"
    )
    for c in checkpoints:
        ys, ts, terms = soe[c]
        yd, td, _ = direct[c]
        print(
            f"{c:>8d} {abs(ys - yd) / abs(yd):>22.2e} {ts * 1e6:>12.1f} {td * 1e6:>15.1f} {td / ts:>7.1f}"
            f" {terms:>10d}"
        )


if __name__ == "__main__":
    main()
