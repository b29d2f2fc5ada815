"""Throughput of fode.mittag_leffler beside pymittagleffler (Rust, optional `bench` extra).

10^5 real points in [-50, 0] for (alpha, beta) = (0.5, 1) and (1.5, 2); best of a few
repeats, both libraries in the same run (pymittagleffler from ``pip install '.[bench]'``); accuracy of both against the mpmath reference on a
subsample (max |E - E_ref| / (1 + |E_ref|)).

    python benchmarks/bench_mittag_leffler.py [--n 100000] [--repeat 5] [--sample 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fode.special.mittag_leffler import mittag_leffler
from fode.verification.reference import mittag_leffler_ref

try:  # optional competitor
    import pymittagleffler
except ImportError:  # pragma: no cover
    pymittagleffler = None

CASES = ((0.5, 1.0), (1.5, 2.0))


def _best_time(fun, repeat: int) -> tuple[float, np.ndarray]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fun()
        best = min(best, time.perf_counter() - t0)
    return best, out


def run(n: int = 100_000, repeat: int = 5, sample: int = 200, seed: int = 0) -> list[dict]:
    x = np.linspace(-50.0, 0.0, n)
    rng = np.random.default_rng(seed)
    sub = np.sort(rng.choice(n, size=min(sample, n), replace=False))
    rows = []
    for alpha, beta in CASES:
        ref = mittag_leffler_ref(x[sub], alpha, beta, dps=25)
        mittag_leffler(x[:1000], alpha, beta)  # warm-up
        t_f, y_f = _best_time(lambda alpha=alpha, beta=beta: mittag_leffler(x, alpha, beta), repeat)
        row = {
            "alpha": alpha,
            "beta": beta,
            "n": n,
            "fode_evals_per_s": n / t_f,
            "fode_err": float(np.max(np.abs(y_f[sub] - ref) / (1 + np.abs(ref)))),
        }
        if pymittagleffler is not None:
            pymittagleffler.mittag_leffler(x[:1000], alpha, beta)
            t_p, y_p = _best_time(
                lambda alpha=alpha, beta=beta: pymittagleffler.mittag_leffler(x, alpha, beta), repeat
            )
            y_p = np.asarray(y_p)
            row.update(
                {
                    "pyml_evals_per_s": n / t_p,
                    "pyml_err": float(np.max(np.abs(y_p[sub] - ref) / (1 + np.abs(ref)))),
                    "throughput_ratio": t_p / t_f,
                }
            )
        rows.append(row)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sample", type=int, default=200)
    args = ap.parse_args()
    rows = run(args.n, args.repeat, args.sample)
    print(
        f"{'alpha':>5} {'beta':>4} | {'fode eval/s':>12} {'fode err':>9} | "
        f"{'pyml eval/s':>12} {'pyml err':>9} | fode/pyml throughput"
    )
    for r in rows:
        if "pyml_evals_per_s" in r:
            tail = f"{r['pyml_evals_per_s']:12.4g} {r['pyml_err']:9.2e} | {r['throughput_ratio']:.2f}"
        else:
            tail = f"{'(pymittagleffler not installed)':>23} |"
        print(f"{r['alpha']:5g} {r['beta']:4g} | {r['fode_evals_per_s']:12.4g} {r['fode_err']:9.2e} | {tail}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
