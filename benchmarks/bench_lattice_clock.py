"""Adaptive runs whose steps are short against ``t``: the history clock against a base commit.

    python benchmarks/bench_lattice_clock.py [--base 44411d4 | --base-dir DIR] [--now-dir DIR] [--rounds 3]
        [--cases TEXT] [--paths numba,numpy]

A lattice step moves the exponential moments by exactly ``h_j``; where ``t`` is large against
``h_j`` the rounded ``T - t`` differs from it. Before the history clock
(:func:`fode.solvers.kernels.adaptive_small.clock_step`) a step whose ``T - t`` differed from
``h_j`` by more than 1e-11 of it was taken off the lattice with its own factors, in the Python
loop. The cases: the rebound ``Fractional(1e5, 10, 0.3)``, m = 0.01 kg, v = 1 m/s, at rtol 1e-9
and 1e-10 (its late steps: ``t ~ 1e-3``, ``h ~ 8e-9``; error of ``e`` against
:func:`fode.contact.analytic.analytic_rebound`, mpmath), and ``D^0.5 y = -y`` (one component, and
two) on ``[t0, t0 + 10]`` for ``t0`` = 0, 1e3, 1e6 at rtol 1e-8, atol 1e-12 (max error against
``erfcx(sqrt(t - t0))``, scipy), with numba (compiled ``fun``, the compiled loops) and on the
numpy path (``FODE_NO_NUMBA=1``). Per case: steps, steps taken in the compiled loop, steps off
the lattice, the error, and CPU seconds (``time.process_time`` of one run; with numba after a
warm-up run that compiles).
Each round runs every case in one subprocess per code (``PYTHONPATH`` set to that tree) and
path, base and now alternating; the table gives the medians over the rounds and now/base.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: (name, path): the cases, and which paths run them
CASES = [
    ("rebound rtol 1e-9", ("numba", "numpy")),
    ("rebound rtol 1e-10", ("numba", "numpy")),
    *[
        (f"relax m={m} t0={t0:g}", ("numba",) if t0 != 1e3 else ("numba", "numpy"))
        for m in (1, 2)
        for t0 in (0.0, 1e3, 1e6)
    ],  # fmt: skip
]


def _spy() -> dict:
    """Count the steps the compiled loops take (their factories wrapped)."""
    import fode.solvers.kernels.adaptive_scalar as ksc
    import fode.solvers.kernels.adaptive_small as kad

    state: dict = {"steps": 0}
    for module, name in ((kad, "small_pece_loop"), (ksc, "scalar_pece_loop")):
        make = getattr(module, name)

        def spying(eng, specs, py=False, make=make):
            state["eng"] = eng
            loop = make(eng, specs, py)
            if loop is not None:
                run = loop.run

                def counting(*args, run=run, loop=loop):
                    out = run(*args)
                    state["steps"] += loop.steps
                    return out

                loop.run = counting
            return loop

        setattr(module, name, spying)
    return state


def work(path: str, only: str = "") -> dict:
    """Every case of ``path`` (whose name contains ``only``) in this process (this tree)."""
    import numpy as np
    from scipy.special import erfcx

    import fode
    from fode.contact import Fractional
    from fode.contact.analytic import analytic_rebound
    from fode.contact.rebound import rebound

    if path == "numba":
        import numba

        def make(m):
            @numba.njit
            def relax(t, y):
                out = np.empty(m)
                for i in range(m):
                    out[i] = -y[i]
                return out

            return relax
    else:

        def make(m):
            def relax(t, y):
                return -y

            return relax

    funs = {1: make(1), 2: make(2)}
    law = Fractional(1e5, 10.0, 0.3)
    e_ref = analytic_rebound(law, 0.01, 1.0).restitution
    state = _spy()
    out = {}
    for name, paths in CASES:
        if path not in paths or only not in name:
            continue
        if name.startswith("rebound"):
            rtol = float(name.split()[-1])

            def run(rtol=rtol):
                res = rebound(law, 0.01, 1.0, rtol=rtol)
                return res, abs(res.restitution - e_ref)
        else:
            m = int(name.split()[1][2:])
            t0 = float(name.split()[2][3:])

            def run(m=m, t0=t0):
                res = fode.solve(
                    funs[m], (t0, t0 + 10.0), np.arange(1.0, m + 1.0), 0.5, rtol=1e-8, atol=1e-12
                )
                exact = erfcx(np.sqrt(res.t - t0))
                err = max(float(np.max(np.abs(res.y[i] / (i + 1.0) - exact))) for i in range(m))
                return res, err

        if path == "numba":
            run()  # (warm-up: compilation)
        state["steps"] = 0
        t = time.process_time()
        res, err = run()
        cpu = time.process_time() - t
        eng = state["eng"]
        off = int(np.sum(eng.J[: eng.n] == np.iinfo(np.int64).min))
        out[name] = {"steps": int(res.nsteps), "loop": state["steps"], "off": off, "err": err, "cpu": cpu}
    return out


def _run(root: str, path: str, only: str) -> dict:
    env = dict(os.environ, PYTHONPATH=root)
    env.pop("FODE_NO_NUMBA", None)
    if path == "numpy":
        env["FODE_NO_NUMBA"] = "1"
    cmd = [sys.executable, os.path.abspath(__file__), "--work", path, "--cases", only]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800, check=False)
    if done.returncode:
        raise SystemExit(f"{root} ({path}) failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="44411d4", help="base commit (git archive of this repository)")
    ap.add_argument("--base-dir", default=None, help="an extracted base tree instead of --base")
    ap.add_argument("--now-dir", default=HERE, help="the tree to compare (default: this one)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--cases", default="", help="only the cases whose name contains this")
    ap.add_argument("--paths", default="numba,numpy", help="the paths to run, comma-separated")
    ap.add_argument("--work", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.work:
        print(json.dumps(work(args.work, args.cases)))
        return
    with tempfile.TemporaryDirectory() as tmp:
        base = args.base_dir
        if base is None:
            archive = subprocess.run(
                ["git", "-C", HERE, "archive", args.base], capture_output=True, check=True
            )
            subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
            base = tmp
        rows: dict = {}
        for _ in range(args.rounds):
            for path in args.paths.split(","):
                for label, root in (("base", base), ("now", args.now_dir)):
                    for name, r in _run(root, path, args.cases).items():
                        rows.setdefault((name, path), {}).setdefault(label, []).append(r)
    print(f"load: {os.getloadavg()[0]:.1f} (1-min average at the end), {args.rounds} rounds")
    head = f"{'case':22} {'path':5} | {'steps':>15} {'in loop':>17} {'off lattice':>13} {'error':>19} | "
    print(head + f"{'CPU s base':>10} {'now':>7} {'now/base':>8}")
    for (name, path), by in rows.items():
        b, n = by["base"], by["now"]
        cells = []
        for key, fmt in (("steps", "d"), ("loop", "d"), ("off", "d"), ("err", ".2e")):
            cells.append(f"{b[0][key]:{fmt}} -> {n[0][key]:{fmt}}")
        cb = statistics.median(r["cpu"] for r in b)
        cn = statistics.median(r["cpu"] for r in n)
        ratios = statistics.median(y["cpu"] / x["cpu"] for x, y in zip(b, n, strict=True))
        print(
            f"{name:22} {path:5} | {cells[0]:>15} {cells[1]:>17} {cells[2]:>13} {cells[3]:>19} | "
            f"{cb:10.3f} {cn:7.3f} {ratios:8.2f}"
        )


if __name__ == "__main__":
    main()
