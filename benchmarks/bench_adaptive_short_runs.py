"""CPU per step of SHORT adaptive runs, a base tree against the working tree in ONE process.

Short runs (loose tolerances, 50-400 steps) take nearly every step at a new lattice index, so
their per-step cost includes deriving that index's factor rows. Adaptive ``pece`` on catalogue
problems (:func:`fode.verification.exact.catalogue`) at ``--rtols`` (default 1e-4, 1e-5), with
``atol = rtol``; with ``--compiled`` the right-hand sides are the numba twins of
``compiled_catalogue.py`` (the compiled adaptive loops take part), else the numpy path
(``FODE_NO_NUMBA=1`` required). Both trees are imported into the same process (their ``fode``
modules swapped in ``sys.modules`` before each call), and every round times base then now for
each case in turn, so the VM's drift hits both alike. ``--cold`` empties the working tree's
process-wide factor rows (``lattice_table._ROWS``) before each of its timed runs: the cost of a
process's first run on its kernel. Per case: steps, median CPU per step of each tree, the median
over rounds of base / now, and whether the runs are the same (t, y, steps, rejections, calls).

    FODE_NO_NUMBA=1 python benchmarks/bench_adaptive_short_runs.py --base f267493 --rounds 7
    python benchmarks/bench_adaptive_short_runs.py --base f267493 --rounds 7 --compiled
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from _source_trees import HERE, ROOT, SourceTree, base_tree, check_imported  # (benchmarks/)

PROBLEMS = ("relax-a0.3", "relax-a0.5", "relax-a1.5", "contact-system-a0.5", "multi-order-(0.6,1)")


class Tree(SourceTree):
    """One source tree's ``fode``, importable again and again in this process."""

    def __init__(self, root: str, compiled: bool) -> None:
        super().__init__(root)
        self.use()
        import fode  # noqa: F401  (this tree's, by the path set in use)
        import fode.solvers.history.lattice_table  # noqa: F401
        import fode.verification.exact  # noqa: F401

        self.problems = {p.name: p for p in sys.modules["fode.verification.exact"].catalogue()}
        self.funs = {name: self.problems[name].fun for name in PROBLEMS}
        if compiled:
            sys.path.insert(0, HERE)
            from compiled_catalogue import twin

            self.funs = {name: twin(self.problems[name]) for name in PROBLEMS}
        for name in PROBLEMS:  # (lazy imports, compilation)
            self.solve(name, 1e-4)
        self.keep()

    def use(self):
        super().use()
        return sys.modules.get("fode")

    def solve(self, name: str, rtol: float):
        p = self.problems[name]
        return sys.modules["fode"].solve(
            self.funs[name], p.t_span, p.y0, p.alpha, method="pece", rtol=rtol, atol=rtol
        )

    def run(self, name: str, rtol: float, cold: bool):
        self.use()
        rows = getattr(sys.modules["fode.solvers.history.lattice_table"], "_ROWS", None)
        if cold and rows is not None:
            rows.clear()
        t = time.process_time()
        res = self.solve(name, rtol)
        cpu = time.process_time() - t
        self.keep()
        return cpu, res


def _same(a, b) -> bool:
    import numpy as np

    return (
        (a.nsteps, a.nrejected, a.nfev, a.status) == (b.nsteps, b.nrejected, b.nfev, b.status)
        and np.array_equal(a.t, b.t)
        and np.array_equal(a.y, b.y)
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=None, help="base commit (git archive of this repository)")
    ap.add_argument("--base-dir", default=None, help="an extracted base tree instead of --base")
    ap.add_argument("--rounds", type=int, default=7, help="timed rounds (>= 1)")
    ap.add_argument("--rtols", default="1e-4,1e-5", help="comma-separated rtols")
    ap.add_argument("--compiled", action="store_true", help="numba twins of the right-hand sides")
    ap.add_argument("--cold", action="store_true", help="empty the process's factor rows before each run")
    args = ap.parse_args()
    if not args.compiled and os.environ.get("FODE_NO_NUMBA") != "1":
        sys.exit("run with FODE_NO_NUMBA=1 for the numpy path (or give --compiled)")
    if args.compiled and os.environ.get("FODE_NO_NUMBA") == "1":
        sys.exit("--compiled needs numba: unset FODE_NO_NUMBA")
    if args.rounds < 1:
        sys.exit("--rounds must be >= 1")
    rtols = [float(x) for x in args.rtols.split(",")]
    base_dir = base_tree(args.base, args.base_dir)
    trees = {"base": Tree(base_dir, args.compiled), "now": Tree(ROOT, args.compiled)}
    check_imported(trees)  # (each tree's own package, not the installed one)
    path = "compiled" if args.compiled else "numpy"
    print(
        f"base {args.base or base_dir} against {ROOT}; {path} path; {'cold' if args.cold else 'warm'} rows; "
        f"{args.rounds} rounds; load {os.getloadavg()}"
    )
    print("| problem | rtol | steps | base us/step | now us/step | base / now | same run |")
    print("|---|---|---|---|---|---|---|")
    for name in PROBLEMS:
        for rtol in rtols:
            cpu: dict = {c: [] for c in trees}
            runs = {}
            for _ in range(args.rounds):
                for code, tree in trees.items():
                    t, r = tree.run(name, rtol, args.cold)
                    cpu[code].append(t)
                    runs[code] = r
            n = runs["now"].nsteps
            ratio = statistics.median([b / w for b, w in zip(cpu["base"], cpu["now"], strict=True)])
            print(
                f"| {name} | {rtol:g} | {n} | {statistics.median(cpu['base']) / runs['base'].nsteps * 1e6:.1f} | "
                f"{statistics.median(cpu['now']) / n * 1e6:.1f} | {ratio:.2f} | {_same(runs['base'], runs['now'])} |",
                flush=True,
            )
    print(f"load at the end {os.getloadavg()}")


if __name__ == "__main__":
    main()
