"""Work-precision studies: error at ``T`` against wall time, for fode's methods and peers.

Every row is one run ``(problem, method, N, error, seconds, nfev)`` on a uniform grid of ``N``
steps; the error is ``max_i |y_i(N) - y_i(T)|`` against the problem's exact solution (see
:func:`benchmark_problems`, from the one catalogue :mod:`fode.verification.exact`). Short runs are timed best-of-k so that timer noise on a shared
machine does not dominate. Peers (pycaputo, see :mod:`fode.studies.peers`) are timed in the same
run and compared at equal ``N`` and at equal error (log-time interpolated against log-error on
each method's work-precision envelope).
"""

from __future__ import annotations

import csv
import math
import sys
import time
import types
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fode.outputs import atomic_write, save_figure, write_json
from fode.verification.exact import Problem, diethelm_ford_freed, relaxation

__all__ = [
    "benchmark_problems",
    "FODE_METHODS",
    "NORM_TEXT",
    "WorkPrecisionRow",
    "run_method",
    "measure_work_precision",
    "ratios_equal_n",
    "ratios_equal_error",
    "plot_work_precision",
    "write_rows",
    "powers_of_two",
    "ADAPTIVE_METHODS",
    "AdaptiveRow",
    "run_adaptive",
    "adaptive_sweep",
    "proportionality",
    "plot_adaptive",
    "write_adaptive_rows",
    "plot_problems",
    "proportionality_problems",
    "adaptive_study",
]

FODE_METHODS: tuple[str, ...] = ("pi-rect", "pece", "pi-trap", "flmm-trap", "flmm-bdf2")
#: methods of fode that take the problem's Jacobian
_IMPLICIT = ("pi-trap", "flmm-trap", "flmm-bdf2")
#: (fode method, peer method) pairs compared at equal N
PEER_PAIRS: tuple[tuple[str, str], ...] = (("pece", "pycaputo-pece"), ("pi-trap", "pycaputo-trap"))
NORM_TEXT = "error = max over components of |y_N - y(T)| at the final time T (absolute)"


@dataclass(frozen=True)
class WorkPrecisionRow:
    """One run: its problem and method names, step count, error at T, seconds and ``fun`` calls."""

    problem: str
    method: str
    N: int
    error: float
    seconds: float
    nfev: int


def _default_solver() -> Callable[..., Any]:
    from fode.solvers.solve import solve

    return solve


def _run_once(
    problem: Problem, method: str, n_steps: int, solver: Callable[..., Any] | None
) -> tuple[np.ndarray, float, int]:
    if method.startswith("pycaputo"):
        from fode.studies.peers import solve_pycaputo

        peer = solve_pycaputo(problem, n_steps, method)
        return peer.y_final, peer.seconds, peer.nfev
    solve = _default_solver() if solver is None else solver
    options: dict[str, Any] = {}
    if method in _IMPLICIT and problem.jac is not None:
        options["jac"] = problem.jac
    start = time.perf_counter()
    result = solve(
        problem.fun, problem.t_span, problem.y0, problem.alpha, n_steps=int(n_steps), method=method, **options
    )
    seconds = time.perf_counter() - start
    if result.status != 0:
        raise RuntimeError(f"{method} on {problem.name} with N={n_steps} stopped: {result.message}")
    return np.asarray(result.y, dtype=float)[:, -1], seconds, int(getattr(result, "nfev", -1))


def run_method(
    problem: Problem,
    method: str,
    n_steps: int,
    *,
    repeats: int = 5,
    min_seconds: float = 0.2,
    solver: Callable[..., Any] | None = None,
) -> WorkPrecisionRow:
    """Run ``method`` (a fode method name or a key of ``fode.studies.peers.PEER_METHODS``) on
    ``problem`` with ``n_steps`` steps; time it best-of-k, repeating (up to ``repeats`` runs)
    while the runs so far took less than ``min_seconds`` in total."""
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    if not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    y_final, best, nfev = _run_once(problem, method, int(n_steps), solver)
    total, runs = best, 1
    while runs < repeats and total < min_seconds:
        _, seconds, _ = _run_once(problem, method, int(n_steps), solver)
        best, total, runs = min(best, seconds), total + seconds, runs + 1
    error = float(np.max(np.abs(y_final - problem.exact_final)))
    if not math.isfinite(error):
        raise RuntimeError(f"{method} on {problem.name} with N={n_steps} gave a non-finite error")
    return WorkPrecisionRow(problem.name, method, int(n_steps), error, float(best), nfev)


