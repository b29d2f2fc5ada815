"""EOC tables of the FLMMs at small orders (error at T against mpmath references).

``D^a y = -y``, ``y(0) = 1``, T = 1 (exact ``E_a(-t^a)``) for a = 0.05, 0.1, 0.2, 0.5, and the
two-order system ``D^0.25 y1 = -y1``, ``D^0.4 y2 = y1 - y2`` (``y1 = E_0.25(-t^0.25)``,
``y2 = sum_{k,l>=0} (-1)^(k+l) t^(ak+b(l+1)) / Gamma(1+ak+b(l+1))``, from
``Y2 = Y1 / (p^b + 1)``), for flmm-trap and flmm-bdf2. Prints the starting exponents, the
order they allow (``fode.solvers.starting_weights.flmm_order``) and one markdown table per
problem.

    python benchmarks/bench_flmm_order.py [--n 64,128,256,512,1024,2048,4096]
"""

from __future__ import annotations

import argparse
import math

import mpmath as mp
import numpy as np

import fode
from fode.solvers.starting_weights import flmm_order, starting_exponents
from fode.verification.reference import mittag_leffler_mp


def system_exact(a: float = 0.25, b: float = 0.4, T: float = 1.0, dps: int = 30) -> np.ndarray:
    """``(y1(T), y2(T))`` of the (a, b) system by its double series at ``dps`` digits."""
    with mp.workdps(dps + 10):
        am, bm, t = mp.mpf(a), mp.mpf(b), mp.mpf(T)
        y2 = mp.mpf(0)
        k = 0
        while True:
            row, ell = mp.mpf(0), 0
            while True:
                e = am * k + bm * (ell + 1)
                term = t**e * mp.rgamma(1 + e)
                row += (-1) ** (k + ell) * term
                if e > 3 and abs(term) < mp.mpf(10) ** (-dps - 5):
                    break
                ell += 1
            y2 += row
            if am * k > 3 and abs(row) < mp.mpf(10) ** (-dps - 5):
                break
            k += 1
        y1 = mittag_leffler_mp(-(t**am), a, 1, 1, dps=dps)
        return np.array([float(y1), float(y2)])


def table(label, fun, y0, alpha, exact, method, Ns):
    errs = []
    for N in Ns:
        r = fode.solve(fun, (0.0, 1.0), y0, alpha, n_steps=N, method=method)
        errs.append(np.abs(r.y[:, -1] - exact))
    errs = np.array(errs)
    lines = [
        f"**{label}, {method}**",
        "",
        "| N | " + " | ".join(f"error y{i + 1} | EOC" for i in range(errs.shape[1])) + " |",
        "|---:|" + "---:|---:|" * errs.shape[1],
    ]
    for i, N in enumerate(Ns):
        cells = []
        for c in range(errs.shape[1]):
            eoc = "" if i == 0 else f"{math.log2(errs[i - 1, c] / errs[i, c]):.2f}"
            cells += [f"{errs[i, c]:.3e}", eoc]
        lines.append(f"| {N} | " + " | ".join(cells) + " |")
    print("\n".join(lines) + "\n", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="64,128,256,512,1024,2048,4096")
    args = ap.parse_args(argv)
    Ns = [int(x) for x in args.n.split(",")]
    for method in ("flmm-trap", "flmm-bdf2"):
        kind = "trap" if method == "flmm-trap" else "bdf2"
        for a in (0.05, 0.1, 0.2, 0.5):
            e = starting_exponents(a, kind)
            ex = np.array([float(mittag_leffler_mp(-1, a, 1, 1, dps=30))])
            table(
                f"D^{a:g} y = -y (exponents {[float(g) for g in e]}, order {flmm_order(a, e):g})",
                lambda t, y: -y,
                [1.0],
                a,
                ex,
                method,
                Ns,
            )
        e = starting_exponents([0.25, 0.4], kind)
        table(
            f"(0.25, 0.4) system (exponents {[float(g) for g in e]}, order {flmm_order([0.25, 0.4], e):g})",
            lambda t, y: np.array([-y[0], y[0] - y[1]]),
            [1.0, 0.0],
            [0.25, 0.4],
            system_exact(),
            method,
            Ns,
        )


if __name__ == "__main__":
    main()
