"""CPU per accepted step of one-component adaptive ``pece``: the compiled loop against the
Python scalar path and against a uniform compiled ``pece`` step, interleaved in one process.

Problem: ``D^0.5 y = -y``, y(0) = 1 on [0, 1], ``rtol = 1e-8``, ``atol = 1e-9`` (the adaptive
runs) and ``N = 2^16`` uniform steps; reference ``y = erfcx(sqrt(t))`` (scipy). Rows:

* ``adaptive compiled``: ``fun`` compiled by ``numba.njit("float64[::1](float64, float64[::1])")``,
  the compiled loop of :mod:`fode.solvers.kernels.adaptive_scalar` takes the quiet steps;
* ``adaptive python (njit fun)``: the same ``fun`` with the compiled loops switched off
  (:data:`fode.solvers.kernels.adaptive_small.ENABLED`): the Python scalar path
  (``_Engine._attempt_scalar``) calling the numba function;
* ``adaptive python (plain fun)``: a plain Python ``fun`` (the path without the extra);
* ``uniform compiled pece``: ``n_steps = 2^16`` with the numba ``fun`` (the compiled pece loop);
* ``uniform numpy pece``: the same with the plain ``fun`` (the numpy path, issue 17's baseline).

Every round runs each row once (in an order rotated per round, so that a change of the shared
machine's load falls on all of them); the table gives the median and the least CPU per step
(process time) over ``--repeats`` rounds, and the median over rounds of each round's ratio to
the uniform step (issue 17's "step" target: adaptive per accepted step <= 3x a uniform PECE
step). The two adaptive paths' runs are checked to be the same run (steps, nfev, values).
Usage: ``python benchmarks/bench_adaptive_scalar.py [--repeats 7] [--n 65536] [--rtol 1e-8]``
(about 20 s; the first run compiles the kernels once, or loads them from numba's cache).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
from scipy.special import erfcx

import fode
import fode.solvers.kernels.adaptive_small as kad


def relax(t, y):
    out = np.empty(1)
    out[0] = -y[0]
    return out


def _timed(run):
    start = time.process_time()
    res = run()
    return time.process_time() - start, res


def main(argv: list[str] | None = None) -> int:
    import numba

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--n", type=int, default=2**16)
    parser.add_argument("--rtol", type=float, default=1e-8)
    parser.add_argument("--atol", type=float, default=1e-9)
    args = parser.parse_args(argv)
    jit = numba.njit("float64[::1](float64, float64[::1])")(relax)
    span, y0, alpha = (0.0, 1.0), [1.0], 0.5

    def adaptive(fun, compiled=True):
        def run():
            old = kad.ENABLED
            kad.ENABLED = compiled
            try:
                return fode.solve(fun, span, y0, alpha, method="pece", rtol=args.rtol, atol=args.atol)
            finally:
                kad.ENABLED = old

        return run

    def uniform(fun):
        return lambda: fode.solve(fun, span, y0, alpha, method="pece", n_steps=args.n)

    rows = {
        "adaptive compiled": adaptive(jit),
        "adaptive python (njit fun)": adaptive(jit, compiled=False),
        "adaptive python (plain fun)": adaptive(relax, compiled=False),
        "uniform compiled pece": uniform(jit),
        "uniform numpy pece": uniform(relax),
    }
    for run in rows.values():  # warm: compile or load the kernels
        run()
    print(f"load before: {os.getloadavg()[0]:.2f}")
    per_step: dict[str, list[float]] = {name: [] for name in rows}
    results = {}
    names = list(rows)
    for r in range(args.repeats):
        order = names[r % len(names) :] + names[: r % len(names)]
        for name in order:
            cpu, res = _timed(rows[name])
            per_step[name].append(cpu / res.nsteps)
            results[name] = res
    print(f"load after: {os.getloadavg()[0]:.2f}")
    a, b, c = (results[k] for k in names[:3])
    same = (
        (a.nsteps, a.nrejected, a.nfev) == (b.nsteps, b.nrejected, b.nfev) == (c.nsteps, c.nrejected, c.nfev)
    )
    same = same and np.array_equal(a.y, b.y) and np.array_equal(a.y, c.y)
    print(
        f"D^{alpha} y = -y on [0, 1], rtol {args.rtol:g}, atol {args.atol:g}: {a.nsteps} accepted steps, "
        f"{a.nrejected} rejected, nfev {a.nfev}; the three adaptive runs identical: {same}; "
        f"max error {np.max(np.abs(a.y[0] - erfcx(np.sqrt(a.t)))):.2e}"
    )
    u = results["uniform compiled pece"]
    print(f"uniform N = {u.nsteps}: error at T {abs(u.y[0, -1] - erfcx(1.0)):.2e}")
    base = per_step["uniform compiled pece"]
    base_numpy = per_step["uniform numpy pece"]
    print("ratios: medians over rounds of each round's ratio")
    print(
        f"{'row':30s} {'median us/step':>15s} {'least us/step':>14s} {'/ uniform compiled':>19s} {'/ uniform numpy':>16s}"
    )
    for name in names:
        v = per_step[name]
        ratio = statistics.median(x / y for x, y in zip(v, base, strict=True))
        ratio_numpy = statistics.median(x / y for x, y in zip(v, base_numpy, strict=True))
        print(
            f"{name:30s} {1e6 * statistics.median(v):15.2f} {1e6 * min(v):14.2f} {ratio:19.2f} {ratio_numpy:16.2f}"
        )
    comp = per_step["adaptive compiled"]
    for name in names[1:3]:
        ratio = statistics.median(y / x for x, y in zip(comp, per_step[name], strict=True))
        print(f"{name} / adaptive compiled (median of rounds): {ratio:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
