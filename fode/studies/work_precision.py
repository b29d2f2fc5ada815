"""Work-precision studies: error at ``T`` against wall time, for fode's methods and peers.

Every row is one run ``(problem, method, N, error, seconds, nfev)`` on a uniform grid of ``N``
steps; the error is ``max_i |y_i(N) - y_i(T)|`` against the problem's exact solution (see
:mod:`fode.studies.problems`). Short runs are timed best-of-k so that timer noise on a shared
machine does not dominate. Peers (pycaputo, see :mod:`fode.studies.peers`) are timed in the same
run and compared at equal ``N`` and at equal error (log-time interpolated against log-error on
each method's work-precision envelope).
"""
from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from fode.studies.problems import BenchmarkProblem, benchmark_problems

__all__ = [
    "FODE_METHODS",
    "NORM_TEXT",
    "WorkPrecisionRow",
    "run_method",
    "work_precision",
    "ratios_equal_n",
    "ratios_equal_error",
    "plot_work_precision",
    "tables_markdown",
    "ratios_markdown",
    "write_rows",
    "powers_of_two",
    "report_section",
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


def _run_once(problem: BenchmarkProblem, method: str, n_steps: int,
              solver: Callable[..., Any] | None) -> tuple[np.ndarray, float, int]:
    if method.startswith("pycaputo"):
        from fode.studies.peers import solve_pycaputo

        peer = solve_pycaputo(problem, n_steps, method)
        return peer.y_final, peer.seconds, peer.nfev
    solve = _default_solver() if solver is None else solver
    options: dict[str, Any] = {}
    if method in _IMPLICIT and problem.jac is not None:
        options["jac"] = problem.jac
    start = time.perf_counter()
    result = solve(problem.fun, problem.t_span, problem.y0, problem.alpha,
                   n_steps=int(n_steps), method=method, **options)
    seconds = time.perf_counter() - start
    if result.status != 0:
        raise RuntimeError(f"{method} on {problem.name} with N={n_steps} stopped: {result.message}")
    return np.asarray(result.y, dtype=float)[:, -1], seconds, int(getattr(result, "nfev", -1))


def run_method(problem: BenchmarkProblem, method: str, n_steps: int, *, repeats: int = 5,
               min_seconds: float = 0.2, solver: Callable[..., Any] | None = None) -> WorkPrecisionRow:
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


def work_precision(
    problems: Sequence[BenchmarkProblem],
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
        raise ValueError("problems must hold at least one BenchmarkProblem")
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
    if warmup:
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


def ratios_equal_n(rows: Iterable[WorkPrecisionRow],
                   pairs: Sequence[tuple[str, str]] = PEER_PAIRS) -> list[dict[str, Any]]:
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
            out.append({"problem": problem, "N": n, "fode_method": fode_m, "peer_method": peer_m,
                        "fode_seconds": row.seconds, "peer_seconds": peer.seconds,
                        "fode_error": row.error, "peer_error": peer.error,
                        "ratio": peer.seconds / row.seconds})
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


def ratios_equal_error(rows: Iterable[WorkPrecisionRow], peer_methods: Sequence[str],
                       fode_methods: Sequence[str] = FODE_METHODS) -> list[dict[str, Any]]:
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
        entry: dict[str, Any] = {"problem": r.problem, "peer_method": r.method, "N": r.N,
                                 "peer_error": r.error, "peer_seconds": r.seconds, "lower_bounds": []}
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


def plot_work_precision(rows: Sequence[WorkPrecisionRow], path: Path | str) -> Path:
    """Log-log error at T against seconds, one line per method, one panel per problem (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    problems = list(dict.fromkeys(r.problem for r in rows))
    if not problems:
        raise ValueError("rows must hold at least one row to plot")
    ncols = min(2, len(problems))
    nrows = math.ceil(len(problems) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6 * ncols, 4.2 * nrows), squeeze=False)
    for ax, problem in zip(axes.flat, problems):
        for method in dict.fromkeys(r.method for r in rows if r.problem == problem):
            pts = sorted((r.N, r.seconds, r.error) for r in rows if r.problem == problem and r.method == method)
            style = "--s" if method.startswith("pycaputo") else "-o"
            ax.loglog([p[1] for p in pts], [max(p[2], 1e-17) for p in pts], style, ms=3, label=method)
        ax.set_title(problem)
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel("|y_N - y(T)|")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    for ax in list(axes.flat)[len(problems):]:
        ax.set_visible(False)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _fmt(x: float | None, spec: str = ".2e") -> str:
    return "-" if x is None else format(x, spec)


def _fmt_ratio(x: float | None) -> str:
    return "-" if x is None else (f"{x:.1f}" if x >= 10 else f"{x:.2g}")


def tables_markdown(rows: Sequence[WorkPrecisionRow], problems: Sequence[BenchmarkProblem] = ()) -> str:
    """Per problem, a wide Markdown table: N, then error at T and seconds for each method."""
    described = {p.name: p.description for p in problems}
    parts = []
    for problem in dict.fromkeys(r.problem for r in rows):
        methods = list(dict.fromkeys(r.method for r in rows if r.problem == problem))
        cell = {(r.method, r.N): r for r in rows if r.problem == problem}
        ns = sorted({r.N for r in rows if r.problem == problem})
        header = "| N | " + " | ".join(f"{m} error | {m} s" for m in methods) + " |"
        rule = "|---:|" + "---:|---:|" * len(methods)
        lines = [f"**{problem}**" + (f": {described[problem]}" if problem in described else ""), "",
                 header, rule]
        for n in ns:
            cells = []
            for m in methods:
                r = cell.get((m, n))
                cells += ["-", "-"] if r is None else [f"{r.error:.2e}", f"{r.seconds:.3g}"]
            lines.append(f"| {n} | " + " | ".join(cells) + " |")
        parts.append("\n".join(lines))
    return "\n\n".join(parts)


def ratios_markdown(rows: Sequence[WorkPrecisionRow], fode_methods: Sequence[str] = FODE_METHODS) -> str:
    """Markdown tables of the peer/fode time ratios at equal N and at equal error."""
    from fode.studies.peers import PEER_METHODS

    peers = [m for m in PEER_METHODS if any(r.method == m for r in rows)]
    if not peers:
        return ""
    lines = ["Time ratio at equal N (peer seconds / fode seconds; > 1 means fode is faster):", "",
             "| problem | N | fode method | fode s | peer method | peer s | ratio |",
             "|---|---:|---|---:|---|---:|---:|"]
    for d in ratios_equal_n(rows):
        lines.append(f"| {d['problem']} | {d['N']} | {d['fode_method']} | {d['fode_seconds']:.3g} | "
                     f"{d['peer_method']} | {d['peer_seconds']:.3g} | {_fmt_ratio(d['ratio'])} |")
    present = [m for m in fode_methods if any(r.method == m for r in rows)]
    lines += ["", "Time ratio at equal error (peer seconds / seconds fode's method needs for the same "
              "error, interpolated in log-log; '>=' = fode's fastest run is already more accurate, a lower "
              "bound; '-' = fode's most accurate run did not reach that error):", "",
              "| problem | peer method | N | peer error | peer s | " + " | ".join(present) + " |",
              "|---|---|---:|---:|---:|" + "---:|" * len(present)]
    for d in ratios_equal_error(rows, peers, present):
        lines.append(f"| {d['problem']} | {d['peer_method']} | {d['N']} | {d['peer_error']:.2e} | "
                     f"{d['peer_seconds']:.3g} | "
                     + " | ".join((">=" if m in d["lower_bounds"] else "") + _fmt_ratio(d[m]) for m in present)
                     + " |")
    return "\n".join(lines)


def write_rows(rows: Sequence[WorkPrecisionRow], out_dir: Path, stem: str = "work_precision") -> tuple[Path, Path]:
    """Write the rows as CSV and JSON into ``out_dir``; return both paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path, json_path = out_dir / f"{stem}.csv", out_dir / f"{stem}.json"
    fields = list(WorkPrecisionRow.__dataclass_fields__)
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for r in rows:
            writer.writerow(asdict(r))
    json_path.write_text(json.dumps({"norm": NORM_TEXT, "rows": [asdict(r) for r in rows]}, indent=1))
    return csv_path, json_path


def powers_of_two(low: int, high: int) -> list[int]:
    """``[2^low, ..., 2^high]``."""
    if not (isinstance(low, int) and isinstance(high, int) and 1 <= low <= high <= 24):
        raise ValueError(f"need integers 1 <= low <= high <= 24, got low={low!r}, high={high!r}")
    return [2**k for k in range(low, high + 1)]


def report_section(out_dir: Path, quick: bool) -> str:
    """The report's work-precision section: tables, peer ratios (when pycaputo is installed), a
    PNG plot, CSV and JSON. Quick: N = 2^5..2^9 (peers to 2^8), a few seconds; full:
    N = 2^6..2^14 (peers to 2^11)."""
    from fode.studies.peers import PEER_METHODS, pycaputo_available

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    problems = benchmark_problems()
    fode_steps = powers_of_two(5, 9) if quick else powers_of_two(6, 14)
    peer_steps = powers_of_two(5, 8) if quick else powers_of_two(6, 11)
    methods: list[str] = list(FODE_METHODS)
    steps: dict[str, list[int]] = {m: fode_steps for m in methods}
    if pycaputo_available():
        for m in PEER_METHODS:
            methods.append(m)
            steps[m] = peer_steps
    rows = work_precision(problems, methods, steps, repeats=3 if quick else 5,
                          min_seconds=0.05 if quick else 0.2)
    write_rows(rows, out_dir)
    png = plot_work_precision(rows, out_dir / "work_precision.png")
    parts = [
        f"Norm: {NORM_TEXT}. Uniform steps h = T/N; wall time best of up to 3-5 runs for short runs.",
        "",
        f"![work-precision]({png.name})",
        "",
        tables_markdown(rows, problems),
    ]
    ratios = ratios_markdown(rows)
    if ratios:
        parts += ["", "Peer: pycaputo (same problems, same grids, same process).", "", ratios]
    else:
        parts += ["", "_pycaputo is not installed (optional `bench` extra): no peer comparison._"]
    parts += ["", f"Data: `work_precision.csv`, `work_precision.json`."]
    return "\n".join(parts)
