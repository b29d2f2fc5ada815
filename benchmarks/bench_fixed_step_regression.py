"""Fixed-step results of this tree against a baseline revision (issue 17: one solver core).

Every method of :func:`fode.solve` (``pi-rect``, ``pece``, ``pi-trap``, ``flmm-trap``,
``flmm-bdf2``) runs on every problem of the exact catalogue (:func:`fode.verification.exact.catalogue`)
at ``N = 2^12`` uniform steps (``jac`` given to the implicit methods, as in the convergence
study), once with this tree's ``fode`` and once with the ``fode`` package of ``--baseline-rev``
(default ``a446996``, the tree before the one-core layout), extracted by ``git archive`` into a
temporary folder. Each side runs in its own subprocess with ``PYTHONPATH`` set to its tree (the
catalogue module itself, ``verification/exact.py``, is loaded from this tree by both, so the
problems are the same objects). The script prints, per method, the largest relative difference
over the catalogue: ``max_i max_t |y_new - y_old| / max_t |y_old|`` per component ``i`` (the
difference against the solution's size; a pointwise ratio is meaningless where a solution
crosses zero). Target: <= 1e-13 for every method.

With ``--timing`` it also times (CPU time), for both trees, interleaved (new, old, new, old, ...
in fresh processes, ``--repeats`` each; inside each the best of 5 uniform and 2 stepper runs;
the best kept): uniform ``pece`` at ``N = 2^14`` on
``D^0.5 y = -y`` (``fode.solve``); a :class:`fode.CaputoStepper` (``pece``, SOE history) of
20,000 fixed steps of 1e-3 on the same equation with one vector event function watched
(``step(h, events=...)``, two roots on the way); and the same stepper's error-controlled
``advance`` to ``t = 20`` at ``rtol = 1e-6``. It prints each time and the ratio new/old.

Usage: ``python benchmarks/bench_fixed_step_regression.py [--baseline-rev REV] [--log2n 12]
[--timing] [--repeats 3]`` (about a minute on 2 shared cores; two more with ``--timing``).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
METHODS = ("pi-rect", "pece", "pi-trap", "flmm-trap", "flmm-bdf2")
JAC_METHODS = ("pi-trap", "flmm-trap", "flmm-bdf2")


def _catalogue():
    """The exact catalogue, loaded from this tree's ``verification/exact.py`` by path (it imports
    only numpy, scipy and mpmath), whichever ``fode`` is on the path."""
    spec = importlib.util.spec_from_file_location("_exact_catalogue", ROOT / "verification" / "exact.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.catalogue()


def worker(out: str, n: int) -> None:
    """Run every method on every catalogue problem with the ``fode`` on ``sys.path``; save the
    solutions to ``out`` (``.npz``, written under a temporary name and renamed)."""
    import fode

    print(f"fode from {Path(fode.__file__).parent}", flush=True)
    arrays = {}
    for prob in _catalogue():
        for m in METHODS:
            opts = {"jac": prob.jac} if prob.jac is not None and m in JAC_METHODS else {}
            r = fode.solve(prob.fun, prob.t_span, prob.y0, prob.alpha, n_steps=n, method=m, **opts)
            arrays[f"{prob.name}|{m}"] = np.asarray(r.y, dtype=float)
    tmp = out + ".tmp.npz"
    np.savez(tmp, **arrays)
    os.replace(tmp, out)


def time_worker() -> None:
    """Print the timings of the ``--timing`` runs (JSON, seconds) with the ``fode`` on the path."""
    import fode

    def decay(t, y):
        return -y

    def uniform():
        fode.solve(decay, (0.0, 1.0), [1.0], 0.5, n_steps=2**14, method="pece")

    def events(t, y):
        return np.array([y[0] - 0.5, y[0] - 0.25])

    events.direction = -1.0  # type: ignore[attr-defined]

    def stepper_fixed():
        st = fode.CaputoStepper(decay, 0.0, [1.0], 0.5, method="pece")
        for _ in range(20_000):
            st.step(1e-3, events=events)

    def stepper_adaptive():
        st = fode.CaputoStepper(decay, 0.0, [1.0], 0.5, method="pece")
        st.advance(20.0, rtol=1e-6, atol=1e-9)

    out = {}
    runs = (
        ("uniform", uniform, 5),
        ("stepper_fixed", stepper_fixed, 2),
        ("stepper_adaptive", stepper_adaptive, 2),
    )
    uniform()  # warm-up (imports, caches)
    for name, fn, k in runs:  # CPU time (steadier than wall time on shared cores), best of k
        best = math.inf
        for _ in range(k):
            t0 = time.process_time()
            fn()
            best = min(best, time.process_time() - t0)
        out[name] = best
    print("TIMES " + json.dumps(out), flush=True)


def _timings(tree: Path) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--time-worker"],
        env=env,
        check=True,
        cwd=tree,
        capture_output=True,
        text=True,
    )
    line = [x for x in done.stdout.splitlines() if x.startswith("TIMES ")][-1]
    return json.loads(line[len("TIMES ") :])


def _run_side(tree: Path, out: Path, n: int) -> dict[str, np.ndarray]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    subprocess.run(
        [
            sys.executable,
            str(Path(__file__).resolve()),
            "--worker",
            str(out),
            "--log2n",
            str(n.bit_length() - 1),
        ],
        env=env,
        check=True,
        cwd=tree,
    )
    with np.load(out) as data:
        return {k: data[k] for k in data.files}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-rev", default="a446996")
    parser.add_argument("--log2n", type=int, default=12)
    parser.add_argument("--timing", action="store_true", help="also time both trees (interleaved)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--time-worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    n = 2**args.log2n
    if args.worker:
        worker(args.worker, n)
        return
    if args.time_worker:
        time_worker()
        return
    with tempfile.TemporaryDirectory() as where:
        base = Path(where) / "baseline"
        base.mkdir()
        archive = Path(where) / "fode.tar"
        subprocess.run(
            ["git", "-C", str(ROOT), "archive", "-o", str(archive), args.baseline_rev, "fode"], check=True
        )
        with tarfile.open(archive) as tar:
            tar.extractall(base, filter="data")
        new = _run_side(ROOT, Path(where) / "new.npz", n)
        old = _run_side(base, Path(where) / "old.npz", n)
        times: dict[str, list[dict[str, float]]] = {"new": [], "old": []}
        if args.timing:
            for _ in range(args.repeats):
                times["new"].append(_timings(ROOT))
                times["old"].append(_timings(base))
    print(f"\nN = 2^{args.log2n}: this tree against {args.baseline_rev}, every catalogue problem")
    print("| method | max relative difference | problem | max absolute difference |")
    print("|---|---|---|---|")
    worst_all = 0.0
    for m in METHODS:
        worst, where_worst, worst_abs = 0.0, "", 0.0
        for key in old:
            name, method = key.split("|")
            if method != m:
                continue
            a, b = old[key], new[key]
            if a.shape != b.shape:
                raise SystemExit(f"{key}: shapes differ, {a.shape} against {b.shape}")
            diff = np.max(np.abs(b - a), axis=1)
            rel = float(np.max(diff / np.maximum(np.max(np.abs(a), axis=1), 1e-300)))
            worst_abs = max(worst_abs, float(np.max(diff)))
            if rel > worst or not where_worst:
                worst, where_worst = rel, name if rel > 0 else "(all equal)"
        worst_all = max(worst_all, worst)
        print(f"| {m} | {worst:.3g} | {where_worst} | {worst_abs:.3g} |")
    print(
        f"\nlargest over all methods: {worst_all:.3g} ({'within' if worst_all <= 1e-13 else 'ABOVE'} 1e-13)"
    )
    if args.timing:
        print(
            f"\nCPU time (process_time), best over {args.repeats} interleaved processes (load {os.getloadavg()[0]:.2f} at the end)"
        )
        print(f"| run | this tree (s) | {args.baseline_rev} (s) | ratio |")
        print("|---|---|---|---|")
        for key in times["new"][0]:
            a = min(t[key] for t in times["new"])
            b = min(t[key] for t in times["old"])
            print(f"| {key} | {a:.3f} | {b:.3f} | {a / b:.3f} |")


if __name__ == "__main__":
    main()
