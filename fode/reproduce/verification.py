"""The verification suite: Mittag-Leffler accuracy, sympy checks, exact-solution residuals and
EOC tables of every solver method on every catalogue problem.

``run_verification(quick)`` computes everything into one dict (with ``"passed"``);
``format_text`` prints it for ``fode verify``; ``write_report`` writes Markdown, a PNG plot and
JSON; ``report_section(out_dir, quick)`` is the section of ``fode report``.

The EOC rule (floor, judged points, bands per method, cancellation exemptions) is
:mod:`fode.verification.eoc_rule`; theory is the problem's theoretical order for that method
(see :mod:`fode.verification.exact`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fode.outputs import save_figure, write_json
from fode.verification.eoc_rule import ERROR_FLOOR, LOWER_BAND, UPPER_BAND, judge_eoc

__all__ = [
    "ml_accuracy_results",
    "symbolic_results",
    "exact_solution_results",
    "eoc_results",
    "run_verification",
    "format_text",
    "write_report",
    "row_status",
    "draw_eoc",
    "plot_eoc",
    "report_section",
    "to_jsonable",
]

#: largest accepted |y(t) - Volterra form of y| for an exact solution (f is evaluated in float64)
RESIDUAL_TOLERANCE = 1e-12


def _timed(func, *args, **kwargs):
    start = time.perf_counter()
    out = func(*args, **kwargs)
    return out, time.perf_counter() - start


def ml_accuracy_results(quick: bool) -> dict:
    """Worst error per alpha band of fode's Mittag-Leffler function against the mpmath reference
    (:func:`fode.verification.ml_accuracy.accuracy_summary`)."""
    start = time.perf_counter()
    try:
        from fode.verification.ml_accuracy import accuracy_summary

        rows = [dict(r) for r in accuracy_summary(quick=quick)]
        error = None if rows else "accuracy_summary returned no rows"
    except Exception as exc:  # reported as a failed part, never skipped silently
        rows, error = [], f"{type(exc).__name__}: {exc}"
    passed = error is None and all(bool(r.get("passed")) for r in rows)
    return {"rows": rows, "passed": passed, "error": error, "seconds": time.perf_counter() - start}


def symbolic_results() -> dict:
    """The sympy checks of :mod:`fode.verification.symbolic`."""
    from fode.verification.symbolic import run_symbolic_checks

    checks, seconds = _timed(run_symbolic_checks)
    return {"checks": checks, "passed": bool(checks) and all(c["passed"] for c in checks), "seconds": seconds}


def exact_solution_results(quick: bool, problems: Sequence | None = None) -> dict:
    """Each catalogue solution against its own equation: the Volterra-form residual at ``T``
    (and ``T/2`` in the full run), by mpmath quadrature."""
    from fode.verification.exact import catalogue, volterra_residual

    start = time.perf_counter()
    rows = []
    for p in problems if problems is not None else catalogue():
        T = p.t_span[1]
        times = [T] if quick else [T / 2, T]
        try:
            res = volterra_residual(p, times)
            rows.append(
                {
                    "problem": p.name,
                    "times": times,
                    "residual": res,
                    "passed": bool(res <= RESIDUAL_TOLERANCE),
                    "error": None,
                }
            )
        except Exception as exc:
            rows.append(
                {
                    "problem": p.name,
                    "times": times,
                    "residual": None,
                    "passed": False,
                    "error": f"{type(exc).__name__}: {exc}",
                }
            )
    return {
        "rows": rows,
        "passed": all(r["passed"] for r in rows),
        "tolerance": RESIDUAL_TOLERANCE,
        "seconds": time.perf_counter() - start,
    }


def _signed_error(y: np.ndarray, exact: np.ndarray) -> float:
    """``y_N - y(T)`` at the component of the largest error (its sign shows a crossing)."""
    d = np.asarray(y, dtype=float) - np.asarray(exact, dtype=float)
    return float(d[int(np.argmax(np.abs(d)))])


def eoc_results(quick: bool, problems: Sequence | None = None, methods: Iterable[str] | None = None) -> dict:
    """Error at ``T`` and EOC of every method on every problem (``fode.studies.convergence``),
    judged by :func:`fode.verification.eoc_rule.judge_eoc`."""
    import fode
    from fode.studies.convergence import convergence
    from fode.verification.exact import METHODS, catalogue

    start = time.perf_counter()
    rows = []
    for p in problems if problems is not None else catalogue():
        steps = p.n_steps_quick if quick else p.n_steps
        exact_final = p.exact_final
        for m in methods if methods is not None else METHODS:
            expected = float(p.expected_order[m])
            opts = {"jac": p.jac} if (m in ("pi-trap", "flmm-trap") and p.jac is not None) else {}
            row: dict[str, Any] = {
                "problem": p.name,
                "method": m,
                "expected": expected,
                "n_steps": [int(n) for n in steps],
            }
            finals: dict[int, np.ndarray] = {}

            def solver(*args, _finals=finals, **kwargs):
                res = fode.solve(*args, **kwargs)
                _finals[int(kwargs["n_steps"])] = np.atleast_2d(res.y)[:, -1].copy()
                return res

            try:
                tab = convergence(
                    p.fun,
                    p.t_span,
                    p.y0,
                    p.alpha,
                    exact_final,
                    method=m,
                    n_steps=steps,
                    problem=p.name,
                    solver=solver,
                    **opts,
                )
                errors = [float(e) for e in tab.errors]
                verdict = judge_eoc(
                    steps,
                    errors,
                    expected,
                    m,
                    scale=float(np.max(np.abs(exact_final))),
                    exemption=p.eoc_exemptions.get(m),
                    upper=p.eoc_upper.get(m),
                )
                row.update(
                    errors=errors,
                    signed_errors=[_signed_error(finals[int(n)], exact_final) for n in steps],
                    eocs=[float(e) for e in tab.eoc],
                    eoc=verdict["eoc"],
                    rule=verdict["rule"],
                    band=verdict["band"],
                    floor=verdict["floor"],
                    judged=verdict["judged"],
                    exemption=verdict["exemption"],
                    seconds=float(np.sum(tab.times)),
                    passed=verdict["passed"],
                    error=None,
                )
            except Exception as exc:
                row.update(
                    errors=None,
                    eocs=None,
                    eoc=None,
                    seconds=None,
                    passed=False,
                    error=f"{type(exc).__name__}: {exc}",
                )
            rows.append(row)
    notes = {p.name: p.note for p in (problems if problems is not None else catalogue())}
    return {
        "rows": rows,
        "passed": bool(rows) and all(r["passed"] for r in rows),
        "notes": notes,
        "tolerance": LOWER_BAND,
        "upper_band": dict(UPPER_BAND),
        "floor": ERROR_FLOOR,
        "seconds": time.perf_counter() - start,
    }


def run_verification(quick: bool = False) -> dict:
    """Everything ``fode verify`` shows, as one dict; ``"passed"`` is True only if all parts pass."""
    start = time.perf_counter()
    out = {
        "quick": bool(quick),
        "ml_accuracy": ml_accuracy_results(quick),
        "symbolic": symbolic_results(),
        "exact_solutions": exact_solution_results(quick),
        "eoc": eoc_results(quick),
    }
    out["passed"] = all(out[k]["passed"] for k in ("ml_accuracy", "symbolic", "exact_solutions", "eoc"))
    out["seconds"] = time.perf_counter() - start
    return out


# --------------------------------------------------------------------------------------------
# output
# --------------------------------------------------------------------------------------------
def to_jsonable(obj: Any) -> Any:
    """Plain JSON types; non-finite floats become None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)


