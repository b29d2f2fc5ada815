"""Convergence studies: the empirical order of convergence (EOC) of a method on a problem.

The EOC between two runs with steps ``h1 > h2`` and errors ``e1, e2`` is
``log(e1/e2) / log(h1/h2)`` (``log2(e_N / e_2N)`` when the step count doubles).

What "error" means is the study's *reference*:

* ``"exact"``: ``|y_N - y|`` against a given exact solution.
* ``"successive"`` (no reference solution): ``d_N = |y_N - y_rN|`` between successive runs whose
  step counts grow by a constant factor ``r``. If ``y_N - y = C h^p + o(h^p)`` then
  ``d_N = |C| h^p (1 - r^-p) + ...``, so ``log(d_N / d_rN) / log r -> p``: the same EOC formula
  applied to the differences. The max norm compares the runs on the coarse grid ``t_0..t_N``.
* ``"richardson"``: error against ``y_R = y_M + (y_M - y_{M/r}) / (r^p - 1)`` built from the two
  finest runs, ``p`` the EOC of the three finest runs' differences (or ``order=``). Its last EOC
  equals the successive one by construction; its errors are estimates of the true error.
* ``"finest"``: error against one much finer run (``reference_n_steps``, default 16 times the
  finest ``N``; optionally another ``reference_method``). Its own error biases the finest rows.

Wall times exclude one untimed warm-up run at the smallest ``N`` (imports, caches, first-call
costs), unless ``warmup=False``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

__all__ = ["ConvergenceTable", "ConvergenceStudy", "StudyProblem", "as_study_problem", "convergence",
           "empirical_order", "NORMS", "REFERENCES"]

NORMS = ("final", "max")
REFERENCES = ("exact", "successive", "richardson", "finest")
_NORM_TEXT = {
    "final": "absolute error at the final time T",
    "max": "maximum absolute error over the grid",
}
#: the clock of the timed runs (a module attribute so that tests can substitute a fake one)
_clock = time.perf_counter

_QUANTITY_HEADER = {"exact": "error", "successive": "difference", "richardson": "error (est.)",
                    "finest": "error"}


def empirical_order(h: Sequence[float], errors: Sequence[float]) -> np.ndarray:
    """EOC between consecutive runs: ``log(e_i / e_{i+1}) / log(h_i / h_{i+1})``.

    Returns an array one shorter than ``errors``. An entry is NaN only where one of the two
    errors is exactly zero (no order can be measured); ``ConvergenceTable`` prints it as ``-``.
    """
    h = np.asarray(h, dtype=float)
    e = np.asarray(errors, dtype=float)
    if h.ndim != 1 or e.shape != h.shape:
        raise ValueError(f"h and errors must be 1-d of equal length, got shapes {h.shape} and {e.shape}")
    if h.size < 2:
        raise ValueError(f"h must hold at least 2 steps to measure an order, got {h.size}")
    if not (np.all(np.isfinite(h)) and np.all(h > 0)):
        raise ValueError("h must hold positive finite steps")
    if np.any(np.diff(h) == 0):
        raise ValueError("h must hold distinct steps")
    if not (np.all(np.isfinite(e)) and np.all(e >= 0)):
        raise ValueError("errors must be finite and non-negative")
    with np.errstate(divide="ignore", invalid="ignore"):
        eoc = np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])
    eoc[(e[:-1] == 0) | (e[1:] == 0)] = np.nan
    return eoc


@dataclass
class ConvergenceTable:
    """Errors, EOC and wall times of one method over a sequence of step counts.

    ``eoc[i]`` is the order measured between rows ``i`` and ``i + 1`` (one entry fewer than the
    rows); ``times[i]`` is the wall time of run ``i`` in seconds. ``reference`` is one of
    :data:`REFERENCES`; ``against[i]`` says what row ``i`` was compared with (``"exact"``,
    ``"N=128"``, ...); ``reference_note`` describes the reference in words; ``warmup_n`` is the
    step count of the untimed warm-up run (``None``: the first row's time includes warm-up).
    """

    method: str
    norm: str
    n_steps: np.ndarray
    h: np.ndarray
    errors: np.ndarray
    times: np.ndarray
    eoc: np.ndarray = field(init=False)
    problem: str = ""
    reference: str = "exact"
    against: list[str] | None = None
    reference_note: str = ""
    component: int | None = None
    warmup_n: int | None = None

    def __post_init__(self) -> None:
        if self.reference not in REFERENCES:
            raise ValueError(f"reference must be one of {REFERENCES}, got {self.reference!r}")
        self.n_steps = np.asarray(self.n_steps, dtype=int)
        self.h = np.asarray(self.h, dtype=float)
        self.errors = np.asarray(self.errors, dtype=float)
        self.times = np.asarray(self.times, dtype=float)
        if self.against is None:
            self.against = ["exact" if self.reference == "exact" else ""] * len(self.n_steps)
        self.eoc = empirical_order(self.h, self.errors)

    @property
    def norm_description(self) -> str:
        """What the error column measures, including the reference, in words."""
        comp = "max over components" if self.component is None else f"component {self.component}"
        if self.reference == "exact":
            return f"{_NORM_TEXT[self.norm]} against the exact solution ({comp})"
        if self.reference == "successive":
            where = ("at the final time T" if self.norm == "final"
                     else "maximised over the coarse grid t_0..t_N")
            return (f"difference |y_N - y_rN| between successive refinements {where}, "
                    f"no reference solution ({comp})")
        where = "at the final time T" if self.norm == "final" else "maximised over the coarse grid t_0..t_N"
        return f"absolute error {where} against {self.reference_note} ({comp})"

    @property
    def final_order(self) -> float:
        """The EOC between the two finest runs (NaN only if one of their errors is zero)."""
        return float(self.eoc[-1])

    @property
    def timing_note(self) -> str:
        if self.warmup_n is None:
            return "seconds: wall time of each run; the first row includes one-time warm-up"
        return (f"seconds: wall time of each run, excluding one untimed warm-up run at N = "
                f"{self.warmup_n} (imports, caches)")

    def to_rows(self) -> list[dict[str, Any]]:
        """One dict per run; ``eoc`` is ``None`` for the first run (no coarser run to compare)."""
        rows = []
        for i in range(len(self.n_steps)):
            eoc = None if i == 0 or math.isnan(self.eoc[i - 1]) else float(self.eoc[i - 1])
            rows.append({
                "problem": self.problem,
                "method": self.method,
                "reference": self.reference,
                "norm": self.norm,
                "N": int(self.n_steps[i]),
                "against": self.against[i],
                "h": float(self.h[i]),
                "error": float(self.errors[i]),
                "eoc": eoc,
                "seconds": float(self.times[i]),
            })
        return rows

    def to_markdown(self) -> str:
        """A Markdown table; the caption names the method, the reference and the norm."""
        title = f"{self.problem}, " if self.problem else ""
        exact = self.reference == "exact"
        head = "| N | h | error | EOC | seconds |" if exact else \
            f"| N | against | h | {_QUANTITY_HEADER[self.reference]} | EOC | seconds |"
        lines = [
            f"{title}method `{self.method}`, reference `{self.reference}`: {self.norm_description} "
            "(EOC = log(e_i/e_(i+1))/log(h_i/h_(i+1)); '-' on the first row); "
            f"{self.timing_note}:",
            "",
            head,
            "|---:|---:|---:|---:|---:|" if exact else "|---:|---|---:|---:|---:|---:|",
        ]
        for row in self.to_rows():
            eoc = "-" if row["eoc"] is None else f"{row['eoc']:.3f}"
            cells = [str(row["N"])] + ([] if exact else [row["against"]])
            cells += [f"{row['h']:.3e}", f"{row['error']:.3e}", eoc, f"{row['seconds']:.3g}"]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)


@dataclass
class ConvergenceStudy:
    """Several :class:`ConvergenceTable` s of one problem (methods x references), same runs."""

    tables: list[ConvergenceTable]
    problem: str = ""

    def __iter__(self):
        return iter(self.tables)

    def __len__(self) -> int:
        return len(self.tables)

    def table(self, method: str, reference: str | None = None) -> ConvergenceTable:
        """The table of ``method`` (and ``reference``, needed when the study has several)."""
        hits = [t for t in self.tables if t.method == method and reference in (None, t.reference)]
        if len(hits) != 1:
            raise KeyError(f"{len(hits)} tables for method={method!r}, reference={reference!r}")
        return hits[0]

    def to_rows(self) -> list[dict[str, Any]]:
        return [row for t in self.tables for row in t.to_rows()]

    def summary_markdown(self) -> str:
        """One line per table: method, reference, norm, N range, EOC of the two finest rows."""
        lines = ["| method | reference | measured | N | finest EOC |", "|---|---|---|---|---:|"]
        for t in self.tables:
            eoc = "-" if math.isnan(t.final_order) else f"{t.final_order:.3f}"
            quantity = {"exact": "error vs exact", "successive": "difference y_N - y_rN",
                        "richardson": "error vs Richardson", "finest": "error vs finer run"}[t.reference]
            norm = "at T" if t.norm == "final" else "max on coarse grid"
            lines.append(f"| {t.method} | {t.reference} | {quantity} {norm} | "
                         f"{t.n_steps[0]}..{t.n_steps[-1]} | {eoc} |")
        return "\n".join(lines)

    def to_markdown(self) -> str:
        return "\n\n".join(t.to_markdown() for t in self.tables)

    def write_csv(self, path: str | Path) -> Path:
        """Every row of every table as CSV (header: the keys of :meth:`ConvergenceTable.to_rows`)."""
        import csv

        path = Path(path)
        rows = self.to_rows()
        keys = list(rows[0]) if rows else ["problem", "method", "reference", "norm", "N", "against",
                                           "h", "error", "eoc", "seconds"]
        with path.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=keys)
            writer.writeheader()
            for row in rows:
                writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
        return path


@dataclass
class StudyProblem:
    """A Caputo problem ``D^alpha y = fun(t, y)`` as a convergence study needs it.

    ``exact(t)`` (optional) returns ``y`` at the times ``t``: shape ``(n, len(t))`` for an array,
    or ``(n,)`` / a scalar for one time; ``exact_final`` is ``y(T)``. ``options`` go to the
    solver for every method; ``jac`` only to the methods that use a Jacobian.
    """

    fun: Callable[[float, np.ndarray], np.ndarray]
    t_span: tuple[float, float]
    y0: Any
    alpha: Any
    exact: Callable[[np.ndarray], Any] | None = None
    exact_final: np.ndarray | None = None
    options: dict[str, Any] = field(default_factory=dict)
    jac: Callable | None = None
    name: str = ""


_PROBLEM_KEYS = ("fun", "t_span", "y0", "alpha")
_OPTIONAL_KEYS = ("exact", "exact_final", "options", "jac", "name", "description")
_JAC_METHODS = ("pi-trap", "flmm-trap", "flmm-bdf2")


def as_study_problem(obj: Any, where: str = "the problem") -> StudyProblem:
    """A :class:`StudyProblem` from a mapping or an object with attributes ``fun``, ``t_span``,
    ``y0``, ``alpha`` and optionally ``exact``, ``exact_final``, ``options``, ``jac``, ``name``.

    Raises ValueError naming ``where`` and the missing or malformed entry.
    """
    if isinstance(obj, StudyProblem):
        return obj
    if isinstance(obj, Mapping):
        unknown = sorted(str(k) for k in obj if k not in _PROBLEM_KEYS + _OPTIONAL_KEYS)
        if unknown:
            raise ValueError(f"{where} has unknown key(s) {', '.join(map(repr, unknown))}; allowed: "
                             f"{', '.join(_PROBLEM_KEYS)} (required), {', '.join(_OPTIONAL_KEYS)}")
        missing = [k for k in _PROBLEM_KEYS if k not in obj]
        get = obj.get
    else:
        missing = [k for k in _PROBLEM_KEYS if not hasattr(obj, k)]
        get = lambda k, default=None: getattr(obj, k, default)  # noqa: E731
    if missing:
        kind = "dict" if isinstance(obj, Mapping) else type(obj).__name__
        raise ValueError(f"{where} ({kind}) lacks {', '.join(map(repr, missing))}: a problem needs "
                         f"fun, t_span, y0, alpha (optional: exact, options, jac, name)")
    fun = get("fun")
    if not callable(fun):
        raise ValueError(f"{where}: 'fun' must be callable as fun(t, y), got {type(fun).__name__}")
    t_span = get("t_span")
    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: 't_span' must be a pair (t0, T) of numbers, got {t_span!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise ValueError(f"{where}: 't_span' must be finite with T > t0, got {t_span!r}")
    exact = get("exact", None)
    exact_final = get("exact_final", None)
    if exact is not None and not callable(exact):
        if isinstance(obj, Mapping):
            raise ValueError(f"{where}: 'exact' must be a callable exact(t) returning y at t "
                             f"(or leave it out), got {type(exact).__name__}")
        exact_final, exact = exact, None
    if exact_final is not None:
        exact_final = np.atleast_1d(np.asarray(exact_final, dtype=float))
    options = get("options", None) or {}
    if not isinstance(options, Mapping):
        raise ValueError(f"{where}: 'options' must be a dict of solver options, got {type(options).__name__}")
    jac = get("jac", None)
    if jac is not None and not callable(jac):
        raise ValueError(f"{where}: 'jac' must be callable as jac(t, y), got {type(jac).__name__}")
    name = get("name", "") or ""
    return StudyProblem(fun=fun, t_span=(t0, t1), y0=get("y0"), alpha=get("alpha"), exact=exact,
                        exact_final=exact_final, options=dict(options), jac=jac, name=str(name))


def _check_n_steps(n_steps: Sequence[int]) -> np.ndarray:
    try:
        values = [int(n) for n in n_steps]
    except (TypeError, ValueError):
        raise ValueError(f"n_steps must be a sequence of integers >= 1, got {n_steps!r}") from None
    if any(v != n for v, n in zip(values, n_steps)) or any(v < 1 for v in values):
        raise ValueError(f"n_steps must be a sequence of integers >= 1, got {n_steps!r}")
    if len(values) < 2:
        raise ValueError(f"n_steps must hold at least 2 step counts, got {len(values)}")
    if any(b <= a for a, b in zip(values, values[1:])):
        raise ValueError(f"n_steps must be strictly increasing, got {values}")
    return np.asarray(values, dtype=int)


def _refinement_ratio(steps: np.ndarray, reference: str) -> int:
    """The constant integer factor between successive step counts (needed without an exact y)."""
    if len(steps) < 3:
        raise ValueError(f"n_steps must hold at least 3 step counts for reference={reference!r} "
                         f"(two differences give one EOC), got {list(map(int, steps))}")
    ratios = {int(b) // int(a) if b % a == 0 else None for a, b in zip(steps, steps[1:])}
    if len(ratios) != 1 or None in ratios:
        raise ValueError(f"n_steps must grow by one constant integer factor for reference={reference!r} "
                         f"(e.g. 64, 128, 256), got {list(map(int, steps))}")
    return ratios.pop()


def _exact_on(exact: Callable, t: np.ndarray, n: int) -> np.ndarray:
    """``exact`` on the times ``t`` as shape ``(n, len(t))``: vectorised if it returns that shape,
    else evaluated one time at a time (each call returning shape ``(n,)`` or a scalar)."""
    try:
        out = np.asarray(exact(t), dtype=float)
    except Exception:  # noqa: BLE001 - a scalar-only callable; evaluated pointwise below
        out = None
    if out is not None:
        if out.shape == (n, t.size):
            return out
        if n == 1 and out.shape == (t.size,):
            return out.reshape(1, -1)
        if t.size == 1 and out.size == n:
            return out.reshape(n, 1)
    cols = []
    for s in t:
        v = np.atleast_1d(np.asarray(exact(float(s)), dtype=float)).ravel()
        if v.shape != (n,):
            raise ValueError(f"exact(t) must return {n} value(s) per time (shape (n, len(t)) for an "
                             f"array t, or (n,) for one time), got shape {v.shape}")
        cols.append(v)
    return np.stack(cols, axis=1)


def _distance(a: np.ndarray, b: np.ndarray, norm: str, component: int | None) -> float:
    diff = np.abs(a[:, -1] - b[:, -1]) if norm == "final" else np.max(np.abs(a - b), axis=1)
    return float(diff[component] if component is not None else np.max(diff))


def convergence(
    fun: Any,
    t_span: tuple[float, float] | None = None,
    y0: Any = None,
    alpha: Any = None,
    exact: np.ndarray | Callable[[np.ndarray], np.ndarray] | None = None,
    *,
    method: str = "pece",
    methods: Sequence[str] | None = None,
    n_steps: Sequence[int] = (64, 128, 256, 512, 1024),
    norm: str = "final",
    reference: str | Sequence[str] | None = None,
    reference_n_steps: int | None = None,
    reference_method: str | None = None,
    order: float | None = None,
    component: int | None = None,
    problem: str = "",
    solver: Callable[..., Any] | None = None,
    warmup: bool = True,
    **solver_options: Any,
) -> ConvergenceTable | ConvergenceStudy:
    """Solve ``D^alpha y = fun(t, y)`` with each step count in ``n_steps`` and tabulate the EOC.

    Parameters
    ----------
    fun : ``fun(t, y)``, or a problem (a dict or object with ``fun``, ``t_span``, ``y0``,
        ``alpha`` and optionally ``exact``, ``exact_final``, ``options``, ``jac``, ``name``;
        see :func:`as_study_problem`), in which case ``t_span`` ... ``exact`` are not given.
    exact : ``y(T)`` (shape ``(n,)``; only with ``norm="final"``) or a callable ``exact(t)``
        returning shape ``(n, len(t))`` (or ``(n,)`` for one time).
    method, methods : one method (returns a :class:`ConvergenceTable`) or several (returns a
        :class:`ConvergenceStudy`).
    norm : ``"final"`` (``|.|`` at ``T``) or ``"max"`` (maximum over the grid; for the
        reference-free modes, over the coarse grid ``t_0..t_N`` shared with the finer run).
        Both take the maximum over components, or the single component ``component``.
    reference : ``"exact"``, ``"successive"``, ``"richardson"``, ``"finest"`` or several of
        them (returns a :class:`ConvergenceStudy` computed from the same runs). Default:
        ``"exact"`` where an exact solution is given, else ``"successive"``. The module doc
        gives the formulas; the reference-free modes need ``n_steps`` growing by a constant
        integer factor.
    reference_n_steps, reference_method : the fine run of ``reference="finest"`` (default
        ``16 * max(n_steps)``, the studied method).
    order : the order ``p`` of ``reference="richardson"`` (default: estimated from the three
        finest runs).
    solver : defaults to :func:`fode.solve`; ``solver_options`` (and the problem's ``options``)
        are passed to it.
    warmup : run the smallest ``N`` once untimed before timing (default True).
    """
    if callable(fun) and not isinstance(fun, StudyProblem):
        prob = StudyProblem(fun=fun, t_span=t_span, y0=y0, alpha=alpha, name=problem)
        if exact is not None:
            if callable(exact):
                prob.exact = exact
            else:
                prob.exact_final = np.atleast_1d(np.asarray(exact, dtype=float))
                if prob.exact_final.ndim != 1 or not np.all(np.isfinite(prob.exact_final)):
                    raise ValueError(f"exact must be a finite array of shape (n,), got shape "
                                     f"{prob.exact_final.shape}")
    elif fun is None or isinstance(fun, (str, bytes, int, float)):
        raise ValueError("fun must be callable as fun(t, y), or a problem with fun, t_span, y0, alpha")
    else:
        if any(v is not None for v in (t_span, y0, alpha, exact)):
            raise ValueError("give either a problem (dict or object) or fun, t_span, y0, alpha, exact; not both")
        prob = as_study_problem(fun)
    if norm not in NORMS:
        raise ValueError(f"norm must be one of {NORMS}, got {norm!r}")
    method_list = [method] if methods is None else list(methods)
    if isinstance(methods, str) or not method_list:
        raise ValueError(f"methods must be a non-empty list of method names, got {methods!r}")
    for m in method_list:
        if not isinstance(m, str):
            raise ValueError(f"method must be a method name (str), got {m!r}")
    steps = _check_n_steps(n_steps)
    try:
        t0, t1 = (float(v) for v in prob.t_span)
    except (TypeError, ValueError):
        raise ValueError(f"t_span must be a pair (t0, T) of numbers, got {prob.t_span!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise ValueError(f"t_span must be finite with T > t0, got {prob.t_span!r}")
    has_exact = prob.exact is not None or prob.exact_final is not None
    if reference is None:
        refs = ["exact" if has_exact else "successive"]
    else:
        refs = [reference] if isinstance(reference, str) else list(reference)
        bad = [r for r in refs if r not in REFERENCES]
        if bad or not refs:
            raise ValueError(f"reference must be one of {REFERENCES} (or a list of them), got {reference!r}")
    if "exact" in refs:
        if not has_exact:
            raise ValueError("reference='exact' needs an exact solution (exact=...); without one use "
                             "reference='successive', 'richardson' or 'finest'")
        if norm == "max" and prob.exact is None:
            raise ValueError("exact must be a callable exact(t) -> (n, len(t)) for norm='max'")
    if any(r != "exact" for r in refs):
        ratio = _refinement_ratio(steps, next(r for r in refs if r != "exact"))
    if component is not None and (isinstance(component, bool) or not isinstance(component, (int, np.integer))):
        raise ValueError(f"component must be None or an integer index, got {component!r}")
    if order is not None and not (isinstance(order, (int, float)) and math.isfinite(order) and order > 0):
        raise ValueError(f"order must be a positive number (the Richardson exponent p), got {order!r}")
    n_ref = None
    if "finest" in refs:
        n_ref = 16 * int(steps[-1]) if reference_n_steps is None else reference_n_steps
        if isinstance(n_ref, bool) or int(n_ref) != n_ref or n_ref <= steps[-1]:
            raise ValueError(f"reference_n_steps must be an integer > max(n_steps) = {steps[-1]}, "
                             f"got {reference_n_steps!r}")
        n_ref = int(n_ref)
        if norm == "max" and any(n_ref % int(n) for n in steps):
            raise ValueError(f"reference_n_steps must be a multiple of every N for norm='max', got {n_ref}")
    if solver is None:
        from fode.solvers.solve import solve as solver
    elif not callable(solver):
        raise ValueError("solver must be callable with the signature of fode.solve")
    if not isinstance(warmup, bool):
        raise ValueError(f"warmup must be True or False, got {warmup!r}")

    def run(m: str, n: int) -> tuple[np.ndarray, float]:
        opts = dict(prob.options)
        if prob.jac is not None and m in _JAC_METHODS:
            opts["jac"] = prob.jac
        opts.update(solver_options)
        start = _clock()
        result = solver(prob.fun, (t0, t1), prob.y0, prob.alpha, n_steps=int(n), method=m, **opts)
        seconds = _clock() - start
        if getattr(result, "status", 0) != 0:
            raise RuntimeError(f"method {m!r} with n_steps={n} stopped: status {result.status}, "
                               f"{result.message}")
        y = np.asarray(result.y, dtype=float)
        t = np.asarray(result.t, dtype=float)
        if not math.isclose(t[-1], t1, rel_tol=1e-12, abs_tol=1e-12 * max(1.0, abs(t1))):
            raise RuntimeError(f"method {m!r} with n_steps={n} ended at t={t[-1]!r}, not T={t1!r}")
        if y.shape[1] != int(n) + 1:
            raise RuntimeError(f"method {m!r} with n_steps={n} returned {y.shape[1]} grid points, "
                               f"not {int(n) + 1}")
        if not np.all(np.isfinite(y)):
            raise RuntimeError(f"method {m!r} with n_steps={n} gave a non-finite solution")
        n_comp = y.shape[0]
        if component is not None and not (-n_comp <= component < n_comp):
            raise ValueError(f"component must be in [0, {n_comp}), got {component}")
        return y, seconds

    name = problem or prob.name
    tables: list[ConvergenceTable] = []
    exact_cache: dict[int, np.ndarray] = {}  # exact solution per grid (N; 0: T only)
    ref_runs: dict[tuple[str, int], tuple[np.ndarray, float]] = {}  # reference="finest" runs
    for m in method_list:
        if warmup:
            run(m, int(steps[0]))
        runs = [run(m, int(n)) for n in steps]
        ys = [y for y, _ in runs]
        times = np.array([s for _, s in runs])
        h = (t1 - t0) / steps
        common = dict(method=m, norm=norm, problem=name, component=component,
                      warmup_n=int(steps[0]) if warmup else None)
        for ref in refs:
            if ref == "exact":
                errors = []
                for n, y in zip(steps, ys):
                    n_comp = y.shape[0]
                    if norm == "final":
                        if prob.exact is None:
                            ex = prob.exact_final
                        else:
                            ex = exact_cache.setdefault(0, _exact_on(prob.exact, np.array([t1]), n_comp))[:, 0]
                        if ex.shape != (n_comp,):
                            raise ValueError(f"exact must have shape ({n_comp},), got {ex.shape}")
                        err = _distance(y, ex[:, None], "final", component)
                    else:
                        t = t0 + (t1 - t0) * np.arange(int(n) + 1) / int(n)
                        t[-1] = t1
                        ex = exact_cache.get(int(n))
                        if ex is None:
                            ex = exact_cache.setdefault(int(n), _exact_on(prob.exact, t, n_comp))
                        if ex.shape != y.shape:
                            raise ValueError(f"exact(t) must return shape {y.shape}, got {ex.shape}")
                        err = _distance(y, ex, "max", component)
                    if not math.isfinite(err):
                        raise RuntimeError(f"method {m!r} with n_steps={n} gave a non-finite error")
                    errors.append(err)
                tables.append(ConvergenceTable(n_steps=steps, h=h, errors=np.array(errors), times=times,
                                               reference="exact", **common))
            elif ref == "successive":
                d = [_distance(ys[i], ys[i + 1][:, ::ratio], norm, component) for i in range(len(ys) - 1)]
                tables.append(ConvergenceTable(
                    n_steps=steps[:-1], h=h[:-1], errors=np.array(d), times=times[:-1], reference="successive",
                    against=[f"N={int(n)}" for n in steps[1:]],
                    reference_note=f"the next run (N x {ratio})", **common))
            elif ref == "richardson":
                coarse, fine = ys[-2], ys[-1][:, ::ratio]
                if order is None:
                    d2 = _distance(ys[-3], coarse[:, ::ratio], norm, component)
                    d1 = _distance(coarse, fine, norm, component)
                    if d1 == 0 or d2 == 0:
                        raise RuntimeError(f"method {m!r}: the finest runs agree exactly; the Richardson "
                                           "order cannot be estimated (give order=)")
                    p = math.log(d2 / d1) / math.log(ratio)
                    how = (f"p = {p:.3f} estimated from N = {steps[-3]}, {steps[-2]}, {steps[-1]}")
                else:
                    p, how = float(order), f"p = {float(order):g} given"
                if p <= 0:
                    raise RuntimeError(f"method {m!r}: estimated Richardson order p = {p:.3g} <= 0; the "
                                       "runs are not in the asymptotic range (increase n_steps)")
                y_r = fine + (fine - coarse) / (ratio**p - 1.0)
                n_c = int(steps[-2])
                errs = [_distance(ys[i], y_r[:, :: n_c // int(steps[i])], norm, component)
                        for i in range(len(ys) - 1)]
                tables.append(ConvergenceTable(
                    n_steps=steps[:-1], h=h[:-1], errors=np.array(errs), times=times[:-1],
                    reference="richardson", against=["Richardson"] * (len(ys) - 1),
                    reference_note=(f"the Richardson extrapolation y_M + (y_M - y_(M/{ratio}))/({ratio}^p - 1) "
                                    f"of the two finest runs (M = {steps[-1]}, {how}), compared on the "
                                    f"grid of N = {steps[-2]} and coarser"), **common))
            else:  # finest
                rm = reference_method or m
                key = (rm, int(n_ref))
                if key not in ref_runs:
                    ref_runs[key] = run(rm, n_ref)
                y_ref, ref_seconds = ref_runs[key]
                errs = [_distance(y, y_ref[:, :: n_ref // int(n)] if norm == "max" else y_ref, norm, component)
                        for n, y in zip(steps, ys)]
                tables.append(ConvergenceTable(
                    n_steps=steps, h=h, errors=np.array(errs), times=times, reference="finest",
                    against=[f"N={n_ref}"] * len(steps),
                    reference_note=(f"a reference run of method `{rm}` with N = {n_ref} "
                                    f"({ref_seconds:.3g} s; its own error biases the finest rows)"),
                    **common))
    if methods is None and len(refs) == 1:
        return tables[0]
    return ConvergenceStudy(tables=tables, problem=name)