def measure_work_precision(
    problems: Sequence[Problem],
    methods: Sequence[str],
    n_steps: Sequence[int] | Mapping[str, Sequence[int]],
    *,
    repeats: int = 5,
    min_seconds: float = 0.2,
    solver: Callable[..., Any] | None = None,
    progress: Callable[[WorkPrecisionRow], None] | None = None,
    warmup: bool = True,
) -> list[WorkPrecisionRow]:
    """Rows ``(problem, method, N, error, seconds, nfev)`` for every problem, method and N.

    ``n_steps`` is one sequence for all methods, or a mapping ``method -> sequence`` (e.g. to
    keep an O(N^2) peer to small N). ``progress(row)`` is called after each run. With ``warmup``
    every method first runs once, untimed, on a tiny grid (imports and caches are not timed).
    """
    if not problems:
        raise ValueError("problems must hold at least one Problem")
    if not methods:
        raise ValueError("methods must hold at least one method name")
    from fode.studies.peers import PEER_METHODS

    for m in methods:
        if m not in FODE_METHODS and m not in PEER_METHODS:
            raise ValueError(f"methods must be among {FODE_METHODS + tuple(PEER_METHODS)}, got {m!r}")
    if isinstance(n_steps, Mapping):
        missing = [m for m in methods if m not in n_steps]
        if missing:
            raise ValueError(f"n_steps has no step counts for methods {missing}")
        per_method = {m: list(n_steps[m]) for m in methods}
    else:
        per_method = {m: list(n_steps) for m in methods}
    for m, steps in per_method.items():
        if any(isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1 for n in steps):
            raise ValueError(f"n_steps for {m!r} must be integers >= 1, got {steps}")
    if warmup:  # untimed and discarded: its accuracy warnings on 8 steps mean nothing
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for m in methods:
                _run_once(problems[0], m, 8, solver)
    rows = []
    for problem in problems:
        for m in methods:
            for n in per_method[m]:
                row = run_method(problem, m, int(n), repeats=repeats, min_seconds=min_seconds, solver=solver)
                rows.append(row)
                if progress is not None:
                    progress(row)
    return rows


def ratios_equal_n(
    rows: Iterable[WorkPrecisionRow], pairs: Sequence[tuple[str, str]] = PEER_PAIRS
) -> list[dict[str, Any]]:
    """``peer seconds / fode seconds`` for each (fode method, peer method) pair at equal N."""
    rows = list(rows)
    table = {(r.problem, r.method, r.N): r for r in rows}
    order = {p: i for i, p in enumerate(dict.fromkeys(r.problem for r in rows))}
    out = []
    for (problem, method, n), row in table.items():
        for fode_m, peer_m in pairs:
            if method != fode_m or (problem, peer_m, n) not in table:
                continue
            peer = table[(problem, peer_m, n)]
            out.append(
                {
                    "problem": problem,
                    "N": n,
                    "fode_method": fode_m,
                    "peer_method": peer_m,
                    "fode_seconds": row.seconds,
                    "peer_seconds": peer.seconds,
                    "fode_error": row.error,
                    "peer_error": peer.error,
                    "ratio": peer.seconds / row.seconds,
                }
            )
    out.sort(key=lambda d: (order[d["problem"]], d["peer_method"], d["N"]))
    return out


