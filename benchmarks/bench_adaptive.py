"""Adaptive ``fode.solve``: tolerance proportionality, the [0, 10] comparison, hard cases.

    python benchmarks/bench_adaptive.py [--part prop|long|hard|all] [--method pece] [--quick]
                                         [--cases stiff,blow-up,orders,order-one,jump]

* ``prop``: on the exact catalogue (relaxation a = 0.1, 0.3, 0.5, 0.8; forced Mittag-Leffler
  a = 0.7; the (0.6, 1) multi-order system; ``D^1.5 y = -y``, ``y'(0) = 0``) the achieved
  max-norm error over the solver's own grid for rtol = atol = 1e-3 .. 1e-9, the log-log
  slope of error against tolerance (least squares) and the worst ratio error/tol. The exact
  values are the catalogue's mpmath closed forms (never fode's own float64 code).
* ``long``: ``D^0.3 y = -y`` on [0, 10], adaptive PECE at rtol = 1e-6 beside uniform PECE
  with 16384 steps, in the same run; max-norm error over each run's own grid.
* ``hard``: stiff ``lambda = -1e5``, a = 0.7 (pi-trap); blow-up ``D^0.5 y = y^2``; a = 0.01,
  0.99 and 1 (against solve_ivp); a forcing with a jump.
"""

from __future__ import annotations

import argparse
import time

import mpmath as mp
import numpy as np

import fode
from fode.studies.work_precision import reference_sample
from fode.verification import exact as ex


def max_error(problem, res) -> float:
    """Max-norm error over the run's own grid: every point of the first 400 (where the t^a start
    puts the error) and 1600 spread over the rest (the mpmath exact values cost ~1 ms each)."""
    idx = reference_sample(res.t.size, 400, 1600)
    Y = problem.exact(res.t[idx])
    return float(np.max(np.abs(res.y[:, idx] - Y)))


def proportionality(method: str, tols, problems) -> list[dict]:
    rows = []
    print(
        f"\n## Tolerance proportionality ({method}; rtol = atol = tol; max-norm error over the run's grid)\n"
    )
    print(
        "| problem | " + " | ".join(f"{t:.0e}" for t in tols) + " | slope | max err/tol | steps at finest |"
    )
    print("|---|" + "---|" * (len(tols) + 3))
    for p in problems:
        errs, steps = [], []
        for tol in tols:
            kw = {"jac": p.jac} if method == "pi-trap" and p.jac is not None else {}
            r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method=method, **kw)
            assert r.status == 0, r.message
            errs.append(max_error(p, r))
            steps.append(r.nsteps)
        slope = float(np.polyfit(np.log10(tols), np.log10(errs), 1)[0])
        worst = max(e / t for e, t in zip(errs, tols, strict=False))
        rows.append(dict(problem=p.name, errors=errs, steps=steps, slope=slope, worst=worst))
        print(
            f"| {p.name} | "
            + " | ".join(f"{e:.1e} ({s})" for e, s in zip(errs, steps, strict=False))
            + f" | {slope:.2f} | {worst:.2f} | {steps[-1]} |",
            flush=True,
        )
    return rows


def long_run() -> None:
    print("\n## D^0.3 y = -y on [0, 10] (max-norm error over each run's own grid)\n")
    p = ex.relaxation(0.3, T=10.0)
    t = time.perf_counter()
    ra = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=1e-6, method="pece")
    ta = time.perf_counter() - t
    t = time.perf_counter()
    ru = fode.solve(p.fun, p.t_span, p.y0, p.alpha, n_steps=16384, method="pece")
    tu = time.perf_counter() - t
    ea = max_error(p, ra)
    Yu = p.exact(ru.t)
    eu = float(np.max(np.abs(ru.y - Yu)))
    print("| run | steps | rejected | nfev | max-norm error | error at T | seconds |")
    print("|---|---|---|---|---|---|---|")
    print(
        f"| adaptive pece rtol=1e-6 (atol=1e-9) | {ra.nsteps} | {ra.nrejected} | {ra.nfev} | {ea:.2e} | "
        f"{abs(ra.y[0, -1] - p.exact(ra.t[-1:])[0, 0]):.2e} | {ta:.2f} |"
    )
    print(
        f"| uniform pece N=16384 | {ru.nsteps} | 0 | {ru.nfev} | {eu:.2e} | {abs(ru.y[0, -1] - Yu[0, -1]):.2e} | {tu:.2f} |"
    )
    print(f"time ratio adaptive/uniform: {ta / tu:.2f}")


