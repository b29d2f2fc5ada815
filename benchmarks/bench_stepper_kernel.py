"""Per-step cost and memory of the CaputoStepper kernel, as ratios measured in the same run.

    python benchmarks/bench_stepper_kernel.py [--baseline-src DIR] [--repeats 3]
        [--steps 8192] [--column 1000] [--column-steps 200] [--direct-steps 6000]

1. One component: ``D^a y = -y`` (a = 0.3, 0.7) on [0, 20], uniform steps, SOE history:
   microseconds per ``CaputoStepper.step`` against ``fode.solve(method="pece")`` on the same
   grid (both in the same process, alternated, best of the repeats).
2. The column of ``bench_scenes.py``: a fractional law (one memory component per contact)
   against the linear law (no memory), microseconds per contact-step.
3. ``history="direct"``: memory traced by ``tracemalloc`` after ``--direct-steps`` steps
   (the stepper's own state is two rows of ``f`` values per step).

Every measurement runs in a fresh subprocess. With ``--baseline-src DIR`` (a directory holding
another version of the ``fode`` package, e.g. ``git archive <rev> fode | tar -x -C DIR``) each
one also runs on that version, alternating with this tree's, and the ratios are printed.
Check the machine load (``uptime``): only ratios from the same run are comparable.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


# ------------------------------------------------------------------ workers ---
def _one(a: float, steps: int, repeats: int) -> dict:
    import fode
    from fode import CaputoStepper

    def fun(t, y):
        return -y

    T = 20.0
    h = T / steps
    fode.solve(fun, (0.0, T), [1.0], a, n_steps=256, method="pece")  # warm-up: first-call setup
    warm = CaputoStepper(fun, 0.0, [1.0], a)
    for _ in range(256):
        warm.step(h)
    best_st = best_pece = np.inf
    y_st = y_pece = None
    for _ in range(repeats):
        st = CaputoStepper(fun, 0.0, [1.0], a)
        t0 = time.perf_counter()
        for _ in range(steps):
            st.step(h)
        best_st = min(best_st, (time.perf_counter() - t0) / steps)
        t0 = time.perf_counter()
        res = fode.solve(fun, (0.0, T), [1.0], a, n_steps=steps, method="pece")
        best_pece = min(best_pece, (time.perf_counter() - t0) / steps)
        y_st, y_pece = float(st.y[0]), float(res.y[0, -1])
    return {"stepper_us": 1e6 * best_st, "pece_us": 1e6 * best_pece, "y_stepper": y_st, "y_pece": y_pece}


def _column(n: int, steps: int, repeats: int) -> dict:
    sys.path.insert(0, str(HERE))
    from bench_scenes import _linear_kc, column

    from fode.contact import Fractional, LinearSpringDashpot

    lin = frac = None
    for _ in range(repeats):
        b = column(n, LinearSpringDashpot(*_linear_kc()), steps)
        f = column(n, Fractional(*_linear_kc(), 0.3), steps)
        lin = b if lin is None or b["us_per_contact_step"] < lin["us_per_contact_step"] else lin
        frac = f if frac is None or f["us_per_contact_step"] < frac["us_per_contact_step"] else frac
    return {
        "linear_us": lin["us_per_contact_step"],
        "fractional_us": frac["us_per_contact_step"],
        "energy_error_fractional": frac["energy_error"],
        "contact_steps": frac["contact_steps"],
    }


def _direct_memory(steps: int) -> dict:
    import tracemalloc

    from fode import CaputoStepper

    st = CaputoStepper(lambda t, y: np.sin(3 * t) - 0.5 * y, 0.0, [1.0], 0.5, history="direct")
    tracemalloc.start()
    t0 = time.perf_counter()
    for k in range(steps):
        st.step(1e-3 * (1 + 0.5 * np.sin(k)))
    wall = time.perf_counter() - t0
    cur, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {"current_MB": cur / 1e6, "peak_MB": peak / 1e6, "wall_s": wall, "y": float(st.y[0])}


def _worker(kind: str, args) -> dict:
    if kind.startswith("one:"):
        return _one(float(kind[4:]), args.steps, args.repeats)
    if kind == "column":
        return _column(args.column, args.column_steps, args.repeats)
    if kind == "memory":
        return _direct_memory(args.direct_steps)
    raise ValueError(kind)


# ------------------------------------------------------------------- driver ---
def _run(kind: str, src: Path, args) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src))
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--worker",
        kind,
        "--repeats",
        str(args.repeats),
        "--steps",
        str(args.steps),
        "--column",
        str(args.column),
        "--column-steps",
        str(args.column_steps),
        "--direct-steps",
        str(args.direct_steps),
    ]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True, cwd="/")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-src", type=Path, default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=8192)
    ap.add_argument("--column", type=int, default=1000)
    ap.add_argument("--column-steps", type=int, default=200)
    ap.add_argument("--direct-steps", type=int, default=6000)
    ap.add_argument("--skip", nargs="*", default=[], choices=["one", "column", "memory"])
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(_worker(args.worker, args)))
        return
    print(
        f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} "
        f"on {os.cpu_count()} cores"
    )
    trees = {"this": ROOT} | ({"baseline": args.baseline_src.resolve()} if args.baseline_src else {})
    kinds = (
        ([] if "one" in args.skip else ["one:0.3", "one:0.7"])
        + ([] if "column" in args.skip else ["column"])
        + ([] if "memory" in args.skip else ["memory"])
    )
    for kind in kinds:
        res = {name: _run(kind, src, args) for name, src in trees.items()}
        if kind.startswith("one:"):
            for name, r in res.items():
                print(
                    f"one component a={kind[4:]} [{name}]: stepper {r['stepper_us']:.2f} us/step, "
                    f"fode.solve PECE {r['pece_us']:.2f} us/step, ratio "
                    f"{r['stepper_us'] / r['pece_us']:.2f} (y(20): {r['y_stepper']:.12g} vs "
                    f"{r['y_pece']:.12g})"
                )
            if "baseline" in res:
                print(
                    f"  stepper after/before: {res['this']['stepper_us'] / res['baseline']['stepper_us']:.3f}"
                )
        elif kind == "column":
            for name, r in res.items():
                print(
                    f"column of {args.column} [{name}]: linear {r['linear_us']:.2f}, fractional "
                    f"{r['fractional_us']:.2f} us/contact-step, ratio "
                    f"{r['fractional_us'] / r['linear_us']:.2f} (energy residual "
                    f"{r['energy_error_fractional']:.2e})"
                )
            if "baseline" in res:
                print(
                    f"  fractional after/before: "
                    f"{res['this']['fractional_us'] / res['baseline']['fractional_us']:.3f}"
                )
        else:
            for name, r in res.items():
                print(
                    f"direct history, {args.direct_steps} steps [{name}]: traced memory "
                    f"{r['current_MB']:.2f} MB (peak {r['peak_MB']:.2f} MB), {r['wall_s']:.2f} s, "
                    f"y = {r['y']:.15g}"
                )


if __name__ == "__main__":
    main()
