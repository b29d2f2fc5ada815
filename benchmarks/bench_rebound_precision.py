"""Rebound work-precision: the restitution's error against CPU time, a sweep of fixed steps and a
sweep of rtol, timed in turns in one process.

    python benchmarks/bench_rebound_precision.py [--repeat 5] [--paths numpy,numba]
        [--cases a0.2,a0.3,a0.4,linear] [--steps 1000,1414,...] [--rtols 1e-5,...]

Issue 17's target: "Rebound at rtol = 1e-8: e within 1e-7 of the Mittag-Leffler value in at most
the fixed default's wall time". One rtol against one step compares two accuracies; this benchmark
measures the whole curve of each, so that the two can be compared at EQUAL error of e.

Cases: ``rebound(Fractional(1e5, 10, a), 0.01, 1.0)`` for a = 0.2, 0.3, 0.4, and
``LinearSpringDashpot(1e5, 10)`` (no gravity). Fixed steps ``h = scale / N``
(``scale = contact_time_scale``; the default is ``N = DEFAULT_STEPS_PER_CONTACT = 8000``) and
error control ``rtol`` (``atol`` the default scaled one). The error is ``|e - e_ref|`` against
:func:`fode.contact.analytic.analytic_rebound` (mpmath Mittag-Leffler / closed form).

Timing (the machine is a VM whose speed drifts up to 2x within minutes): each case runs in a
subprocess (``FODE_NO_NUMBA=1`` for the numpy path), which first takes one warm-up run of each
method and then ``--repeat`` rounds; in each round every point runs once, the fixed and the
error-controlled points in turns (cheapest first, the order of each pair alternating between
rounds). Times are CPU seconds (``time.process_time``; the runs are single-threaded). Per round,
the CPU time each method needs for an error ``<= target`` is interpolated on the log-log curve
between the last point above the target and the first at or below it (in cost order); the
ratio adaptive / fixed at equal error is taken per round, and its median and min over the rounds
are printed. "cheapest" is the cheapest measured point that reaches the target. The last column
compares the error-controlled run at that error with the fixed default (N = 8000) of the same round:
issue 17's target read at its accuracy (e within 1e-7) rather than at rtol = 1e-8.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time
from itertools import zip_longest

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
K, C, M, V = 1.0e5, 10.0, 0.01, 1.0
CASES = ("a0.2", "a0.3", "a0.4", "linear")
STEPS = (1000, 1414, 2000, 2828, 4000, 5657, 8000, 11314, 16000, 22627, 32000)
RTOLS = tuple(10.0 ** (-k / 2) for k in range(10, 19))  # 1e-5, 3.2e-6, ..., 1e-9
TARGETS = (1e-7, 1e-8)


# ------------------------------------------------------------------------ worker side ---
def _law(case: str):
    from fode.contact import Fractional, LinearSpringDashpot

    return LinearSpringDashpot(K, C) if case == "linear" else Fractional(K, C, float(case[1:]))


def work(case: str, steps: list[int], rtols: list[float], repeat: int) -> dict:
    """Every point of ``case`` once to warm up, then ``repeat`` rounds of all points in turns."""
    from fode.contact.analytic import analytic_rebound
    from fode.contact.rebound import contact_time_scale, rebound
    from fode.solvers.kernels.jit import numba_enabled

    law = _law(case)
    ref = analytic_rebound(law, M, V).restitution
    scale = contact_time_scale(law.at_onset(V, 1), M, V)
    fixed = [("fixed", N, lambda N=N: rebound(law, M, V, h=scale / N)) for N in steps]
    adaptive = [("rtol", r, lambda r=r: rebound(law, M, V, rtol=r)) for r in rtols]
    rebound(law, M, V, h=scale / steps[0])  # warm-up (imports, numba's cache)
    rebound(law, M, V, rtol=rtols[0])
    points: dict[tuple, dict] = {}
    for k in range(repeat):
        for pair in zip_longest(fixed, adaptive):
            pair = [p for p in pair if p is not None]
            for kind, x, fn in pair if k % 2 == 0 else pair[::-1]:
                t0 = time.process_time()
                r = fn()
                dt = time.process_time() - t0
                pt = points.setdefault((kind, x), dict(kind=kind, x=x, times=[]))
                pt["times"].append(dt)
                if "e" not in pt:
                    pt.update(e=r.restitution, err=r.restitution - ref, steps=r.nsteps, nfev=r.nfev)
                elif r.restitution != pt["e"] or r.nsteps != pt["steps"]:
                    pt["unstable"] = True  # a run that does not repeat itself (never seen)
    return dict(case=case, ref=ref, numba=numba_enabled(), points=list(points.values()))


# ------------------------------------------------------------------------ driver side ---
def run_case(case: str, path: str, args) -> dict:
    env = dict(os.environ, PYTHONPATH=HERE)
    env.pop("FODE_NO_NUMBA", None)
    if path == "numpy":
        env["FODE_NO_NUMBA"] = "1"
    job = json.dumps([case, args.steps, args.rtols, args.repeat])
    done = subprocess.run(
        [sys.executable, os.path.abspath(__file__), "--worker", job],
        env=env,
        capture_output=True,
        text=True,
    )
    if done.returncode:
        raise SystemExit(f"{case} ({path}) failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def reach(
    points: list[dict], target: float, key: str = "times"
) -> tuple[list[float] | None, float | None, dict | None]:
    """Per round, the time (or with ``key='steps'`` the steps) at which ``points`` (one method, in
    cost order) reach ``|err| <= target``, interpolated in log-log; also the interpolated steps and
    the cheapest measured point reaching it. ``(None, None, None)`` if no point reaches it."""
    errs = [abs(p["err"]) for p in points]
    first = next((i for i, e in enumerate(errs) if e <= target), None)
    if first is None:
        return None, None, None
    cheapest = min(
        (p for p in points if abs(p["err"]) <= target), key=lambda p: statistics.median(p["times"])
    )
    if first == 0:  # the cheapest point is already below: an upper bound
        return list(points[0]["times"]), float(points[0]["steps"]), cheapest
    lo, hi = points[first - 1], points[first]
    w = (math.log(target) - math.log(errs[first - 1])) / (math.log(errs[first]) - math.log(errs[first - 1]))

    def between(a: float, b: float) -> float:
        return math.exp(math.log(a) + w * (math.log(b) - math.log(a)))

    times = [between(a, b) for a, b in zip(lo["times"], hi["times"], strict=True)]
    return times, between(lo["steps"], hi["steps"]), cheapest


def _label(p: dict) -> str:
    return f"N={p['x']}" if p["kind"] == "fixed" else f"rtol={p['x']:.1e}"


def report(res: dict, path: str) -> list[dict]:
    pts = res["points"]
    fixed = sorted((p for p in pts if p["kind"] == "fixed"), key=lambda p: p["x"])
    ada = sorted((p for p in pts if p["kind"] == "rtol"), key=lambda p: -p["x"])
    print(f"\n### {res['case']}, {path} path (e_ref = {res['ref']:.15f})\n")
    print("| run | steps | nfev | e - e_ref | CPU s median | CPU s min | us/step |")
    print("|---|---|---|---|---|---|---|")
    for p in fixed + ada:
        med = statistics.median(p["times"])
        flag = " (runs differ)" if p.get("unstable") else ""
        print(
            f"| {_label(p)}{flag} | {p['steps']} | {p['nfev']} | {p['err']:+.2e} | {med:.4f} | "
            f"{min(p['times']):.4f} | {1e6 * med / p['steps']:.1f} |"
        )
    default = next((p for p in fixed if p["x"] == 8000), None)
    rows = []
    for target in TARGETS:
        tf, sf, cf = reach(fixed, target)
        ta, sa, ca = reach(ada, target)
        row = dict(case=res["case"], path=path, target=target)
        if tf is not None:
            row.update(fixed_s=statistics.median(tf), fixed_steps=sf, fixed_cheapest=cf)
        if ta is not None:
            row.update(rtol_s=statistics.median(ta), rtol_steps=sa, rtol_cheapest=ca)
        if tf is not None and ta is not None:
            ratios = [a / f for a, f in zip(ta, tf, strict=True)]
            row.update(ratio=statistics.median(ratios), ratio_min=min(ratios), ratio_max=max(ratios))
            row["cheapest_ratio"] = statistics.median(ca["times"]) / statistics.median(cf["times"])
        if ta is not None and default is not None:
            ratios = [a / f for a, f in zip(ta, default["times"], strict=True)]
            row.update(
                to_default=statistics.median(ratios), to_default_min=min(ratios), to_default_max=max(ratios)
            )
        rows.append(row)
    at8 = next((p for p in ada if abs(p["x"] / 1e-8 - 1) < 1e-9), None)
    if default is not None and at8 is not None:
        ratios = [a / f for a, f in zip(at8["times"], default["times"], strict=True)]
        print(
            f"\nthe target as written: rtol 1e-8 (|e err| {abs(at8['err']):.1e}, {at8['steps']} steps) / fixed "
            f"default N = 8000 (|e err| {abs(default['err']):.1e}, {default['steps']} steps): CPU ratio median "
            f"{statistics.median(ratios):.2f}, min {min(ratios):.2f}, max {max(ratios):.2f}"
        )
    return rows


def summary(rows: list[dict], repeat: int) -> None:
    print(
        f"\n## At equal error of e: CPU time of each method (median of {repeat} rounds, interpolated on "
        "the log-log curve), steps, and the ratio adaptive / fixed per round (median, min-max)\n"
    )
    print(
        "| case | path | e err <= | fixed CPU s | fixed steps | rtol CPU s | rtol steps | "
        "steps ratio | per-step ratio | ratio median | ratio min-max | cheapest points: fixed, rtol, ratio | "
        "rtol at this error / fixed default (N = 8000), median [min-max] |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "ratio" not in r:
            missing = [m for m in ("fixed", "rtol") if f"{m}_s" not in r]
            print(f"| {r['case']} | {r['path']} | {r['target']:.0e} | not reached by {', '.join(missing)} |")
            continue
        steps = r["rtol_steps"] / r["fixed_steps"]
        per_step = (r["rtol_s"] / r["rtol_steps"]) / (r["fixed_s"] / r["fixed_steps"])
        cf, ca = r["fixed_cheapest"], r["rtol_cheapest"]
        print(
            f"| {r['case']} | {r['path']} | {r['target']:.0e} | {r['fixed_s']:.4f} | {r['fixed_steps']:.0f} | "
            f"{r['rtol_s']:.4f} | {r['rtol_steps']:.0f} | {steps:.2f} | {per_step:.2f} | {r['ratio']:.2f} | "
            f"{r['ratio_min']:.2f}-{r['ratio_max']:.2f} | {_label(cf)}, {_label(ca)}, {r['cheapest_ratio']:.2f} | "
            + (
                f"{r['to_default']:.2f} [{r['to_default_min']:.2f}-{r['to_default_max']:.2f}] |"
                if "to_default" in r
                else "- |"
            )
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed rounds (>= 1; default 5)")
    ap.add_argument("--paths", default="numpy,numba", help="numpy (FODE_NO_NUMBA=1) and/or numba")
    ap.add_argument("--cases", default=",".join(CASES), help=f"some of {', '.join(CASES)}")
    ap.add_argument("--steps", default=",".join(map(str, STEPS)), help="fixed steps per contact-time scale")
    ap.add_argument("--rtols", default=",".join(f"{r:.3g}" for r in RTOLS))
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        case, steps, rtols, repeat = json.loads(args.worker)
        print(json.dumps(work(case, steps, rtols, repeat)))
        return
    if args.repeat < 1:
        raise SystemExit(f"--repeat must be >= 1, got {args.repeat}")
    paths = [p for p in args.paths.split(",") if p]
    cases = [c for c in args.cases.split(",") if c]
    bad = [p for p in paths if p not in ("numpy", "numba")] + [c for c in cases if c not in CASES]
    if bad:
        raise SystemExit(
            f"unknown path or case: {', '.join(bad)} (paths numpy, numba; cases {', '.join(CASES)})"
        )
    args.steps = sorted(int(s) for s in args.steps.split(","))
    args.rtols = sorted((float(r) for r in args.rtols.split(",")), reverse=True)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; CPU s; {args.repeat} rounds")
    rows = []
    for case in cases:
        for path in paths:
            res = run_case(case, path, args)
            if path == "numba" and not res["numba"]:
                print(f"\n{case}: numba is not installed or switched off; the numba path is the numpy one")
            rows += report(res, path)
            print(f"\n(load average {os.getloadavg()[0]:.2f})", flush=True)
    summary(rows, args.repeat)
    print(f"\nload average at the end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
