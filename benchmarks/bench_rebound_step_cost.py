"""Rebound CPU per step, a base tree against the working tree interleaved in ONE process.

The numpy path (``FODE_NO_NUMBA=1``) of an error-controlled rebound at ``--rtol`` (default
1e-8) and of the fixed-step default, ``Fractional(1e5, 10, a)`` for a = 0.2, 0.3, 0.4 and
``LinearSpringDashpot(1e5, 10)``, m = 0.01 kg, v = 1 m/s. Both trees are imported into the
same process (their ``fode`` modules swapped in ``sys.modules`` before each call, so the lazy
imports inside the package resolve to the tree being timed), and every round times base
adaptive, base fixed, now adaptive, now fixed in turn: the VM's drift hits both alike. Per case
it prints the steps, the median CPU per step of each run, the median over rounds of
adaptive / fixed (issue 17's target: <= 1) and of base / now for the adaptive run, and whether
the two trees' runs are the same (steps, rejections, evaluations, e, contact time).

    FODE_NO_NUMBA=1 python benchmarks/bench_rebound_step_cost.py --base 44411d4 --pairs 7
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from _source_trees import ROOT, SourceTree, base_tree, check_imported  # (benchmarks/)

CASES = ("0.2", "0.3", "0.4", "linear")


class Tree(SourceTree):
    """One source tree's ``fode``, importable again and again in this process."""

    def __init__(self, root: str) -> None:
        super().__init__(root)
        self.use()
        import fode.contact  # noqa: F401  (this tree's, by the path set in use)
        import fode.contact.laws  # noqa: F401

        rebound = sys.modules["fode.contact"].rebound
        laws = sys.modules["fode.contact.laws"]
        for law in (laws.Fractional(1e5, 10, 0.3), laws.LinearSpringDashpot(1e5, 10)):  # (lazy imports)
            rebound(law, 0.01, 1.0, rtol=1e-5)
            rebound(law, 0.01, 1.0)
        self.keep()

    def use(self):
        super().use()
        return sys.modules.get("fode.contact"), sys.modules.get("fode.contact.laws")

    def run(self, case: str, rtol: float | None):
        contact, laws = self.use()
        law = laws.LinearSpringDashpot(1e5, 10) if case == "linear" else laws.Fractional(1e5, 10, float(case))
        t = time.process_time()
        res = contact.rebound(law, 0.01, 1.0) if rtol is None else contact.rebound(law, 0.01, 1.0, rtol=rtol)
        cpu = time.process_time() - t
        self.keep()
        return cpu, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=None, help="base commit (git archive of this repository)")
    ap.add_argument("--base-dir", default=None, help="an extracted base tree instead of --base")
    ap.add_argument("--pairs", type=int, default=7, help="timed rounds (>= 1)")
    ap.add_argument("--rtol", type=float, default=1e-8)
    args = ap.parse_args()
    if os.environ.get("FODE_NO_NUMBA") != "1":
        sys.exit("run with FODE_NO_NUMBA=1: this benchmark times the numpy path")
    if args.pairs < 1:
        sys.exit("--pairs must be >= 1")
    base_dir = base_tree(args.base, args.base_dir)
    trees = {"base": Tree(base_dir), "now": Tree(ROOT)}
    check_imported(trees)  # (each tree's own package, not the installed one)
    print(
        f"base {args.base or base_dir} against {ROOT}; rtol {args.rtol:g}; {args.pairs} rounds; load {os.getloadavg()}"
    )
    print(
        "| case | code | adaptive steps | us/step | fixed steps | us/step | adaptive / fixed | same run as base |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for case in CASES:
        cpu: dict = {(c, k): [] for c in trees for k in ("ad", "fx")}
        runs = {}
        for _ in range(args.pairs):
            for code, tree in trees.items():
                t_ad, r_ad = tree.run(case, args.rtol)
                t_fx, r_fx = tree.run(case, None)
                cpu[(code, "ad")].append(t_ad)
                cpu[(code, "fx")].append(t_fx)
                runs[code] = (r_ad, r_fx)
        key = {
            c: (r.nsteps, r.nrejected, r.nfev, r.restitution, r.contact_time) for c, (r, _) in runs.items()
        }
        for code in trees:
            r_ad, r_fx = runs[code]
            ad, fx = cpu[(code, "ad")], cpu[(code, "fx")]
            ratio = statistics.median([a / f for a, f in zip(ad, fx, strict=True)])
            print(
                f"| {case} | {code} | {r_ad.nsteps} | {statistics.median(ad) / r_ad.nsteps * 1e6:.2f} | "
                f"{r_fx.nsteps} | {statistics.median(fx) / r_fx.nsteps * 1e6:.2f} | {ratio:.2f} | "
                f"{'-' if code == 'base' else key['base'] == key['now']} |"
            )
        speed = statistics.median(
            [b / n for b, n in zip(cpu[("base", "ad")], cpu[("now", "ad")], strict=True)]
        )
        print(f"|  | base / now, adaptive CPU | {speed:.2f} |  |  |  |  |  |", flush=True)
    print(f"load at the end {os.getloadavg()}")


if __name__ == "__main__":
    main()
