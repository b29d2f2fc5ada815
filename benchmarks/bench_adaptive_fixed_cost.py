"""Fixed cost of adaptive pece runs: CPU = fixed + marginal x steps, trees against each other.

For each tree (``NAME=PATH``, or ``NAME=COMMIT`` of this repository, extracted by ``git archive``)
one subprocess times adaptive ``pece`` runs of some catalogue problems at rtol = atol = 1e-4 ...
1e-8 (each run once untimed, then ``--repeat`` timed runs in turns, median CPU seconds); the
trees' subprocesses alternate over ``--rounds`` rounds (rotated each round, so a change of the
shared machine's load falls on all of them). The tables give each run's median over rounds and
its ratio to the first tree's per round (median [min-max]), then the least-squares line
``CPU = fixed + marginal x steps`` through each problem's medians. ``--compiled``: every rhs a
numba twin (``benchmarks/compiled_catalogue.py``), so the compiled adaptive loops run;
``--correction on|auto``: the runs' ``starting_correction`` (True, "auto"; default off, the option
not passed); ``--tols``: other tolerances.

Usage: ``python benchmarks/bench_adaptive_fixed_cost.py --compiled base=44411d4 now=.``
(about 30 s per tree and round at the defaults, after the first round's compilation).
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
TOLS = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)


def worker(
    names: list[str], repeat: int, compiled: bool, correction: bool | str = False, tols: tuple = TOLS
) -> list[dict]:
    """The runs of one tree (this process's ``fode``): steps and median CPU seconds;
    ``correction`` the runs' ``starting_correction``, ``tols`` their rtol = atol."""
    import numpy as np

    import fode
    from fode.verification import exact as ex

    # (a name or the start of one: multi-order-(0.6,1) holds a comma)
    problems = [p for p in ex.catalogue() if any(p.name == n or p.name.startswith(n) for n in names)]
    funs = {p.name: p.fun for p in problems}
    if compiled:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from compiled_catalogue import twin

        funs = {p.name: twin(p) for p in problems}
    runs = [(p, tol) for p in problems for tol in tols]

    def call(p, tol):
        kw = {} if correction is False else {"starting_correction": correction}
        return fode.solve(funs[p.name], p.t_span, p.y0, p.alpha, method="pece", rtol=tol, atol=tol, **kw)

    steps = {(p.name, tol): int(call(p, tol).nsteps) for p, tol in runs}
    times: dict = {key: [] for key in steps}
    for k in range(repeat):
        for p, tol in runs if k % 2 == 0 else runs[::-1]:
            t0 = time.process_time()
            call(p, tol)
            times[(p.name, tol)].append(time.process_time() - t0)
    return [dict(p=a, tol=b, N=steps[(a, b)], t=float(np.median(v))) for (a, b), v in times.items()]


def _tree(spec: str, tmp: str) -> tuple[str, str]:
    name, _, where = spec.partition("=")
    if not where:
        raise SystemExit(f"trees are NAME=PATH or NAME=COMMIT, got {spec!r}")
    if os.path.isdir(where):
        return name, os.path.abspath(where)
    root = os.path.join(tmp, name)
    os.makedirs(root)
    archive = subprocess.run(["git", "-C", HERE, "archive", where], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", root], input=archive.stdout, check=True)
    return name, root


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="*", help="NAME=PATH or NAME=COMMIT; the first is the reference")
    ap.add_argument("--problems", default="relax-a0.5,dff-a0.5,contact-oscillator-a0.5")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs of each run per round (default 5)")
    ap.add_argument("--rounds", type=int, default=7, help="rounds of alternating trees (default 7)")
    ap.add_argument("--compiled", action="store_true", help="numba twins of the rhs (the compiled loops)")
    ap.add_argument(
        "--correction",
        choices=("off", "on", "auto"),
        default="off",
        help="the runs' starting_correction: False (default, the option not passed), True or 'auto'",
    )
    ap.add_argument("--tols", default=None, help="comma-separated rtol = atol values (default 1e-4 ... 1e-8)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    names = [n for n in args.problems.split(",") if n]
    correction = {"off": False, "on": True, "auto": "auto"}[args.correction]
    tols = tuple(float(x) for x in args.tols.split(",")) if args.tols else TOLS
    if args.worker:
        print(json.dumps(worker(names, args.repeat, args.compiled, correction, tols)))
        return
    if len(args.trees) < 1 or args.repeat < 1 or args.rounds < 1:
        raise SystemExit("need at least one tree, --repeat >= 1 and --rounds >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        trees = [_tree(spec, tmp) for spec in args.trees]
        print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
        res: dict[str, list[dict]] = {name: [] for name, _ in trees}
        cmd = [sys.executable, os.path.abspath(__file__), "--worker", "--problems", args.problems]
        cmd += ["--repeat", str(args.repeat)] + (["--compiled"] if args.compiled else [])
        cmd += ["--correction", args.correction] + (["--tols", args.tols] if args.tols else [])
        for k in range(args.rounds):
            for name, root in trees[k % len(trees) :] + trees[: k % len(trees)]:
                env = dict(os.environ, PYTHONPATH=root)
                out = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tmp, check=False)
                if out.returncode:
                    raise SystemExit(f"{name}: {out.stderr.strip().splitlines()[-1]}")
                rows = json.loads(out.stdout.strip().splitlines()[-1])
                res[name].append({(r["p"], r["tol"]): (r["N"], r["t"]) for r in rows})
        print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    report(trees, res)


def report(trees: list[tuple[str, str]], res: dict[str, list[dict]]) -> None:
    import numpy as np

    ref = trees[0][0]
    keys = list(res[ref][0])
    print(
        "| problem | rtol | "
        + " | ".join(f"{n}: steps, ms" for n, _ in trees)
        + "".join(f" | {n} / {ref}" for n, _ in trees[1:])
        + " |"
    )
    print("|---|---|" + "---|" * (2 * len(trees) - 1))
    for key in keys:
        cells = [
            f"{res[n][0][key][0]}, {statistics.median(r[key][1] for r in res[n]) * 1e3:.3f}" for n, _ in trees
        ]
        for n, _ in trees[1:]:
            q = [a[key][1] / b[key][1] for a, b in zip(res[n], res[ref], strict=True)]
            cells.append(f"{statistics.median(q):.2f} [{min(q):.2f}-{max(q):.2f}]")
        print(f"| {key[0]} | {key[1]:.0e} | " + " | ".join(cells) + " |")
    print("\nCPU = fixed ms + marginal us x steps (least squares over the rtols' medians)\n")
    print("| problem | " + " | ".join(n for n, _ in trees) + " |")
    print("|---|" + "---|" * len(trees))
    for p in dict.fromkeys(k[0] for k in keys):
        cells = []
        for n, _ in trees:
            pts = [(res[n][0][k][0], statistics.median(r[k][1] for r in res[n])) for k in keys if k[0] == p]
            slope, fixed = np.polyfit([a for a, _ in pts], [b for _, b in pts], 1)
            cells.append(f"{fixed * 1e3:.2f} + {slope * 1e6:.2f}")
        print(f"| {p} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
