"""Mutation table of the one solver core (issue 17): which default tests see each constant.

Each mutation changes one thing in the core, on a fresh copy of the committed tree (``git
archive HEAD`` into a temporary folder; the working tree is not touched), and runs the default
tests of the solver test files there (``PYTHONPATH`` set to the copy, so ``fode`` is imported
from it); the script prints the failing tests of each mutation. The mutations:

* ``estimate``: the error-estimate constant ``a / Gamma(a + 3)`` of ``control.estimate_constant``
  becomes ``a / Gamma(a + 2)`` (read by the adaptive loop and the stepper);
* ``locate``: the one event-location tolerance ``events.LOCATE_TOL`` goes from ``4 eps`` to 1e-6;
* ``soe``: the SOE lattice step ``history.soe.soe_lattice_step`` doubles (half the nodes for
  the same range).

``none`` (the copy unchanged) must fail nothing. Usage:
``python benchmarks/bench_core_mutations.py [--only NAME ...]`` (about 4 minutes a mutation on
2 shared cores).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: name -> (file, text, replacement); each text occurs exactly once in its file
MUTATIONS = {
    "none": ("fode/solvers/control.py", "return a / gamma(a + 3.0)", "return a / gamma(a + 3.0)"),
    "estimate": ("fode/solvers/control.py", "return a / gamma(a + 3.0)", "return a / gamma(a + 2.0)"),
    "locate": ("fode/solvers/events.py", "LOCATE_TOL = 4 * np.finfo(float).eps", "LOCATE_TOL = 1e-6"),
    "soe": (
        "fode/solvers/history/soe.py",
        "return math.pi**2 / (-math.log(tol) + 4.0)",
        "return 2.0 * math.pi**2 / (-math.log(tol) + 4.0)",
    ),
}

#: the solver test files (default tests only: the slow ones stay deselected)
TEST_PATTERNS = (
    "test_solve*.py",
    "test_stepper*.py",
    "test_event*.py",
    "test_adaptive*.py",
    "test_flmm_order.py",
    "test_eoc_rule.py",
    "test_kernels*.py",
    "test_soe*.py",
    "test_tolerances.py",
    "test_result_vocabulary.py",
    "test_exact.py",
)


def run_mutation(name: str, where: Path) -> list[str]:
    """The failing test ids of mutation ``name`` on a copy of HEAD under ``where``."""
    file, old, new = MUTATIONS[name]
    tree = where / name
    tree.mkdir()
    archive = where / f"{name}.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), "HEAD"], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    (tree / "fode" / "verification").symlink_to(tree / "verification")  # as the install maps it
    path = tree / file
    text = path.read_text()
    if text.count(old) != 1:
        raise SystemExit(f"mutation {name}: {old!r} does not occur exactly once in {file}")
    path.write_text(text.replace(old, new))
    tests = sorted(str(p.relative_to(tree)) for pat in TEST_PATTERNS for p in (tree / "tests").glob(pat))
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--tb=no", "-rf", *tests],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
    )
    return sorted(
        {
            re.sub(r" - .*", "", line[len("FAILED ") :])
            for line in done.stdout.splitlines()
            if line.startswith("FAILED ")
        }
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=sorted(MUTATIONS), help="run only these mutations")
    args = parser.parse_args()
    names = args.only or list(MUTATIONS)
    rows = []
    with tempfile.TemporaryDirectory() as where:
        for name in names:
            failed = run_mutation(name, Path(where))
            rows.append((name, failed))
            print(f"{name}: {len(failed)} failing", flush=True)
    print("\n| mutation | change | failing default tests |")
    print("|---|---|---|")
    for name, failed in rows:
        file, old, new = MUTATIONS[name]
        change = "none" if old == new else f"`{file}`: `{old}` -> `{new}`"
        print(f"| {name} | {change} | {len(failed)} |")
    for name, failed in rows:
        if failed:
            print(f"\n{name}:")
            for test in failed:
                print(f"  {test}")


if __name__ == "__main__":
    main()