#: blow-up time of D^0.5 y = y^2, y(0) = 1, from the series y = sum c_k t^(k/2) in mpmath and
#: Domb-Sykes ratios (tests/test_solve_hard_cases.py::blow_up_time), independent of fode
BLOW_UP_TIME = 0.17625265891


def _blowup_time(alpha: float = 0.5, tols=(1e-4, 1e-5, 1e-6)) -> None:
    def f(t, y):
        return y**2

    print("\n### blow-up D^0.5 y = y^2, y(0) = 1 (pece); the run stops with status -1\n")
    print(f"blow-up time t* = {BLOW_UP_TIME} (mpmath series, independent of fode)\n")
    print("| rtol | status | last t | t* - last t | steps | rejected | wall s |")
    print("|---|---|---|---|---|---|---|")
    for tol in tols:
        t0 = time.perf_counter()
        r = fode.solve(f, (0, 3), [1.0], alpha, rtol=tol, atol=tol)
        wall = time.perf_counter() - t0
        print(
            f"| {tol:.0e} | {r.status} | {r.t[-1]:.10f} | {BLOW_UP_TIME - r.t[-1]:.2e} | {r.nsteps} | "
            f"{r.nrejected} | {wall:.1f} |",
            flush=True,
        )
    print(f"message at the last tolerance: {r.message}")


HARD_CASES = ("stiff", "blow-up", "orders", "order-one", "jump")


def hard_cases(cases=HARD_CASES) -> None:
    print("\n## Hard cases\n")
    if "stiff" in cases:
        _stiff()
    if "blow-up" in cases:
        _blowup_time()
    if "orders" in cases:
        _small_and_near_one_orders()
    if "order-one" in cases:
        _order_one()
    if "jump" in cases:
        _jump()


def _stiff() -> None:
    lam, a = -1e5, 0.7
    p = ex.relaxation(a, lam=lam)
    for tol, atol in ((1e-4, 1e-7), (1e-5, 1e-8), (1e-6, 1e-9), (1e-6, 1e-12)):
        t0 = time.perf_counter()
        r = fode.solve(p.fun, p.t_span, p.y0, a, rtol=tol, atol=atol, method="pi-trap", jac=p.jac)
        wall = time.perf_counter() - t0
        idx = np.unique(
            np.concatenate([np.arange(min(400, r.t.size)), np.linspace(0, r.t.size - 1, 400).astype(int)])
        )
        Y = p.exact(r.t[idx])
        err = np.max(np.abs(r.y[:, idx] - Y) / (atol + tol * np.abs(Y)))
        print(
            f"stiff lambda=-1e5 a=0.7 pi-trap rtol={tol:.0e} atol={atol:.0e}: status {r.status}, steps {r.nsteps}, "
            f"rejected {r.nrejected}, max |err|/(atol+rtol|y|) over {idx.size} grid points = {err:.2f}, "
            f"{wall:.1f} s",
            flush=True,
        )


def _small_and_near_one_orders() -> None:
    for a, tol in ((0.01, 1e-5), (0.99, 1e-7)):
        p = ex.relaxation(a)
        r = fode.solve(p.fun, p.t_span, p.y0, a, rtol=tol, atol=tol, method="pi-trap", jac=p.jac)
        e = max_error(p, r)
        print(
            f"a={a} pi-trap rtol=atol={tol:.0e}: status {r.status}, steps {r.nsteps}, rejected {r.nrejected}, "
            f"max err {e:.2e}, first step {r.t[1]:.2e}",
            flush=True,
        )