def _cell(x: Any) -> str:
    """Text for a Markdown table cell (a literal '|' is escaped)."""
    return str(x).replace("|", "\\|")


def _mark(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def _fmt(x, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def _ml_table(ml: dict) -> list[str]:
    lines = [
        "| alpha band | points | worst abs error / (1 + abs(E)) | worst point | worst error / tolerance "
        "| condition-limited points | result |",
        "|---|---:|---:|---|---:|---:|---|",
    ]
    for r in ml["rows"]:
        lines.append(
            f"| {r.get('alpha_band')} | {r.get('n_points')} | "
            f"{_fmt(r.get('worst_abs_error_scaled'), '.2e')} | {_cell(r.get('worst_point'))} | "
            f"{_fmt(r.get('worst_ratio_to_tolerance'), '.2f')} | {r.get('n_condition_limited', '-')} | "
            f"{_mark(bool(r.get('passed')))} |"
        )
    if ml["error"]:
        lines.append(f"| (failed: {_cell(ml['error'])}) | | | | | | FAIL |")
    return lines


def _symbolic_table(sym: dict) -> list[str]:
    lines = ["| check | result | detail |", "|---|---|---|"]
    for c in sym["checks"]:
        lines.append(f"| {_cell(c['name'])} | {_mark(c['passed'])} | {_cell(c['detail'])} |")
    return lines


def _residual_table(ex: dict) -> list[str]:
    lines = ["| problem | times | max residual | result |", "|---|---|---:|---|"]
    for r in ex["rows"]:
        res = _fmt(r["residual"], ".1e") if r["error"] is None else _cell(r["error"])
        lines.append(
            f"| {r['problem']} | {', '.join(f'{t:g}' for t in r['times'])} | {res} | {_mark(r['passed'])} |"
        )
    return lines


def _band_text(band) -> str:
    low, high = band
    return f"[{low:.2f}, {high:.2f}]" if high is not None else f">= {low:.2f}"


def _eoc_table(eoc: dict) -> list[str]:
    lines = [
        "| problem | method | N (finest judged) | error at T | judged EOC | rule | theory | band | result |",
        "|---|---|---:|---:|---:|---|---:|---|---|",
    ]
    for r in eoc["rows"]:
        if r["error"] is not None:
            lines.append(
                f"| {r['problem']} | {r['method']} | - | {_cell(r['error'])} | - | - | {r['expected']:.2f} "
                "| - | FAIL |"
            )
            continue
        judged = r.get("judged") or []
        last = judged[-1] if judged else len(r["errors"]) - 1
        mark = _mark(r["passed"]) + (" (exempt)" if r.get("exemption") else "")
        lines.append(
            f"| {r['problem']} | {r['method']} | {r['n_steps'][last]} | {r['errors'][last]:.2e} | "
            f"{_fmt(r['eoc'], '.3f')} | {r.get('rule', '-')} | {r['expected']:.2f} | "
            f"{_band_text(r['band']) if r.get('band') else '-'} | {mark} |"
        )
    return lines


def _rule_text(eoc: dict) -> str:
    bands = ", ".join(f"{m} +{b:g}" for m, b in eoc.get("upper_band", UPPER_BAND).items())
    return (
        f"Errors at most {eoc.get('floor', ERROR_FLOOR):.0e} x max(1, |y(T)|) are at rounding level and "
        f"not judged. The judged EOC is the one between the two finest grids above that floor; it fails "
        f"more than {eoc['tolerance']} below theory or above theory + the method's upper band ({bands}): "
        "a method's EOC reaches theory from above where its next error term has the sign of the "
        "leading one (pre-asymptotic superconvergence). Exempt rows (reason below) are judged by the "
        "grid-average EOC between the coarsest and the finest grid above the floor, lower band only."
    )


def _exemption_lines(eoc: dict) -> list[str]:
    lines = []
    for r in eoc["rows"]:
        if r.get("exemption") and r.get("signed_errors"):
            signed = ", ".join(
                f"{n}: {e:+.2e}" for n, e in zip(r["n_steps"], r["signed_errors"], strict=True)
            )
            lines.append(f"- `{r['problem']}` / `{r['method']}`: {r['exemption']}. Signed errors: {signed}.")
    return lines


def format_text(results: dict) -> str:
    """Plain-text summary for the terminal (Markdown tables)."""
    ml, sym, ex, eoc = (results[k] for k in ("ml_accuracy", "symbolic", "exact_solutions", "eoc"))
    parts = [
        f"Mittag-Leffler accuracy against the mpmath reference: {_mark(ml['passed'])} ({ml['seconds']:.1f} s)"
    ]
    parts += _ml_table(ml)
    parts += [
        "",
        f"sympy checks: {_mark(sym['passed'])} ({sum(c['passed'] for c in sym['checks'])}/"
        f"{len(sym['checks'])} passed, {sym['seconds']:.1f} s)",
    ]
    parts += _symbolic_table(sym)
    parts += [
        "",
        f"Exact solutions against their Volterra form (mpmath quad, tol {ex['tolerance']:.0e}): "
        f"{_mark(ex['passed'])} ({ex['seconds']:.1f} s)",
    ]
    parts += _residual_table(ex)
    parts += [
        "",
        f"EOC at T, every method on every catalogue problem: {_mark(eoc['passed'])} ({eoc['seconds']:.1f} s)",
        _rule_text(eoc),
    ]
    parts += _eoc_table(eoc)
    exempt = _exemption_lines(eoc)
    if exempt:
        parts += ["Exemptions:", *exempt]
    parts += [
        "",
        f"verification {_mark(results['passed'])} in {results['seconds']:.1f} s"
        + (" (quick)" if results.get("quick") else ""),
    ]
    return "\n".join(parts)


def row_status(row: dict) -> str:
    """How a row of :func:`eoc_results` is drawn and named: ``"pass"``, ``"exempt"`` (passed by
    a stated cancellation exemption), ``"fail"`` or ``"no result"`` (the run raised)."""
    if row.get("error") is not None or not row.get("errors"):
        return "no result"
    if not row.get("passed"):
        return "fail"
    return "exempt" if row.get("exemption") else "pass"


def _legend_label(row: dict) -> str:
    """``method  EOC measured / theory`` and the row's status where it is not a plain pass."""
    status = row_status(row)
    if status == "no result":
        return f"{row['method']}: FAIL, no result"
    label = f"{row['method']}  {_fmt(row.get('eoc'), '.2f')} / {row['expected']:.2f}"
    if status == "exempt":
        label += "  exempt"
    elif status == "fail":
        label += "  FAIL"
    return label


#: how each status is drawn: line style, marker face ("none": hollow), line width
_STATUS_STYLE = {"pass": ("-", None, 1.4), "exempt": ("--", "none", 1.4), "fail": ("-", None, 2.6)}


def draw_eoc(eoc: dict):
    """The figure of :func:`plot_eoc` (a matplotlib Figure; the caller closes it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullLocator

    rows = eoc["rows"]
    problems = list(dict.fromkeys(r["problem"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    colours = {m: f"C{i}" for i, m in enumerate(methods)}
    floor = eoc.get("floor", ERROR_FLOOR)
    ncol = 2 if len(problems) > 1 else 1
    nrow = max(1, math.ceil(len(problems) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(7.6 * ncol, 2.9 * nrow + 1.4), squeeze=False)
    for ax, name in zip(axes.flat, problems, strict=False):
        mine = [r for r in rows if r["problem"] == name]
        failed = [r for r in mine if row_status(r) in ("fail", "no result")]
        lowest = math.inf
        for r in mine:
            status = row_status(r)
            colour = colours[r["method"]]
            if status == "no result":  # nothing to draw: a legend entry says so
                ax.plot([], [], "x", color=colour, ms=8, mew=2, label=_legend_label(r))
                continue
            n = np.asarray(r["n_steps"], dtype=float)
            err = np.asarray(r["errors"], dtype=float)
            positive = err > 0
            judged = np.zeros(err.size, dtype=bool)
            judged[[i for i in (r.get("judged") or []) if i < err.size]] = True
            style, face, width = _STATUS_STYLE[status]
            ax.loglog(
                n[positive],
                err[positive],
                style,
                color=colour,
                lw=width,
                marker="o",
                ms=5,
                mfc=face or colour,
                mew=1.3,
                label=_legend_label(r),
            )
            below = positive & ~judged  # at the floor: drawn, not judged
            if below.any():
                ax.loglog(n[below], err[below], "s", color="0.55", mfc="white", ms=7, mew=1.2, zorder=3)
            signed = r.get("signed_errors")
            if signed:  # the signed error y_N - y(T) has turned against the coarsest grid's sign
                s = np.sign(np.asarray(signed, dtype=float))
                turned = positive & (s != s[0]) & (s != 0)
                if turned.any():
                    ax.loglog(n[turned], err[turned], "v", color=colour, mfc="none", ms=11, mew=1.3)
            if status == "fail":
                ax.loglog(n[positive], err[positive], "X", color="red", ms=9, mec="black", mew=0.6, zorder=4)
            lowest = min(lowest, float(err[positive].min(initial=math.inf)))
        if lowest <= 100 * floor:  # the floor only where a point comes near it
            ax.axhline(floor, color="0.4", ls=":", lw=1.2)
            ax.annotate(
                f"floor {floor:.0e} (not judged below)",
                (0.01, floor),
                xycoords=("axes fraction", "data"),
                ha="left",
                va="bottom",
                fontsize=8,
                color="0.3",
            )
        title = name + (f"  -  FAIL: {', '.join(r['method'] for r in failed)}" if failed else "")
        ax.set_title(
            title, fontsize=11, color="red" if failed else "black", fontweight="bold" if failed else None
        )
        ax.set_xlabel("N (steps)", fontsize=9)
        ax.set_ylabel("error at T", fontsize=9)
        ax.tick_params(labelsize=8)
        grid = sorted({int(n) for r in mine if r.get("n_steps") for n in r["n_steps"]})
        ax.set_xticks(grid, [str(n) for n in grid])
        ax.xaxis.set_minor_locator(NullLocator())
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(
            fontsize=8.5,
            loc="center left",
            bbox_to_anchor=(1.01, 0.5),
            frameon=False,
            title="EOC measured / theory",
            title_fontsize=8.5,
        )
    for ax in list(axes.flat)[len(problems) :]:
        ax.set_visible(False)
    n_fail = sum(row_status(r) in ("fail", "no result") for r in rows)
    n_exempt = sum(row_status(r) == "exempt" for r in rows)
    fig.suptitle(
        f"fode verify: error at T against N, every method on every catalogue problem "
        f"({len(rows) - n_fail} of {len(rows)} rows pass, {n_exempt} of them by a stated exemption"
        + (f", {n_fail} FAIL" if n_fail else "")
        + ")",
        fontsize=12,
        color="red" if n_fail else "black",
    )
    fig.text(
        0.01,
        0.005,
        "Filled markers, solid line: judged by the EOC of the two finest grids above the floor. "
        "Hollow markers, dashed line: exempt (an error-constant cancellation stated by the problem): "
        "judged by the grid-average EOC,\nlower band only; the report lists the reason and the signed errors. "
        "Large triangles: the signed error y_N - y(T) has changed sign. Red X, thick line, red title: "
        "the row FAILS. Grey squares: at the floor, not judged.",
        fontsize=9,
        va="bottom",
    )
    fig.tight_layout(rect=(0, 0.04, 1, 0.97))
    return fig


def plot_eoc(eoc: dict, path: Path) -> Path:
    """Error at T against N, one panel per problem, one line per method, on log-log axes; exempt
    rows hollow and dashed, failed rows marked red, points at the floor grey (PNG)."""
    import matplotlib.pyplot as plt

    fig = draw_eoc(eoc)
    save_figure(fig, path, dpi=100)
    plt.close(fig)
    return path


def write_report(results: dict, out_dir: Path) -> str:
    """Write ``verification.json`` and ``verification_eoc.png`` into ``out_dir``; return Markdown."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "verification.json", to_jsonable(results), indent=1)
    png = plot_eoc(results["eoc"], out_dir / "verification_eoc.png")
    ml, sym, ex, eoc = (results[k] for k in ("ml_accuracy", "symbolic", "exact_solutions", "eoc"))
    parts = [
        f"**Overall: {_mark(results['passed'])}** ({'quick' if results.get('quick') else 'full'} run, "
        f"{results['seconds']:.1f} s). Reproduce: `fode verify{' --quick' if results.get('quick') else ''}`.",
        "",
        f"### Mittag-Leffler accuracy ({_mark(ml['passed'])})",
        "",
        "fode's float64 Mittag-Leffler function against the mpmath reference (`fode.verification.reference`), "
        "worst |E - E_ref| / (1 + |E_ref|) per alpha band; the tolerance is 1e-14, or the float64 "
        "condition limit where that is larger (see `fode.verification.ml_accuracy`).",
        "",
        *_ml_table(ml),
        "",
        f"### sympy checks ({_mark(sym['passed'])}, {sym['seconds']:.1f} s)",
        "",
        "Riemann-Liouville and Caputo derivatives from their definitions (Eqs. 11-12), the transition "
        "formula Eq. (13), the power rule, and the Laplace derivation of the contact-phase solution. Each "
        "check simplifies a difference to 0 and compares both sides numerically.",
        "",
        *_symbolic_table(sym),
        "",
        f"### Exact solutions against their equations ({_mark(ex['passed'])})",
        "",
        f"|y(t) - Taylor - I^a f(s, y(s))| with the fractional integral by mpmath quadrature "
        f"(tolerance {ex['tolerance']:.0e}).",
        "",
        *_residual_table(ex),
        "",
        f"### EOC of every method on every catalogue problem ({_mark(eoc['passed'])}, {eoc['seconds']:.1f} s)",
        "",
        f"Error = max over components of |y_N - y(T)|. {_rule_text(eoc)} "
        "The rule: `fode.verification.eoc_rule`.",
        "",
        f"![EOC]({png.name})",
        "",
        *_eoc_table(eoc),
        "",
        *(["Exemptions:", "", *_exemption_lines(eoc), ""] if _exemption_lines(eoc) else []),
        "Theory per problem:",
        "",
        *[f"- `{name}`: {note}" for name, note in eoc["notes"].items()],
        "",
        "Data: `verification.json`.",
    ]
    return "\n".join(parts)


def report_section(out_dir: Path, quick: bool) -> tuple[str, bool]:
    """The Verification section of ``fode report``: its Markdown and whether every check passed
    (``fode report`` exits non-zero when not)."""
    results = run_verification(quick=quick)
    return write_report(results, Path(out_dir)), bool(results["passed"])
