"""How far the adaptive ``pece`` mesh is from graded meshes of the same scheme (issue 17, "a
controller that spends steps where the error is"), and where its steps and its error lie.

    python benchmarks/bench_adaptive_mesh.py [--problems relax-a0.3,...] [--rtols 1e-4,1e-6,1e-8]
                                             [--grades 1,1.5,2,3,4] [--ratio 1.5]

For each catalogue problem (:mod:`fode.verification.exact`) and tolerance (``rtol = atol``) the
adaptive run gives its steps ``N`` and its max-norm error over its own grid (against the
catalogue's mpmath solution, or its float64 closed form, at the points of
:func:`fode.studies.work_precision.reference_sample`, as ``bench_adaptive_targets.py``
measures it). The same scheme, P (EC)^m E ``pece`` with the adaptive engine's weights, history
and corrector rule (the corrector's stopping tolerance the tightest ``--rtols``), is then forced
onto graded meshes ``t_j = t0 + span (j / N)^r`` (``r = 1``: uniform) by calling the engine's
``attempt``/``commit`` on each node; for each grade ``r`` the errors of a geometric ladder of
``N`` (ratio ``--ratio``, from 8 to twice the largest adaptive ``N``) are interpolated on their
log-log curve to the adaptive run's error (``-``: no ``N`` of the ladder reaches it).
Printed: the adaptive steps against the fewest graded steps at that error (``adaptive / best``;
below 1 the adaptive mesh beats every graded one), and per region of ``t`` the adaptive run's
steps and error over the tolerance. Steps and errors are deterministic (no timing).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import fode
from fode.solvers import adaptive as ad
from fode.solvers.drive import start_value
from fode.solvers.problem import validate_problem
from fode.solvers.tolerances import validate_tolerances
from fode.studies.work_precision import reference_sample
from fode.verification import exact as ex

REGIONS = (0.0, 0.01, 0.1, 0.5, 1.0)


def max_error(
    p, t: np.ndarray, y: np.ndarray, first: int = 200, spread: int = 400
) -> tuple[float, np.ndarray, np.ndarray]:
    """The max-norm error over the grid's reference sample: ``(max, sample times, errors)``."""
    closed = getattr(p, "closed_form", None)
    idx = np.arange(t.size) if closed is not None else reference_sample(t.size, first, spread)
    ref = np.asarray((closed or p.exact)(t[idx]), dtype=float).reshape(-1, idx.size)
    err = np.max(np.abs(y[: ref.shape[0], idx] - ref), axis=0)
    return float(np.max(err)), t[idx], err


def forced_run(p, grid: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """The adaptive engine's ``pece`` step taken on every interval of ``grid``, in order."""
    prob = validate_problem(p.fun, p.t_span, p.y0, p.alpha)
    system = ad._Reduced(prob, None)
    rtol, atol_n = validate_tolerances(tol, tol, prob.n)
    atol_z = np.concatenate([atol_n, atol_n[system.high]])
    f0, _ = start_value(prob, "pece", [])
    eng = ad._Engine(
        system,
        "pece",
        system.lift(f0, system.z0),
        corrector_iterations=ad.MAX_CORRECTIONS,
        span=prob.t_end - prob.t0,
        rtol=rtol,
        atol=atol_z,
    )
    eng.set_start(prob.t0)
    for T in grid[1:].tolist():
        eng.commit(eng.attempt(T, None))
    return eng.t[: eng.n + 1].copy(), eng.Z[: eng.n + 1, : prob.n].T.copy()


def steps_at(curve: list[tuple[int, float]], target: float) -> float:
    """``N`` where the log-log line between two neighbours of the ladder crosses ``target``."""
    for (n1, e1), (n2, e2) in zip(curve, curve[1:], strict=False):
        if e1 >= target >= e2 > 0.0:
            w = math.log(e1 / target) / math.log(e1 / e2)
            return math.exp(math.log(n1) + w * math.log(n2 / n1))
    return math.nan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", default=None, help="comma-separated name prefixes (default: all)")
    ap.add_argument("--rtols", default="1e-4,1e-6,1e-8")
    ap.add_argument("--grades", default="1,1.5,2,3,4", help="grades r of t_j = t0 + span (j/N)^r")
    ap.add_argument("--ratio", type=float, default=1.5, help="ratio of the ladder of N")
    args = ap.parse_args()
    rtols = [float(x) for x in args.rtols.split(",")]
    grades = [float(x) for x in args.grades.split(",")]
    names = args.problems.split(",") if args.problems else None
    problems = [p for p in ex.catalogue() if not names or any(p.name.startswith(q) for q in names)]
    print(
        "| problem | rtol | adaptive N | max error / tol | "
        + " | ".join(f"r = {r:g}" for r in grades)
        + " | adaptive / best |"
    )
    print("|---|---|---|---|" + "---|" * len(grades) + "---|")
    regions = []
    for p in problems:
        runs = []
        for tol in rtols:
            # (the plain rule: the graded meshes below run the scheme without the correction)
            r = fode.solve(
                p.fun, p.t_span, p.y0, p.alpha, method="pece", rtol=tol, atol=tol, starting_correction=False
            )
            em, ts, e = max_error(p, r.t, r.y)
            runs.append((tol, r.nsteps, em))
            t0, t1 = p.t_span
            u = (r.t[1:] - t0) / (t1 - t0)
            us = (ts - t0) / (t1 - t0)
            cells = []
            for lo, hi in zip(REGIONS, REGIONS[1:], strict=False):
                inside = (us > lo) & (us <= hi)
                n_in = int(np.sum((u > lo) & (u <= hi)))
                cells.append(
                    f"{n_in} ({float(np.max(e[inside])) / tol:.2f})" if np.any(inside) else f"{n_in} (-)"
                )
            regions.append(f"| {p.name} | {tol:.0e} | {r.nsteps} | " + " | ".join(cells) + " |")
        n_max = max(n for _, n, _ in runs)
        top = int(math.ceil(math.log(2 * n_max / 8) / math.log(args.ratio)))
        ladder = sorted({int(round(8 * args.ratio**k)) for k in range(top + 1)})
        curves = {}
        for g in grades:
            curve = []
            for N in ladder:
                grid = p.t_span[0] + (p.t_span[1] - p.t_span[0]) * (np.arange(N + 1) / N) ** g
                t, y = forced_run(p, grid, min(rtols))
                em, *_ = max_error(p, t, y, 100, 200)
                curve.append((N, em))
            curves[g] = curve
        for tol, n, em in runs:
            at = [steps_at(curves[g], em) for g in grades]
            best = min((x for x in at if x == x), default=math.nan)
            cells = " | ".join("-" if x != x else f"{x:.0f}" for x in at)
            print(f"| {p.name} | {tol:.0e} | {n} | {em / tol:.2f} | {cells} | {n / best:.2f} |", flush=True)
    print(
        "\nWhere the adaptive run's steps and error lie: steps (max error / tol) per region of (t - t0) / span\n"
    )
    print(
        "| problem | rtol | N | "
        + " | ".join(f"({lo:g}, {hi:g}]" for lo, hi in zip(REGIONS, REGIONS[1:], strict=False))
        + " |"
    )
    print("|---|---|---|" + "---|" * (len(REGIONS) - 1))
    print("\n".join(regions))


if __name__ == "__main__":
    main()