def _order_one() -> None:
    """Order exactly 1 against solve_ivp (DOP853 at 1e-13). The error-per-unit-step control
    makes the error global, so Heun's second order needs ~10x the steps per 100x tolerance
    (2.7e4 steps at 1e-6, 2.7e5 at 1e-8 for pece): use solve_ivp for order-1 systems."""
    import scipy.integrate

    def osc(t, y):
        return np.array([y[1], -y[0] - 0.1 * y[1] + np.sin(3 * t)])

    ref = scipy.integrate.solve_ivp(
        osc, (0, 10), [1.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13, dense_output=True
    )
    for method in ("pece", "pi-trap"):
        for tol in (1e-6, 1e-8):
            r = fode.solve(osc, (0, 10), [1.0, 0.0], 1.0, rtol=tol, atol=tol, method=method)
            e = np.max(np.abs(r.y - ref.sol(r.t)))
            print(
                f"a=1 forced oscillator {method} rtol=atol={tol:.0e}: steps {r.nsteps}, rejected {r.nrejected}, "
                f"max err vs DOP853(1e-13) {e:.2e}",
                flush=True,
            )


def _jump() -> None:
    # forcing with a jump at t = 0.5
    def jump(t, y):
        return -y + (1.0 if t >= 0.5 else 0.0)

    r = fode.solve(jump, (0, 2), [1.0], 0.6, rtol=1e-7, atol=1e-7)
    h = np.diff(r.t)
    k = int(np.searchsorted(r.t, 0.5))

    # exact: y = E_a(-t^a) + (t-0.5)^a E_{a,a+1}(-(t-0.5)^a) for t > 0.5
    def exact_jump(t):
        with mp.workdps(30):
            from fode.verification.reference import mittag_leffler_mp

            v = mittag_leffler_mp(-(mp.mpf(t) ** 0.6), 0.6, 1, 1, dps=30)
            if t > 0.5:
                s = mp.mpf(t) - mp.mpf(0.5)
                v += s**0.6 * mittag_leffler_mp(-(s**0.6), 0.6, 1.6, 1, dps=30)
            return float(v)

    idx = np.unique(
        np.linspace(0, r.t.size - 1, 300).astype(int).tolist()
        + list(range(max(0, k - 20), min(r.t.size, k + 40)))
    )
    err = max(abs(r.y[0, i] - exact_jump(r.t[i])) for i in idx)
    print(
        f"jump at t=0.5, a=0.6, pece rtol=atol=1e-7: status {r.status}, steps {r.nsteps}, rejected {r.nrejected}; "
        f"step before the jump {h[k - 2]:.2e}, smallest step near it {h[k - 3 : k + 3].min():.2e}, "
        f"10 steps after {h[min(k + 10, h.size - 1)]:.2e}, 40 after {h[min(k + 40, h.size - 1)]:.2e}; "
        f"max err over {len(idx)} grid points {err:.2e}"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--part", default="all", choices=("prop", "long", "hard", "all"))
    ap.add_argument("--method", default="pece")
    ap.add_argument("--quick", action="store_true", help="tolerances 1e-3 .. 1e-6 only")
    ap.add_argument("--finest", type=int, default=9, help="finest tolerance 10^-FINEST of the prop part")
    ap.add_argument(
        "--problems", default=None, help="prop part: comma-separated indices into the catalogue list"
    )
    ap.add_argument(
        "--cases",
        default=",".join(HARD_CASES),
        help=f"hard cases to run (comma-separated: {','.join(HARD_CASES)})",
    )
    args = ap.parse_args()
    import os

    print(f"load average: {os.getloadavg()}")
    if args.part in ("prop", "all"):
        tols = [10.0**-k for k in range(3, 7 if args.quick else args.finest + 1)]
        problems = [
            ex.relaxation(0.1),
            ex.relaxation(0.3),
            ex.relaxation(0.5),
            ex.relaxation(0.8),
            ex.forced_ml(0.7),
            ex.multi_order_system(0.6),
            ex.relaxation(1.5),
        ]
        if args.problems:
            problems = [problems[int(i)] for i in args.problems.split(",")]
        proportionality(args.method, tols, problems)
    if args.part in ("long", "all"):
        long_run()
    if args.part in ("hard", "all"):
        hard_cases(args.cases.split(","))


if __name__ == "__main__":
    main()
