"""The solver benchmarks in Markdown: the work-precision section of ``fode report`` and the tables
``fode bench`` prints (work-precision, peer ratios, tolerance proportionality, speed ratio and
scaling).

The studies themselves are library code: :mod:`fode.studies.work_precision` (rows, ratios, plots,
the adaptive study) and :mod:`fode.studies.speed` (scaling with N, speed against pycaputo).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from fode.studies.peers import PEER_METHODS, pycaputo_available
from fode.studies.work_precision import (
    ADAPTIVE_NORM_TEXT,
    ATOL_FACTOR,
    FODE_METHODS,
    NORM_TEXT,
    AdaptiveRow,
    WorkPrecisionRow,
    adaptive_study,
    benchmark_problems,
    measure_work_precision,
    plot_adaptive,
    plot_work_precision,
    powers_of_two,
    proportionality,
    ratios_equal_error,
    ratios_equal_n,
    write_adaptive_rows,
    write_rows,
)
from fode.verification.exact import Problem

__all__ = [
    "tables_markdown",
    "ratios_markdown",
    "proportionality_markdown",
    "speed_ratio_markdown",
    "scaling_markdown",
    "report_section",
    "adaptive_section",
]


def _fmt(x: float | None, spec: str = ".2e") -> str:
    return "-" if x is None else format(x, spec)


def _fmt_ratio(x: float | None) -> str:
    return "-" if x is None else (f"{x:.1f}" if x >= 10 else f"{x:.2g}")


def tables_markdown(rows: Sequence[WorkPrecisionRow], problems: Sequence[Problem] = ()) -> str:
    """Per problem, a wide Markdown table: N, then error at T and seconds for each method."""
    described = {p.name: p.description for p in problems if p.description}
    parts = []
    for problem in dict.fromkeys(r.problem for r in rows):
        methods = list(dict.fromkeys(r.method for r in rows if r.problem == problem))
        cell = {(r.method, r.N): r for r in rows if r.problem == problem}
        ns = sorted({r.N for r in rows if r.problem == problem})
        header = "| N | " + " | ".join(f"{m} error | {m} s" for m in methods) + " |"
        rule = "|---:|" + "---:|---:|" * len(methods)
        lines = [
            f"**{problem}**" + (f": {described[problem]}" if problem in described else ""),
            "",
            header,
            rule,
        ]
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
    peers = [m for m in PEER_METHODS if any(r.method == m for r in rows)]
    if not peers:
        return ""
    lines = [
        "Time ratio at equal N (peer seconds / fode seconds; > 1 means fode is faster):",
        "",
        "| problem | N | fode method | fode s | peer method | peer s | ratio |",
        "|---|---:|---|---:|---|---:|---:|",
    ]
    for d in ratios_equal_n(rows):
        lines.append(
            f"| {d['problem']} | {d['N']} | {d['fode_method']} | {d['fode_seconds']:.3g} | "
            f"{d['peer_method']} | {d['peer_seconds']:.3g} | {_fmt_ratio(d['ratio'])} |"
        )
    present = [m for m in fode_methods if any(r.method == m for r in rows)]
    lines += [
        "",
        "Time ratio at equal error (peer seconds / seconds fode's method needs for the same "
        "error, interpolated in log-log; '>=' = fode's fastest run is already more accurate, a lower "
        "bound; '-' = fode's most accurate run did not reach that error):",
        "",
        "| problem | peer method | N | peer error | peer s | " + " | ".join(present) + " |",
        "|---|---|---:|---:|---:|" + "---:|" * len(present),
    ]
    for d in ratios_equal_error(rows, peers, present):
        lines.append(
            f"| {d['problem']} | {d['peer_method']} | {d['N']} | {d['peer_error']:.2e} | "
            f"{d['peer_seconds']:.3g} | "
            + " | ".join((">=" if m in d["lower_bounds"] else "") + _fmt_ratio(d[m]) for m in present)
            + " |"
        )
    return "\n".join(lines)


def proportionality_markdown(rows: Iterable[AdaptiveRow]) -> str:
    """The tolerance-proportionality table in Markdown, with the fitted slope per problem and
    method (least squares in log-log over all its tolerances)."""
    table = proportionality(rows)
    lines = [
        f"Tolerance proportionality (atol = rtol * {ATOL_FACTOR:g}; error = max-norm over the run's own grid "
        "against the exact solution; slope = local log-log slope against the previous rtol):",
        "",
        "| problem | method | rtol | steps | rejected | max-norm error | error/rtol | local slope | error at T |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for d in table:
        slope = "-" if d["slope"] is None else f"{d['slope']:.2f}"
        lines.append(
            f"| {d['problem']} | {d['method']} | {d['rtol']:.0e} | {d['N']} | {d['nrejected']} | "
            f"{d['error_max']:.2e} | {d['ratio']:.2f} | {slope} | {d['error_final']:.2e} |"
        )
    fits = []
    for key in dict.fromkeys((d["problem"], d["method"]) for d in table):
        pts = [(d["rtol"], d["error_max"]) for d in table if (d["problem"], d["method"]) == key]
        if len(pts) >= 2 and all(e > 0 for _, e in pts):
            slope = float(np.polyfit(np.log10([p[0] for p in pts]), np.log10([p[1] for p in pts]), 1)[0])
            worst = max(e / r for r, e in pts)
            fits.append(
                f"| {key[0]} | {key[1]} | {pts[0][0]:.0e} .. {pts[-1][0]:.0e} | {slope:.2f} | {worst:.2f} |"
            )
    if fits:
        lines += [
            "",
            "| problem | method | rtol range | fitted slope | max error/rtol |",
            "|---|---|---|---:|---:|",
        ] + fits
    return "\n".join(lines)


def speed_ratio_markdown(d: dict, target: float = 20.0) -> str:
    """The table of :func:`fode.studies.speed.speed_ratio` and its ratio against ``target``."""
    lines = [
        f"fode `pece` against pycaputo `PECE` on {d['problem']} at N = {d['N']} (error at T):",
        "",
        "| solver | wall s | CPU s | error at T |",
        "|---|---:|---:|---:|",
        f"| fode pece | {d['fode_seconds']:.4g} | {d['fode_cpu_seconds']:.4g} | {d['fode_error']:.3e} |",
    ]
    if d["ratio"] is None:
        lines += ["", "pycaputo is not installed: no ratio."]
    else:
        verdict = "meets" if d["ratio"] >= target else "MISSES"
        lines += [
            f"| pycaputo PECE | {d['peer_seconds']:.4g} | {d['peer_cpu_seconds']:.4g} | {d['peer_error']:.3e} |",
            "",
            f"fode is {d['ratio']:.1f}x faster at equal N in wall time ({verdict} the {target:g}x "
            f"target), {d['cpu_ratio']:.1f}x in CPU time.",
        ]
    return "\n".join(lines)


def scaling_markdown(table: list[dict], alpha: float = 0.5) -> str:
    """The table of :func:`fode.studies.speed.scaling`."""
    lines = [
        f"Scaling of fode `pece` on D^{alpha:g} y = -y, T = 1 (error at T; "
        "local exponent = log2(t_2N / t_N): 1 = linear, 2 = quadratic):",
        "",
        "| N | seconds | error | t/(N log2 N) [us] | local exponent |",
        "|---:|---:|---:|---:|---:|",
    ]
    for d in table:
        exp = "-" if d["local_exponent"] is None else f"{d['local_exponent']:.2f}"
        lines.append(
            f"| {d['N']} | {d['seconds']:.3g} | {d['error']:.2e} | {d['us_per_N_log2N']:.4f} | {exp} |"
        )
    return "\n".join(lines)


def report_section(out_dir: Path, quick: bool) -> str:
    """The report's work-precision section: tables, peer ratios (when pycaputo is installed), a
    PNG plot, CSV and JSON. Quick: N = 2^5..2^9 (peers to 2^8), a few seconds; full:
    N = 2^6..2^14 (peers to 2^11)."""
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
    rows = measure_work_precision(
        problems, methods, steps, repeats=3 if quick else 5, min_seconds=0.05 if quick else 0.2
    )
    write_rows(rows, out_dir)
    png = plot_work_precision(rows, out_dir / "work_precision.png", {p.name: p.description for p in problems})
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
    parts += ["", "Data: `work_precision.csv`, `work_precision.json`."]
    parts += ["", adaptive_section(out_dir, quick)]
    return "\n".join(parts)


def adaptive_section(
    out_dir: Path | None, quick: bool, progress: Callable[[AdaptiveRow], None] | None = None
) -> str:
    """Markdown: adaptive against uniform work-precision (plot and CSV into ``out_dir`` when
    given) and the tolerance-proportionality table, from
    :func:`fode.studies.work_precision.adaptive_study` (its grids and tolerances)."""
    rows, prop, problems = adaptive_study(quick, progress)
    parts = [
        f"Adaptive (error-controlled) runs beside uniform ones. Norms: {ADAPTIVE_NORM_TEXT}. "
        f"atol = rtol * {ATOL_FACTOR:g}. Wall time best of up to 3 runs for runs under 0.2 s.",
        "",
    ]
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        png = plot_adaptive(
            rows, out_dir / "work_precision_adaptive.png", {p.name: p.description for p in problems}
        )
        write_adaptive_rows(rows + [r for r in prop if r not in rows], out_dir)
        parts += [f"![adaptive work-precision]({png.name})", "", "Data: `work_precision_adaptive.csv`.", ""]
    parts.append(proportionality_markdown(prop))
    return "\n".join(parts)