def _envelope(points: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """The work-precision envelope: (log error increasing, log seconds), from the points
    (seconds, error) that are more accurate than every faster point."""
    kept: list[tuple[float, float]] = []
    for seconds, error in sorted(points):
        if error > 0 and (not kept or error < kept[-1][1]):
            kept.append((seconds, error))
    kept.reverse()  # error increasing
    return (np.log(np.array([e for _, e in kept])), np.log(np.array([s for s, _ in kept])))


def ratios_equal_error(
    rows: Iterable[WorkPrecisionRow], peer_methods: Sequence[str], fode_methods: Sequence[str] = FODE_METHODS
) -> list[dict[str, Any]]:
    """At every error a peer reached: ``peer seconds / fode seconds to reach the same error``,
    where fode's time is interpolated linearly in (log error, log seconds) on each fode method's
    envelope. Where even fode's fastest run is more accurate than the peer, the ratio against
    that run is a lower bound (the method is listed in ``lower_bounds``); ``None`` where fode's
    most accurate run did not reach the peer's error."""
    rows = list(rows)
    order = {p: i for i, p in enumerate(dict.fromkeys(r.problem for r in rows))}
    by: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for r in rows:
        by.setdefault((r.problem, r.method), []).append((r.seconds, r.error))
    out = []
    for r in sorted(rows, key=lambda r: (order[r.problem], r.method, r.N)):
        if r.method not in peer_methods:
            continue
        entry: dict[str, Any] = {
            "problem": r.problem,
            "peer_method": r.method,
            "N": r.N,
            "peer_error": r.error,
            "peer_seconds": r.seconds,
            "lower_bounds": [],
        }
        for m in fode_methods:
            if (r.problem, m) not in by or r.error <= 0:
                entry[m] = None
                continue
            log_e, log_s = _envelope(by[(r.problem, m)])
            x = math.log(r.error)
            if log_e.size == 0 or x < log_e[0]:
                entry[m] = None
                continue
            if x > log_e[-1]:
                # fode's fastest run is already more accurate: its time bounds the ratio from below
                entry[m] = r.seconds / math.exp(float(log_s[-1]))
                entry["lower_bounds"].append(m)
                continue
            fode_seconds = math.exp(float(np.interp(x, log_e, log_s)))
            entry[m] = r.seconds / fode_seconds
        out.append(entry)
    return out


def plot_work_precision(
    rows: Sequence[WorkPrecisionRow], path: Path | str, descriptions: dict[str, str] | None = None
) -> Path:
    """Log-log error at T against seconds, one line per method, one panel per problem (PNG);
    ``descriptions``: ``{problem name: equation}`` for the panel titles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    problems = list(dict.fromkeys(r.problem for r in rows))
    if not problems:
        raise ValueError("rows must hold at least one row to plot")
    ncols = min(2, len(problems))
    nrows = math.ceil(len(problems) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6 * ncols, 4.2 * nrows), squeeze=False)
    for ax, problem in zip(axes.flat, problems, strict=False):
        for method in dict.fromkeys(r.method for r in rows if r.problem == problem):
            pts = sorted(
                (r.N, r.seconds, r.error) for r in rows if r.problem == problem and r.method == method
            )
            style = "--s" if method.startswith("pycaputo") else "-o"
            ax.loglog([p[1] for p in pts], [max(p[2], 1e-17) for p in pts], style, ms=3, label=method)
        ax.set_title(_panel_title(problem, descriptions), fontsize=9)
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel("|y_N - y(T)|")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    for ax in list(axes.flat)[len(problems) :]:
        ax.set_visible(False)
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def write_rows(
    rows: Sequence[WorkPrecisionRow], out_dir: Path, stem: str = "work_precision"
) -> tuple[Path, Path]:
    """Write the rows as CSV and JSON into ``out_dir``; return both paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, json_path = out_dir / f"{stem}.csv", out_dir / f"{stem}.json"
    fields = list(WorkPrecisionRow.__dataclass_fields__)
    with atomic_write(csv_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for r in rows:
            writer.writerow(asdict(r))
    write_json(json_path, {"norm": NORM_TEXT, "rows": [asdict(r) for r in rows]}, indent=1)
    return csv_path, json_path


def powers_of_two(low: int, high: int) -> list[int]:
    """``[2^low, ..., 2^high]``."""
    if not (isinstance(low, int) and isinstance(high, int) and 1 <= low <= high <= 24):
        raise ValueError(f"need integers 1 <= low <= high <= 24, got low={low!r}, high={high!r}")
    return [2**k for k in range(low, high + 1)]


# --------------------------------------------------------------------------------------------
# adaptive (error-controlled) runs beside the fixed-step ones
# --------------------------------------------------------------------------------------------
#: fode methods with an error-controlled adaptive form (``fode.solve`` with rtol/atol)
ADAPTIVE_METHODS: tuple[str, ...] = ("pece", "pi-trap", "pi-rect")
#: ``atol = ATOL_FACTOR * rtol`` in the sweeps: every solution here is O(1) over most of the run,
#: so the relative part governs and the absolute part only guards zero crossings
ATOL_FACTOR = 1e-3
ADAPTIVE_NORM_TEXT = (
    "max-norm error = max over the run's own grid points t_i and components of "
    "|y_i - y(t_i)| (every point where a vectorised closed form exists; otherwise, the mpmath "
    "reference costing 1-25 ms a point, the first 200 points, where the t^a start puts the error, "
    "and 400 spread over the rest); error at T = max over components of |y_N - y(T)| (absolute)"
)
#: grid points of a run whose mpmath reference is evaluated: the first, and spread over the rest
MPMATH_SAMPLE = (200, 400)


def reference_sample(n: int, first: int = MPMATH_SAMPLE[0], spread: int = MPMATH_SAMPLE[1]) -> np.ndarray:
    """Indices of a grid of ``n`` points where an expensive reference is evaluated: the first
    ``first`` (where the ``t^a`` start puts the error) and ``spread`` spread over the rest,
    the last included; every index when ``n <= first + spread``."""
    if n <= first + spread:
        return np.arange(n)
    return np.unique(np.r_[0:first, np.linspace(0, n - 1, spread).astype(int)])


@dataclass(frozen=True)
class AdaptiveRow:
    """One run on a grid of ``N`` steps, adaptive (``rtol`` set) or uniform (``rtol`` None):
    its errors at ``T`` and in the max norm over its own grid, seconds, rejected steps, calls."""

    problem: str
    method: str
    rtol: float | None
    atol: float | None
    N: int
    nrejected: int
    error_final: float
    error_max: float
    seconds: float
    nfev: int


def benchmark_problems() -> list[Problem]:
    """The benchmark set of ``fode bench``, from the one catalogue (:mod:`fode.verification.exact`):
    :math:`D^a y = -y` (a = 0.3, 0.5, 0.8) and Diethelm-Ford-Freed (a = 0.5).

    Examples
    --------
    >>> from fode.studies.work_precision import benchmark_problems
    >>> [p.name for p in benchmark_problems()]
    ['relax-a0.3', 'relax-a0.5', 'relax-a0.8', 'dff-a0.5']
    """
    return [relaxation(0.3), relaxation(0.5), relaxation(0.8), diethelm_ford_freed(0.5)]


def run_adaptive(
    problem: Any,
    method: str,
    rtol: float | None = None,
    *,
    n_steps: int | None = None,
    atol_factor: float = ATOL_FACTOR,
    solver: Callable[..., Any] | None = None,
    exact: Callable[[np.ndarray], np.ndarray] | None = None,
    repeats: int = 3,
    min_seconds: float = 0.2,
) -> AdaptiveRow:
    """Run ``method`` on ``problem`` (a catalogue ``fode.verification.exact.Problem``, or
    anything with ``fun, t_span, y0, alpha, jac, exact``)
    adaptively with ``rtol`` and ``atol = atol_factor * rtol``, or on a uniform grid of
    ``n_steps``; time it best of up to ``repeats`` runs while they total under ``min_seconds``
    and measure both errors against ``exact`` (default:
    the problem's ``closed_form`` where it has one, else ``problem.exact``)."""
    if (rtol is None) == (n_steps is None):
        raise ValueError("give exactly one of rtol (adaptive) and n_steps (uniform)")
    if rtol is not None and not (isinstance(rtol, (int, float)) and 0 < rtol < 1):
        raise ValueError(f"rtol must be a number in (0, 1), got {rtol!r}")
    if method not in ADAPTIVE_METHODS:
        raise ValueError(f"method must be one of {ADAPTIVE_METHODS}, got {method!r}")
    solve = _default_solver() if solver is None else solver
    options: dict[str, Any] = {}
    if method in _IMPLICIT and getattr(problem, "jac", None) is not None:
        options["jac"] = problem.jac
    if rtol is not None:
        options.update(rtol=float(rtol), atol=float(rtol) * atol_factor)
    else:
        options["n_steps"] = int(n_steps)
    seconds, total, runs = math.inf, 0.0, 0
    while runs < repeats and (runs == 0 or total < min_seconds):
        start = time.perf_counter()
        result = solve(problem.fun, problem.t_span, problem.y0, problem.alpha, method=method, **options)
        elapsed = time.perf_counter() - start
        seconds, total, runs = min(seconds, elapsed), total + elapsed, runs + 1
    if result.status != 0:
        raise RuntimeError(f"{method} on {problem.name} ({options}) stopped: {result.message}")
    n_grid = len(result.t) - 1
    closed = exact or getattr(problem, "closed_form", None)
    exact = closed or problem.exact
    t = np.asarray(result.t, dtype=float)
    y = np.asarray(result.y, dtype=float)
    if closed is None:  # mpmath reference: a sample of the grid
        idx = reference_sample(t.size)
        t, y = t[idx], y[:, idx]
    ref = np.asarray(exact(t), dtype=float)
    err = np.abs(y[: ref.shape[0]] - ref)
    error_max, error_final = float(np.max(err)), float(np.max(err[:, -1]))
    if not (math.isfinite(error_max) and math.isfinite(error_final)):
        raise RuntimeError(f"{method} on {problem.name} ({options}) gave a non-finite error")
    return AdaptiveRow(
        problem.name,
        method,
        None if rtol is None else float(rtol),
        None if rtol is None else float(rtol) * atol_factor,
        n_grid,
        int(getattr(result, "nrejected", 0)),
        error_final,
        error_max,
        float(seconds),
        int(getattr(result, "nfev", -1)),
    )


def adaptive_sweep(
    problems: Sequence[Any],
    methods: Sequence[str] = ADAPTIVE_METHODS,
    rtols: Sequence[float] = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9),
    *,
    n_steps: Sequence[int] = (),
    atol_factor: float = ATOL_FACTOR,
    solver: Callable[..., Any] | None = None,
    progress: Callable[[AdaptiveRow], None] | None = None,
) -> list[AdaptiveRow]:
    """Adaptive rows for every problem, method and ``rtol`` (``atol = atol_factor * rtol``),
    and uniform rows (``rtol = None``) for every ``N`` in ``n_steps``, with both norms."""
    if not problems:
        raise ValueError("problems must hold at least one problem")
    for m in methods:  # untimed warm-up of both paths: imports and caches
        run_adaptive(problems[0], m, 1e-2, solver=solver, repeats=1)
        run_adaptive(problems[0], m, n_steps=16, solver=solver, repeats=1)
    rows = []
    for problem in problems:
        for m in methods:
            for n in n_steps:
                rows.append(run_adaptive(problem, m, n_steps=int(n), solver=solver))
                if progress is not None:
                    progress(rows[-1])
            for rtol in rtols:
                rows.append(run_adaptive(problem, m, rtol, atol_factor=atol_factor, solver=solver))
                if progress is not None:
                    progress(rows[-1])
    return rows


def proportionality(rows: Iterable[AdaptiveRow]) -> list[dict[str, Any]]:
    """Per problem, method and rtol (adaptive rows only): the achieved max-norm error,
    ``error / rtol`` and the local log-log slope ``log(e_k/e_(k-1)) / log(rtol_k/rtol_(k-1))``
    against the previous (larger) tolerance (1 = proportional)."""
    out: list[dict[str, Any]] = []
    last: dict[tuple[str, str], AdaptiveRow] = {}
    adaptive = [r for r in rows if r.rtol is not None]
    order = {p: i for i, p in enumerate(dict.fromkeys(r.problem for r in adaptive))}
    for r in sorted(adaptive, key=lambda r: (order[r.problem], r.method, -r.rtol)):
        prev = last.get((r.problem, r.method))
        slope = None
        if prev is not None and prev.error_max > 0 and r.error_max > 0:
            slope = math.log(r.error_max / prev.error_max) / math.log(r.rtol / prev.rtol)
        out.append(
            {
                "problem": r.problem,
                "method": r.method,
                "rtol": r.rtol,
                "atol": r.atol,
                "N": r.N,
                "nrejected": r.nrejected,
                "error_max": r.error_max,
                "error_final": r.error_final,
                "ratio": r.error_max / r.rtol,
                "slope": slope,
                "seconds": r.seconds,
            }
        )
        last[(r.problem, r.method)] = r
    return out


def _panel_title(problem: str, descriptions: dict[str, str] | None) -> str:
    """``name: equation`` where the equation is known."""
    text = (descriptions or {}).get(problem)
    return f"{problem}: {text}" if text else problem


def plot_adaptive(
    rows: Sequence[AdaptiveRow], path: Path | str, descriptions: dict[str, str] | None = None
) -> Path:
    """Work-precision of uniform and adaptive runs (PNG): one row of panels per problem, columns
    error-at-T vs seconds, error-at-T vs steps, max-norm vs seconds, max-norm vs steps; uniform
    runs solid circles, adaptive runs dashed diamonds, each adaptive point labelled with its
    requested rtol (as ``-log10 rtol``) and the requested rtol drawn as a grey cross at
    (work, rtol); ``descriptions``: ``{problem name: equation}`` for the row titles."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    problems = list(dict.fromkeys(r.problem for r in rows))
    if not problems:
        raise ValueError("rows must hold at least one row to plot")
    methods = list(dict.fromkeys(r.method for r in rows))
    colours = {m: f"C{i}" for i, m in enumerate(methods)}
    panels = [
        ("seconds", "error_final", "wall time [s]", "error at T"),
        ("N", "error_final", "steps", "error at T"),
        ("seconds", "error_max", "wall time [s]", "max-norm error over the grid"),
        ("N", "error_max", "steps", "max-norm error over the grid"),
    ]
    fig, axes = plt.subplots(len(problems), 4, figsize=(18, 3.9 * len(problems)), squeeze=False)
    for i, problem in enumerate(problems):
        for j, (xk, yk, xl, yl) in enumerate(panels):
            ax = axes[i, j]
            for m in methods:
                for adaptive in (False, True):
                    pts = [
                        (getattr(r, xk), max(getattr(r, yk), 1e-17), r.rtol)
                        for r in sorted(
                            (
                                r
                                for r in rows
                                if r.problem == problem and r.method == m and (r.rtol is not None) == adaptive
                            ),
                            key=lambda r: r.N,
                        )
                    ]
                    if not pts:
                        continue
                    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
                    if adaptive:
                        ax.loglog(xs, ys, "--D", color=colours[m], ms=4, label=f"{m} adaptive")
                        ax.loglog(
                            xs,
                            [p[2] for p in pts],
                            "x",
                            color="0.45",
                            ms=5,
                            label="requested rtol" if m == methods[0] else None,
                        )
                        for x, y, rt in pts:
                            ax.annotate(
                                f"{-math.log10(rt):.0f}",
                                (x, y),
                                fontsize=6,
                                color=colours[m],
                                xytext=(3, 3),
                                textcoords="offset points",
                            )
                    else:
                        ax.loglog(xs, ys, "-o", color=colours[m], ms=3, label=f"{m} uniform")
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            what = f"{yl} vs {'time' if xk == 'seconds' else 'steps'}"
            ax.set_title(
                f"{_panel_title(problem, descriptions)}\n{what}" if j == 0 else what,
                fontsize=8,
            )
            ax.grid(True, which="both", alpha=0.3)
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    handles, labels = axes[0, 0].get_legend_handles_labels()
    for ax in axes.flat:
        h, lab = ax.get_legend_handles_labels()
        for hh, ll in zip(h, lab, strict=False):
            if ll not in labels:
                handles.append(hh)
                labels.append(ll)
    fig.legend(
        handles, labels, loc="center right", fontsize=8, title="numbers: -log10(rtol)", title_fontsize=8
    )
    fig.tight_layout(rect=(0, 0, 0.9, 1))
    path = Path(path)
    save_figure(fig, path, dpi=100)
    plt.close(fig)
    return path


def write_adaptive_rows(
    rows: Sequence[AdaptiveRow], out_dir: Path, stem: str = "work_precision_adaptive"
) -> Path:
    """Write the rows as CSV into ``out_dir``; return the path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{stem}.csv"
    with atomic_write(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(AdaptiveRow.__dataclass_fields__))
        writer.writeheader()
        for r in rows:
            writer.writerow(asdict(r))
    return path


def plot_problems() -> list[Problem]:
    """The benchmark problems with a vectorised closed form (``relax-a0.5``, ``dff-a0.5``): the
    max-norm error of a fixed-step run needs the exact value at every one of its grid points."""
    return [p for p in benchmark_problems() if p.closed_form is not None]


def proportionality_problems(quick: bool) -> list[Any]:
    """Exact-catalogue problems of the proportionality table (quick: ``D^0.5 y = -y`` only)."""
    from fode.verification import exact as ex

    if quick:
        return [ex.relaxation(0.5)]
    return [
        ex.relaxation(0.1),
        ex.relaxation(0.3),
        ex.relaxation(0.5),
        ex.relaxation(0.8),
        ex.forced_ml(0.7),
        ex.multi_order_system(0.6),
        ex.relaxation(1.5),
    ]


def adaptive_study(
    quick: bool, progress: Callable[[AdaptiveRow], None] | None = None
) -> tuple[list[AdaptiveRow], list[AdaptiveRow], list[Problem]]:
    """The adaptive-against-uniform study of ``fode bench`` and ``fode report``: ``(rows, prop,
    problems)``, the work-precision rows (uniform and adaptive, on ``problems``) and the
    tolerance-proportionality rows. Quick: relax-a0.5, pece and pi-trap only, rtol 1e-3..1e-5,
    N = 2^5..2^9 (seconds); full: rtol 1e-3..1e-8 (pi-rect to 1e-4), the proportionality rows on
    the exact catalogue to 1e-6 (``python benchmarks/bench_adaptive.py --part prop`` goes to 1e-9)."""
    rtols = (1e-3, 1e-4, 1e-5) if quick else (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
    steps = powers_of_two(5, 9) if quick else powers_of_two(5, 14)
    problems = [p for p in plot_problems() if not quick or p.name == "relax-a0.5"]
    rows = adaptive_sweep(problems, ("pece", "pi-trap"), rtols, n_steps=steps, progress=progress)
    if not quick:
        # pi-rect is first order: its step count grows like 1/rtol, so it stops at 1e-4
        rows += adaptive_sweep(problems, ("pi-rect",), (1e-3, 1e-4), n_steps=steps, progress=progress)
    prop_rtols = rtols if quick else (1e-3, 1e-4, 1e-5, 1e-6)
    prop = (
        adaptive_sweep(proportionality_problems(quick), ("pece", "pi-trap"), prop_rtols, progress=progress)
        if not quick
        else [r for r in rows if r.rtol is not None and r.method in ("pece", "pi-trap")]
    )
    return rows, prop, problems


# ---------------------------------------------------------------------------- old name
# This function was called ``work_precision``, the name of this module: exported from
# ``fode.studies`` it hid the module (``fode.studies.work_precision`` was the function).
# The function is now ``measure_work_precision``; the old spellings still work for now.
_RENAMED = (
    "fode.studies.work_precision(...) is now fode.studies.measure_work_precision(...) "
    "(fode.studies.work_precision is the module); the old name will be removed"
)


def work_precision(*args: Any, **kwargs: Any) -> list[WorkPrecisionRow]:
    """Deprecated name of :func:`measure_work_precision`."""
    warnings.warn(_RENAMED, DeprecationWarning, stacklevel=2)
    return measure_work_precision(*args, **kwargs)


class _CallableModule(types.ModuleType):
    """The module, callable as the deprecated function ``fode.studies.work_precision(...)``."""

    def __call__(self, *args: Any, **kwargs: Any) -> list[WorkPrecisionRow]:
        warnings.warn(_RENAMED, DeprecationWarning, stacklevel=2)
        return measure_work_precision(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
