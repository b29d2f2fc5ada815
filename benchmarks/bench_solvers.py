"""Speed claims of fode's solver, measured in one run.

1. fode PECE against pycaputo PECE on ``D^0.5 y = -y``, y(0) = 1, T = 1, N = 2^15 (same grid,
   same process; target: fode at least 20x faster). Both errors at T against E_0.5(-1) (mpmath).
2. fode PECE from N = 2^14 to 2^20: every run finishes; wall time against N log2 N (local
   exponent log2(t_2N/t_N) close to 1, i.e. far from the O(N^2) of direct summation).
3. PECE microseconds per step of this tree against a baseline revision of
   ``fode/solvers`` (``--baseline-rev``, extracted with ``git archive`` into a temporary package
   and imported beside the current one), interleaved in this process, with the largest
   difference of their solutions.
4. The cost of locating events: ``D^0.5 y = -y`` at N = 2^15 without events, with
   one event function that never fires (the detection cost) and with one that crosses zero 64
   times (``cos(K (1 - y))``), for this tree and the baseline.

Usage: ``python benchmarks/bench_solvers.py [--peer-log2n 15] [--max-log2n 20] [--json FILE]
[--baseline-rev REV] [--no-scaling] [--no-baseline-events]`` (a few minutes on 2 shared cores,
most of it pycaputo and the baseline's event location).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

from fode.reproduce.work_precision import scaling_markdown, speed_ratio_markdown
from fode.studies.speed import scaling, speed_ratio


def load_baseline(rev: str, where: str):
    """``fode/solvers`` of git revision ``rev`` as the package ``fode_baseline_solvers`` (its
    modules import each other relatively, so the copy runs on its own)."""
    root = Path(__file__).resolve().parents[1]
    archive = Path(where) / "solvers.tar"
    subprocess.run(["git", "-C", str(root), "archive", "-o", str(archive), rev, "fode/solvers"], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(where, filter="data")
    pkg = Path(where) / "fode_baseline_solvers"
    (Path(where) / "fode" / "solvers").rename(pkg)
    sys.path.insert(0, where)
    return importlib.import_module("fode_baseline_solvers.solve").solve


def _cpu(fn) -> tuple[float, float, object]:
    c0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return time.process_time() - c0, time.perf_counter() - w0, out


def per_step(solve_new, solve_old, N: int = 2**15, repeats: int = 5) -> dict:
    """PECE on ``D^0.5 y = -y``, T = 1: best CPU and wall seconds of ``repeats`` interleaved runs."""
    fun = lambda t, y: -y  # noqa: E731
    for s in (solve_new, solve_old):
        s(fun, (0, 1), [1.0], 0.5, n_steps=256)
    best = {"new": [math.inf, math.inf], "old": [math.inf, math.inf]}
    ys = {}
    for _ in range(repeats):
        for name, s in (("old", solve_old), ("new", solve_new)):
            cpu, wall, r = _cpu(lambda s=s: s(fun, (0, 1), [1.0], 0.5, n_steps=N))
            best[name] = [min(best[name][0], cpu), min(best[name][1], wall)]
            ys[name] = r.y
    return {
        "N": N,
        "us_per_step_new_cpu": 1e6 * best["new"][0] / N,
        "us_per_step_old_cpu": 1e6 * best["old"][0] / N,
        "us_per_step_new_wall": 1e6 * best["new"][1] / N,
        "us_per_step_old_wall": 1e6 * best["old"][1] / N,
        "ratio_cpu": best["old"][0] / best["new"][0],
        "ratio_wall": best["old"][1] / best["new"][1],
        "max_abs_difference": float(np.max(np.abs(ys["new"] - ys["old"]))),
    }


def event_cost(solve, N: int = 2**15, repeats: int = 2) -> dict:
    """CPU seconds without events, with a never-firing event, and with 64 located crossings."""
    from fode.special.mittag_leffler import mittag_leffler

    y_end = float(mittag_leffler(-1.0, 0.5))
    K = 64 * math.pi / (1.0 - y_end)  # cos(K (1 - y)) has 64 zeros while y falls from 1 to y(1)

    def crossing(t, y):
        return math.cos(K * (1.0 - y[0]))

    def never(t, y):
        return 2.0 - y[0]

    fun = lambda t, y: -y  # noqa: E731
    solve(fun, (0, 1), [1.0], 0.5, n_steps=256, events=crossing)
    out = {}
    for label, ev, reps in (
        ("none", None, repeats),
        ("never", never, repeats),
        ("64 events", crossing, repeats),
    ):
        best = math.inf
        for _ in range(reps):
            cpu, _, r = _cpu(lambda ev=ev: solve(fun, (0, 1), [1.0], 0.5, n_steps=N, events=ev))
            best = min(best, cpu)
        out[label] = best
        if ev is crossing:
            out["found"] = int(r.t_events[0].size)
            out["t_events"] = r.t_events[0].tolist()
    out["ratio_events_to_none"] = out["64 events"] / out["none"]
    out["ratio_events_to_never"] = out["64 events"] / out["never"]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--peer-log2n", type=int, default=15, help="N = 2^K for the pycaputo comparison")
    parser.add_argument("--min-log2n", type=int, default=14)
    parser.add_argument("--max-log2n", type=int, default=20)
    parser.add_argument(
        "--repeats", type=int, default=3, help="best of this many runs per N in the scaling table"
    )
    parser.add_argument("--json", default=None, metavar="FILE", help="also write the results as JSON")
    parser.add_argument(
        "--baseline-rev",
        default="3bc21ca",
        help="git revision whose fode/solvers is the 'before' of the per-step and event tables",
    )
    parser.add_argument("--no-scaling", action="store_true", help="skip the 2^14 .. 2^20 scaling table")
    parser.add_argument(
        "--no-baseline-events",
        action="store_true",
        help="skip the baseline's 64-event run (slow: it re-weights the whole history)",
    )
    args = parser.parse_args(argv)

    result: dict = {
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "load_average_before": os.getloadavg(),
    }
    print("# fode solver speed (D^0.5 y = -y, T = 1, error at T)\n")
    head = speed_ratio(args.peer_log2n)
    result["headline"] = head
    print(speed_ratio_markdown(head) + "\n")
    from fode.solvers.solve import solve as solve_new

    with tempfile.TemporaryDirectory() as tmp:
        solve_old = load_baseline(args.baseline_rev, tmp)
        step = per_step(solve_new, solve_old)
        result["per_step"] = step
        print(
            f"PECE per step at N = {step['N']} (best of 5, interleaved), this tree against {args.baseline_rev}:\n"
        )
        print("| code | us/step CPU | us/step wall |\n|---|---:|---:|")
        print(
            f"| {args.baseline_rev} | {step['us_per_step_old_cpu']:.2f} | {step['us_per_step_old_wall']:.2f} |"
        )
        print(f"| this tree | {step['us_per_step_new_cpu']:.2f} | {step['us_per_step_new_wall']:.2f} |")
        print(
            f"\nratio before/after: {step['ratio_cpu']:.2f} (CPU), {step['ratio_wall']:.2f} (wall); "
            f"max |y_new - y_old| = {step['max_abs_difference']:.1e}\n"
        )
        ev_new = event_cost(solve_new)
        result["events_new"] = ev_new
        ev_old = None if args.no_baseline_events else event_cost(solve_old, repeats=1)
        result["events_old"] = ev_old
        print("Event cost, D^0.5 y = -y, N = 2^15 (CPU s):\n")
        print("| code | no events | never-firing event | 64 located events | 64 / none | 64 / never |")
        print("|---|---:|---:|---:|---:|---:|")
        for name, ev in ((args.baseline_rev, ev_old), ("this tree", ev_new)):
            if ev is not None:
                print(
                    f"| {name} | {ev['none']:.3f} | {ev['never']:.3f} | {ev['64 events']:.3f} ({ev['found']} found) | "
                    f"{ev['ratio_events_to_none']:.2f} | {ev['ratio_events_to_never']:.2f} |"
                )
        if ev_old is not None:
            d = np.max(np.abs(np.array(ev_new["t_events"]) - np.array(ev_old["t_events"])))
            result["events_max_time_difference"] = float(d)
            print(f"\nlocated times: max |t_new - t_old| = {d:.1e}")
        print()
    if not args.no_scaling:
        table = scaling(args.min_log2n, args.max_log2n, repeats=args.repeats, min_seconds=math.inf)
        result["scaling"] = table
        print(scaling_markdown(table))
        exps = [d["local_exponent"] for d in table if d["local_exponent"] is not None]
        overall = math.log(table[-1]["seconds"] / table[0]["seconds"]) / math.log(
            table[-1]["N"] / table[0]["N"]
        )
        nlogn = math.log(
            (table[-1]["N"] * math.log2(table[-1]["N"])) / (table[0]["N"] * math.log2(table[0]["N"]))
        )
        nlogn /= math.log(table[-1]["N"] / table[0]["N"])
        result["overall_exponent"] = overall
        print(
            f"\nOverall exponent d log t / d log N from 2^{args.min_log2n} to 2^{args.max_log2n}: {overall:.3f} "
            f"(N log2 N alone gives {nlogn:.3f}, N^2 gives 2); mean local exponent {sum(exps) / len(exps):.3f}."
        )
    result["load_average_after"] = os.getloadavg()
    print(
        f"\nLoad average (1, 5, 15 min) before {result['load_average_before']}, after {result['load_average_after']} "
        f"({os.cpu_count()} CPUs; other jobs on a shared machine inflate single timings)."
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
