r"""Convergence studies: the empirical order of convergence (EOC) of a method on a problem.

The EOC between two runs with steps :math:`h_1 > h_2` and errors :math:`e_1, e_2` is

.. math::

    p = \frac{\log(e_1/e_2)}{\log(h_1/h_2)}

(:math:`\log_2(e_N / e_{2N})` when the step count doubles).

What "error" means is the study's *reference*:

* ``"exact"``: :math:`|y_N - y|` against a given exact solution.
* ``"successive"`` (no reference solution): :math:`d_N = |y_N - y_{rN}|` between successive
  runs whose step counts grow by a constant factor :math:`r`. If
  :math:`y_N - y = C h^p + o(h^p)` then :math:`d_N = |C| h^p (1 - r^{-p}) + \dots`, so
  :math:`\log(d_N / d_{rN}) / \log r \to p`: the same EOC formula applied to the
  differences. The max norm compares the runs on the coarse grid :math:`t_0, \dots, t_N`.
* ``"richardson"``: error against :math:`y_R = y_M + (y_M - y_{M/r}) / (r^p - 1)` built from
  the two finest runs, :math:`p` the EOC of the three finest runs' differences (or
  ``order=``). Its last EOC equals the successive one by construction; its errors are
  estimates of the true error.
* ``"finest"``: error against one much finer run (``reference_n_steps``, default 16 times the
  finest ``N``; optionally another ``reference_method``). Its own error biases the finest rows.

Wall times exclude one untimed warm-up run at the smallest ``N`` (imports, caches,
first-call costs), unless ``warmup=False``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from fode.outputs import atomic_write

__all__ = [
    "ConvergenceTable",
    "ConvergenceStudy",
    "StudyProblem",
    "as_study_problem",
    "convergence",
    "empirical_order",
    "NORMS",
    "REFERENCES",
]

NORMS = ("final", "max")
REFERENCES = ("exact", "successive", "richardson", "finest")
_NORM_TEXT = {
    "final": "absolute error at the final time T",
    "max": "maximum absolute error over the grid",
}
#: the clock of the timed runs (a module attribute so that tests can substitute a fake one)
_clock = time.perf_counter

_QUANTITY_HEADER = {
    "exact": "error",
    "successive": "difference",
    "richardson": "error (est.)",
    "finest": "error",
}


def empirical_order(h: npt.ArrayLike, errors: npt.ArrayLike) -> np.ndarray:
    r"""EOC between consecutive runs: :math:`\log(e_i / e_{i+1}) / \log(h_i / h_{i+1})`.

    Parameters
    ----------
    h : sequence of float
        Positive, finite, distinct step sizes (at least 2).
    errors : sequence of float
        Finite, non-negative errors, one per step size.

    Returns
    -------
    numpy.ndarray
        One entry fewer than ``errors``. An entry is NaN only where one of the two errors is
        exactly zero (no order can be measured); :class:`ConvergenceTable` prints it as ``-``.

    Raises
    ------
    ValueError
        If ``h`` and ``errors`` are not 1-d of equal length, ``h`` has fewer than 2 entries or
        entries that are not positive, finite and distinct, or an error is negative or not
        finite.

    Examples
    --------
    Errors :math:`e = h^2` give order 2; a zero error gives NaN:

    >>> from fode.studies.convergence import empirical_order
    >>> print(empirical_order([0.1, 0.05, 0.025], [1e-2, 2.5e-3, 6.25e-4]))
    [2. 2.]
    >>> print(empirical_order([0.2, 0.1], [1e-3, 0.0]))
    [nan]
    >>> empirical_order([0.1, 0.1], [1e-2, 1e-3])
    Traceback (most recent call last):
        ...
    ValueError: h must hold distinct steps
    """
    hs = np.asarray(h, dtype=float)
    e = np.asarray(errors, dtype=float)
    if hs.ndim != 1 or e.shape != hs.shape:
        raise ValueError(f"h and errors must be 1-d of equal length, got shapes {hs.shape} and {e.shape}")
    if hs.size < 2:
        raise ValueError(f"h must hold at least 2 steps to measure an order, got {hs.size}")
    if not (np.all(np.isfinite(hs)) and np.all(hs > 0)):
        raise ValueError("h must hold positive finite steps")
    if np.any(np.diff(hs) == 0):
        raise ValueError("h must hold distinct steps")
    if not (np.all(np.isfinite(e)) and np.all(e >= 0)):
        raise ValueError("errors must be finite and non-negative")
    with np.errstate(divide="ignore", invalid="ignore"):
        eoc = np.log(e[:-1] / e[1:]) / np.log(hs[:-1] / hs[1:])
    eoc[(e[:-1] == 0) | (e[1:] == 0)] = np.nan
    return eoc


@dataclass
class ConvergenceTable:
    """Errors, EOC and wall times of one method over a sequence of step counts.

    Parameters
    ----------
    method : str
        Method name.
    norm : str
        One of :data:`NORMS`: ``"final"`` (error at ``T``) or ``"max"`` (over the grid).
    n_steps, h, errors, times : array_like
        Step counts, step sizes, errors and wall times (seconds) per run.
    problem : str, optional
        Problem name (used in captions).
    reference : str, optional
        One of :data:`REFERENCES` (default ``"exact"``).
    against : list of str, optional
        What each row was compared with (``"exact"``, ``"N=128"``, ...).
    reference_note : str, optional
        The reference in words.
    component : int, optional
        The single component measured (``None``: max over components).
    warmup_n : int, optional
        Step count of the untimed warm-up run (``None``: the first row's time includes warm-up).

    Attributes
    ----------
    eoc : numpy.ndarray
        ``eoc[i]`` is the order measured between rows ``i`` and ``i + 1`` (one entry fewer than
        the rows; see :func:`empirical_order`).

    Raises
    ------
    ValueError
        If ``reference`` is not in :data:`REFERENCES`, or as :func:`empirical_order`.

    Examples
    --------
    >>> from fode.studies.convergence import ConvergenceTable
    >>> t = ConvergenceTable(method="demo", norm="final", n_steps=[10, 20, 40], h=[0.1, 0.05, 0.025],
    ...                      errors=[4e-3, 1e-3, 2.5e-4], times=[0.0, 0.0, 0.0])
    >>> print(t.eoc, t.final_order)
    [2. 2.] 2.0
    >>> print(t.to_markdown().splitlines()[-1])
    | 40 | 2.500e-02 | 2.500e-04 | 2.000 | 0 |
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
        """What the error column measures, including the reference, in words.

        Examples
        --------
        >>> from fode.studies.convergence import ConvergenceTable
        >>> t = ConvergenceTable(method="demo", norm="max", n_steps=[10, 20], h=[0.1, 0.05],
        ...                      errors=[4e-3, 1e-3], times=[0.0, 0.0])
        >>> t.norm_description
        'maximum absolute error over the grid against the exact solution (max over components)'
        """
        comp = "max over components" if self.component is None else f"component {self.component}"
        if self.reference == "exact":
            return f"{_NORM_TEXT[self.norm]} against the exact solution ({comp})"
        if self.reference == "successive":
            where = (
                "at the final time T" if self.norm == "final" else "maximised over the coarse grid t_0..t_N"
            )
            return (
                f"difference |y_N - y_rN| between successive refinements {where}, "
                f"no reference solution ({comp})"
            )
        where = "at the final time T" if self.norm == "final" else "maximised over the coarse grid t_0..t_N"
        return f"absolute error {where} against {self.reference_note} ({comp})"

    @property
    def final_order(self) -> float:
        """The EOC between the two finest runs (NaN only if one of their errors is zero).

        Examples
        --------
        >>> from fode.studies.convergence import ConvergenceTable
        >>> t = ConvergenceTable(method="demo", norm="final", n_steps=[10, 20], h=[0.1, 0.05],
        ...                      errors=[8e-3, 1e-3], times=[0.0, 0.0])
        >>> print(f"{t.final_order:.6f}")
        3.000000
        """
        return float(self.eoc[-1])

    @property
    def timing_note(self) -> str:
        """What the ``seconds`` column means (with or without the untimed warm-up run).

        Examples
        --------
        >>> from fode.studies.convergence import ConvergenceTable
        >>> t = ConvergenceTable(method="demo", norm="final", n_steps=[10, 20], h=[0.1, 0.05],
        ...                      errors=[8e-3, 1e-3], times=[0.0, 0.0])
        >>> t.timing_note
        'seconds: wall time of each run; the first row includes one-time warm-up'
        """
        if self.warmup_n is None:
            return "seconds: wall time of each run; the first row includes one-time warm-up"
        return (
            f"seconds: wall time of each run, excluding one untimed warm-up run at N = "
            f"{self.warmup_n} (imports, caches)"
        )

    def to_rows(self) -> list[dict[str, Any]]:
        """One dict per run; ``eoc`` is ``None`` for the first run (no coarser run to compare).

        Returns
        -------
        list of dict
            Keys ``problem``, ``method``, ``reference``, ``norm``, ``N``, ``against``, ``h``,
            ``error``, ``eoc``, ``seconds``.

        Examples
        --------
        >>> from fode.studies.convergence import ConvergenceTable
        >>> t = ConvergenceTable(method="demo", norm="final", n_steps=[10, 20], h=[0.1, 0.05],
        ...                      errors=[4e-3, 1e-3], times=[0.0, 0.0])
        >>> [(r["N"], r["eoc"]) for r in t.to_rows()]
        [(10, None), (20, 2.0)]
        """
        rows = []
        assert self.against is not None  # filled in by __post_init__
        for i in range(len(self.n_steps)):
            eoc = None if i == 0 or math.isnan(self.eoc[i - 1]) else float(self.eoc[i - 1])
            rows.append(
                {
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
                }
            )
        return rows

    def to_markdown(self) -> str:
        r"""A Markdown table; the caption names the method, the reference and the norm.

        Returns
        -------
        str

        Examples
        --------
        >>> from fode.studies.convergence import ConvergenceTable
        >>> t = ConvergenceTable(method="demo", norm="final", n_steps=[10, 20], h=[0.1, 0.05],
        ...                      errors=[4e-3, 1e-3], times=[0.5, 1.0])
        >>> print("\n".join(t.to_markdown().splitlines()[2:]))
        | N | h | error | EOC | seconds |
        |---:|---:|---:|---:|---:|
        | 10 | 1.000e-01 | 4.000e-03 | - | 0.5 |
        | 20 | 5.000e-02 | 1.000e-03 | 2.000 | 1 |
        """
        title = f"{self.problem}, " if self.problem else ""
        exact = self.reference == "exact"
        head = (
            "| N | h | error | EOC | seconds |"
            if exact
            else f"| N | against | h | {_QUANTITY_HEADER[self.reference]} | EOC | seconds |"
        )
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
    """Several :class:`ConvergenceTable` objects of one problem (methods x references), same runs.

    Returned by :func:`convergence` for several methods or references; iterable over its
    tables.

    Parameters
    ----------
    tables : list of ConvergenceTable
    problem : str, optional
        Problem name.

    Examples
    --------
    >>> from fode.studies.convergence import ConvergenceStudy, ConvergenceTable
    >>> a = ConvergenceTable(method="m1", norm="final", n_steps=[10, 20], h=[0.1, 0.05],
    ...                      errors=[4e-3, 1e-3], times=[0.0, 0.0])
    >>> b = ConvergenceTable(method="m2", norm="final", n_steps=[10, 20], h=[0.1, 0.05],
    ...                      errors=[2e-3, 1e-3], times=[0.0, 0.0])
    >>> study = ConvergenceStudy([a, b], problem="demo")
    >>> print(len(study), study.table("m2").final_order)
    2 1.0
    """

    tables: list[ConvergenceTable]
    problem: str = ""

    def __iter__(self) -> Iterator[ConvergenceTable]:
        return iter(self.tables)

    def __len__(self) -> int:
        return len(self.tables)

    def table(self, method: str, reference: str | None = None) -> ConvergenceTable:
        """The table of ``method`` (and ``reference``, needed when the study has several).

        Parameters
        ----------
        method : str
        reference : str, optional

        Returns
        -------
        ConvergenceTable

        Raises
        ------
        KeyError
            If not exactly one table matches.

        Examples
        --------
        >>> from fode.studies.convergence import ConvergenceStudy, ConvergenceTable
        >>> a = ConvergenceTable(method="m1", norm="final", n_steps=[10, 20], h=[0.1, 0.05],
        ...                      errors=[4e-3, 1e-3], times=[0.0, 0.0])
        >>> ConvergenceStudy([a]).table("m3")
        Traceback (most recent call last):
            ...
        KeyError: "0 tables for method='m3', reference=None"
        """
        hits = [t for t in self.tables if t.method == method and reference in (None, t.reference)]
        if len(hits) != 1:
            raise KeyError(f"{len(hits)} tables for method={method!r}, reference={reference!r}")
        return hits[0]

    def to_rows(self) -> list[dict[str, Any]]:
        """Every row of every table (see :meth:`ConvergenceTable.to_rows`).

        Returns
        -------
        list of dict
        """
        return [row for t in self.tables for row in t.to_rows()]

    def summary_markdown(self) -> str:
        """One line per table: method, reference, norm, N range, EOC of the two finest rows.

        Returns
        -------
        str

        Examples
        --------
        >>> from fode.studies.convergence import ConvergenceStudy, ConvergenceTable
        >>> a = ConvergenceTable(method="m1", norm="final", n_steps=[10, 20], h=[0.1, 0.05],
        ...                      errors=[4e-3, 1e-3], times=[0.0, 0.0])
        >>> print(ConvergenceStudy([a]).summary_markdown().splitlines()[-1])
        | m1 | exact | error vs exact at T | 10..20 | 2.000 |
        """
        lines = ["| method | reference | measured | N | finest EOC |", "|---|---|---|---|---:|"]
        for t in self.tables:
            eoc = "-" if math.isnan(t.final_order) else f"{t.final_order:.3f}"
            quantity = {
                "exact": "error vs exact",
                "successive": "difference y_N - y_rN",
                "richardson": "error vs Richardson",
                "finest": "error vs finer run",
            }[t.reference]
            norm = "at T" if t.norm == "final" else "max on coarse grid"
            lines.append(
                f"| {t.method} | {t.reference} | {quantity} {norm} | "
                f"{t.n_steps[0]}..{t.n_steps[-1]} | {eoc} |"
            )
        return "\n".join(lines)

    def to_markdown(self) -> str:
        """Every table as Markdown (see :meth:`ConvergenceTable.to_markdown`), separated by blank lines.

        Returns
        -------
        str
        """
        return "\n\n".join(t.to_markdown() for t in self.tables)

    def write_csv(self, path: str | Path) -> Path:
        """Every row of every table as CSV (header: the keys of :meth:`ConvergenceTable.to_rows`).

        Parameters
        ----------
        path : str or pathlib.Path
            File to write (overwritten).

        Returns
        -------
        pathlib.Path
            ``path``.

        Examples
        --------
        >>> import os, tempfile
        >>> from fode.studies.convergence import ConvergenceStudy, ConvergenceTable
        >>> a = ConvergenceTable(method="m1", norm="final", n_steps=[10, 20], h=[0.1, 0.05],
        ...                      errors=[4e-3, 1e-3], times=[0.0, 0.0])
        >>> with tempfile.TemporaryDirectory() as d:
        ...     p = ConvergenceStudy([a]).write_csv(os.path.join(d, "eoc.csv"))
        ...     print(p.read_text().splitlines()[0])
        problem,method,reference,norm,N,against,h,error,eoc,seconds
        """
        import csv

        path = Path(path)
        rows = self.to_rows()
        keys = (
            list(rows[0])
            if rows
            else ["problem", "method", "reference", "norm", "N", "against", "h", "error", "eoc", "seconds"]
        )
        with atomic_write(path, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=keys)
            writer.writeheader()
            for row in rows:
                writer.writerow({k: ("" if v is None else v) for k, v in row.items()})
        return path


@dataclass
class StudyProblem:
    r"""A Caputo problem :math:`D^\alpha y = f(t, y)` as a convergence study needs it.

    Parameters
    ----------
    fun : callable
        ``fun(t, y)``.
    t_span : tuple of float
        ``(t0, T)``.
    y0, alpha
        Initial values and order(s) in the convention of :func:`fode.solve`.
    exact : callable, optional
        ``exact(t)`` returns ``y`` at the times ``t``: shape ``(n, len(t))`` for an array, or
        ``(n,)`` / a scalar for one time.
    exact_final : numpy.ndarray, optional
        :math:`y(T)`.
    options : dict, optional
        Solver options for every method.
    jac : callable, optional
        Passed only to the methods that use a Jacobian (``pi-trap``, ``flmm-trap``,
        ``flmm-bdf2``).
    name : str, optional

    Examples
    --------
    >>> from fode.studies.convergence import StudyProblem
    >>> p = StudyProblem(fun=lambda t, y: -y, t_span=(0.0, 1.0), y0=[1.0], alpha=0.5, name="relax")
    >>> print(p.name, p.exact is None, p.options)
    relax True {}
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
    """A :class:`StudyProblem` from a mapping or an object with the problem's attributes.

    Parameters
    ----------
    obj : mapping or object
        With ``fun``, ``t_span``, ``y0``, ``alpha`` and optionally ``exact``, ``exact_final``,
        ``options``, ``jac``, ``name`` (a mapping may also have ``description``). On an object
        a non-callable ``exact`` is taken as ``exact_final``. A :class:`StudyProblem` is
        returned as it is.
    where : str, optional
        How the error messages name the problem (default ``"the problem"``).

    Returns
    -------
    StudyProblem

    Raises
    ------
    ValueError
        Naming ``where`` and the missing, unknown or malformed entry: unknown keys of a
        mapping, a missing required entry, a non-callable ``fun`` or ``jac``, a ``t_span`` that
        is not a finite pair with ``T > t0``, a non-callable ``exact`` in a mapping, or
        ``options`` that is not a mapping.

    Examples
    --------
    >>> from fode.studies.convergence import as_study_problem
    >>> p = as_study_problem({"fun": lambda t, y: -y, "t_span": (0, 2), "y0": [1.0], "alpha": 0.5})
    >>> print(p.t_span)
    (0.0, 2.0)
    >>> as_study_problem({"fun": lambda t, y: -y, "t_span": (0, 2)}, where="problem 'p'")
    Traceback (most recent call last):
        ...
    ValueError: problem 'p' (dict) lacks 'y0', 'alpha': a problem needs fun, t_span, y0, alpha (optional: exact, options, jac, name)
    """
    if isinstance(obj, StudyProblem):
        return obj
    if isinstance(obj, Mapping):
        unknown = sorted(str(k) for k in obj if k not in _PROBLEM_KEYS + _OPTIONAL_KEYS)
        if unknown:
            raise ValueError(
                f"{where} has unknown key(s) {', '.join(map(repr, unknown))}; allowed: "
                f"{', '.join(_PROBLEM_KEYS)} (required), {', '.join(_OPTIONAL_KEYS)}"
            )
        missing = [k for k in _PROBLEM_KEYS if k not in obj]
        get: Callable[..., Any] = obj.get
    else:
        missing = [k for k in _PROBLEM_KEYS if not hasattr(obj, k)]
        get = lambda k, default=None: getattr(obj, k, default)  # noqa: E731
    if missing:
        kind = "dict" if isinstance(obj, Mapping) else type(obj).__name__
        raise ValueError(
            f"{where} ({kind}) lacks {', '.join(map(repr, missing))}: a problem needs "
            f"fun, t_span, y0, alpha (optional: exact, options, jac, name)"
        )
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
            raise ValueError(
                f"{where}: 'exact' must be a callable exact(t) returning y at t "
                f"(or leave it out), got {type(exact).__name__}"
            )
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
    return StudyProblem(
        fun=fun,
        t_span=(t0, t1),
        y0=get("y0"),
        alpha=get("alpha"),
        exact=exact,
        exact_final=exact_final,
        options=dict(options),
        jac=jac,
        name=str(name),
    )


def _check_n_steps(n_steps: Sequence[int]) -> np.ndarray:
    try:
        values = [int(n) for n in n_steps]
    except (TypeError, ValueError):
        raise ValueError(f"n_steps must be a sequence of integers >= 1, got {n_steps!r}") from None
    if any(v != n for v, n in zip(values, n_steps, strict=False)) or any(v < 1 for v in values):
        raise ValueError(f"n_steps must be a sequence of integers >= 1, got {n_steps!r}")
    if len(values) < 2:
        raise ValueError(f"n_steps must hold at least 2 step counts, got {len(values)}")
    if any(b <= a for a, b in zip(values, values[1:], strict=False)):
        raise ValueError(f"n_steps must be strictly increasing, got {values}")
    return np.asarray(values, dtype=int)


def _refinement_ratio(steps: np.ndarray, reference: str) -> int:
    """The constant integer factor between successive step counts (needed without an exact y)."""
    if len(steps) < 3:
        raise ValueError(
            f"n_steps must hold at least 3 step counts for reference={reference!r} "
            f"(two differences give one EOC), got {list(map(int, steps))}"
        )
    ratios = {int(b) // int(a) if b % a == 0 else None for a, b in zip(steps, steps[1:], strict=False)}
    if len(ratios) != 1 or None in ratios:
        raise ValueError(
            f"n_steps must grow by one constant integer factor for reference={reference!r} "
            f"(e.g. 64, 128, 256), got {list(map(int, steps))}"
        )
    ratio = ratios.pop()
    assert ratio is not None  # (excluded just above)
    return ratio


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
            raise ValueError(
                f"exact(t) must return {n} value(s) per time (shape (n, len(t)) for an "
                f"array t, or (n,) for one time), got shape {v.shape}"
            )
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
    r"""Solve :math:`D^\alpha y = f(t, y)` with each step count in ``n_steps`` and tabulate the EOC.

    Parameters
    ----------
    fun : callable or problem
        ``fun(t, y)``, or a problem (a dict or object with ``fun``, ``t_span``, ``y0``,
        ``alpha`` and optionally ``exact``, ``exact_final``, ``options``, ``jac``, ``name``;
        see :func:`as_study_problem`), in which case ``t_span`` ... ``exact`` are not given.
    t_span : tuple of float
        ``(t0, T)`` with ``T > t0``, finite.
    y0, alpha
        Initial values and order(s), as for :func:`fode.solve`.
    exact : array_like or callable, optional
        :math:`y(T)` (shape ``(n,)``; only with ``norm="final"``) or a callable ``exact(t)``
        returning shape ``(n, len(t))`` (or ``(n,)`` for one time).
    method, methods : str or list of str, optional
        One method (returns a :class:`ConvergenceTable`; default ``"pece"``) or several
        (returns a :class:`ConvergenceStudy`).
    n_steps : sequence of int, optional
        At least 2 strictly increasing step counts ``>= 1`` (default 64 ... 1024).
    norm : str, optional
        ``"final"`` (``|.|`` at ``T``) or ``"max"`` (maximum over the grid; for the
        reference-free modes, over the coarse grid :math:`t_0, \dots, t_N` shared with the
        finer run). Both take the maximum over components, or the single component
        ``component``.
    reference : str or list of str, optional
        ``"exact"``, ``"successive"``, ``"richardson"``, ``"finest"`` or several of them
        (returns a :class:`ConvergenceStudy` computed from the same runs). Default:
        ``"exact"`` where an exact solution is given, else ``"successive"``. The module doc
        gives the formulas; the reference-free modes need ``n_steps`` growing by a constant
        integer factor.
    reference_n_steps, reference_method : int, str, optional
        The fine run of ``reference="finest"`` (default ``16 * max(n_steps)``, the studied
        method).
    order : float, optional
        The order ``p`` of ``reference="richardson"`` (default: estimated from the three finest
        runs).
    component : int, optional
        Measure only this component (default: max over components).
    problem : str, optional
        Name shown in the tables (default: the problem's ``name``).
    solver : callable, optional
        Defaults to :func:`fode.solve`; ``solver_options`` (and the problem's ``options``) are
        passed to it.
    warmup : bool, optional
        Run the smallest ``N`` once untimed before timing (default True).
    **solver_options
        Passed to ``solver``.

    Returns
    -------
    ConvergenceTable or ConvergenceStudy
        A table for one method and one reference; otherwise a study with one table per
        (method, reference).

    Raises
    ------
    ValueError
        If an argument is malformed (each message names it): ``fun`` not callable or a
        problem given together with ``t_span`` ... ``exact``; ``norm``, ``reference`` or a
        method name not allowed; ``n_steps`` not strictly increasing integers ``>= 1`` (or,
        for the reference-free modes, not growing by one integer factor); ``reference="exact"``
        without an exact solution, or ``norm="max"`` with only :math:`y(T)`; ``component``,
        ``order``, ``reference_n_steps``, ``solver`` or ``warmup`` invalid; ``exact`` of the
        wrong shape.
    RuntimeError
        If a run stops with a non-zero status, ends off ``T``, returns the wrong number of
        grid points or non-finite values, or (``"richardson"``) the order cannot be estimated.

    Examples
    --------
    :math:`D^{1/2} y = -y`, :math:`y(0) = 1`, exact :math:`y(1) = E_{1/2}(-1) =
    \operatorname{erfcx}(1)`; the product trapezoid PECE reaches its theoretical order
    :math:`1 + \alpha = 1.5` (the solution is not smooth at 0), the rectangle rule order 1:

    >>> import numpy as np
    >>> import scipy.special
    >>> from fode.studies.convergence import convergence
    >>> tab = convergence(lambda t, y: -y, (0.0, 1.0), [1.0], 0.5, exact=[scipy.special.erfcx(1.0)],
    ...                   method="pece", n_steps=(64, 128, 256, 512))
    >>> print(tab.n_steps, np.round(tab.eoc, 1))
    [ 64 128 256 512] [1.6 1.5 1.5]

    Without an exact solution, from the differences of successive runs (the finest EOC still
    approaching 1 and 1.5):

    >>> study = convergence(lambda t, y: -y, (0.0, 1.0), [1.0], 0.5, methods=["pi-rect", "pece"],
    ...                     n_steps=(64, 128, 256, 512))
    >>> for t in study:
    ...     print(t.method, t.reference, f"{t.final_order:.2f}")
    pi-rect successive 1.02
    pece successive 1.56

    >>> convergence(lambda t, y: -y, (0.0, 1.0), [1.0], 0.5, norm="l2")
    Traceback (most recent call last):
        ...
    ValueError: norm must be one of ('final', 'max'), got 'l2'
    """
    if callable(fun) and not isinstance(fun, StudyProblem):
        # a missing t_span (None) is rejected below, with the check of a malformed pair
        prob = StudyProblem(fun=fun, t_span=t_span, y0=y0, alpha=alpha, name=problem)  # type: ignore[arg-type]
        if exact is not None:
            if callable(exact):
                prob.exact = exact
            else:
                prob.exact_final = np.atleast_1d(np.asarray(exact, dtype=float))
                if prob.exact_final.ndim != 1 or not np.all(np.isfinite(prob.exact_final)):
                    raise ValueError(
                        f"exact must be a finite array of shape (n,), got shape {prob.exact_final.shape}"
                    )
    elif fun is None or isinstance(fun, (str, bytes, int, float)):
        raise ValueError("fun must be callable as fun(t, y), or a problem with fun, t_span, y0, alpha")
    else:
        if any(v is not None for v in (t_span, y0, alpha, exact)):
            raise ValueError(
                "give either a problem (dict or object) or fun, t_span, y0, alpha, exact; not both"
            )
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
            raise ValueError(
                "reference='exact' needs an exact solution (exact=...); without one use "
                "reference='successive', 'richardson' or 'finest'"
            )
        if norm == "max" and prob.exact is None:
            raise ValueError("exact must be a callable exact(t) -> (n, len(t)) for norm='max'")
    if any(r != "exact" for r in refs):
        ratio = _refinement_ratio(steps, next(r for r in refs if r != "exact"))
    if component is not None and (
        isinstance(component, bool) or not isinstance(component, (int, np.integer))
    ):
        raise ValueError(f"component must be None or an integer index, got {component!r}")
    if order is not None and not (isinstance(order, (int, float)) and math.isfinite(order) and order > 0):
        raise ValueError(f"order must be a positive number (the Richardson exponent p), got {order!r}")
    n_ref = None
    if "finest" in refs:
        n_ref = 16 * int(steps[-1]) if reference_n_steps is None else reference_n_steps
        if isinstance(n_ref, bool) or int(n_ref) != n_ref or n_ref <= steps[-1]:
            raise ValueError(
                f"reference_n_steps must be an integer > max(n_steps) = {steps[-1]}, "
                f"got {reference_n_steps!r}"
            )
        n_ref = int(n_ref)
        if norm == "max" and any(n_ref % int(n) for n in steps):
            raise ValueError(f"reference_n_steps must be a multiple of every N for norm='max', got {n_ref}")
    run_solver: Callable[..., Any]
    if solver is None:
        from fode.solvers.solve import solve as run_solver
    elif not callable(solver):
        raise ValueError("solver must be callable with the signature of fode.solve")
    else:
        run_solver = solver
    if not isinstance(warmup, bool):
        raise ValueError(f"warmup must be True or False, got {warmup!r}")

    def run(m: str, n: int) -> tuple[np.ndarray, float]:
        opts = dict(prob.options)
        if prob.jac is not None and m in _JAC_METHODS:
            opts["jac"] = prob.jac
        opts.update(solver_options)
        start = _clock()
        result = run_solver(prob.fun, (t0, t1), prob.y0, prob.alpha, n_steps=int(n), method=m, **opts)
        seconds = _clock() - start
        if getattr(result, "status", 0) != 0:
            raise RuntimeError(
                f"method {m!r} with n_steps={n} stopped: status {result.status}, {result.message}"
            )
        y = np.asarray(result.y, dtype=float)
        t = np.asarray(result.t, dtype=float)
        if not math.isclose(t[-1], t1, rel_tol=1e-12, abs_tol=1e-12 * max(1.0, abs(t1))):
            raise RuntimeError(f"method {m!r} with n_steps={n} ended at t={t[-1]!r}, not T={t1!r}")
        if y.shape[1] != int(n) + 1:
            raise RuntimeError(
                f"method {m!r} with n_steps={n} returned {y.shape[1]} grid points, not {int(n) + 1}"
            )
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
        common: dict[str, Any] = dict(
            method=m, norm=norm, problem=name, component=component, warmup_n=int(steps[0]) if warmup else None
        )
        for ref in refs:
            if ref == "exact":
                errors = []
                for n, y in zip(steps, ys, strict=False):
                    n_comp = y.shape[0]
                    ex: np.ndarray | None
                    if norm == "final":
                        if prob.exact is None:
                            ex = prob.exact_final
                            assert ex is not None  # has_exact: exact or exact_final is given
                        else:
                            ex = exact_cache.setdefault(0, _exact_on(prob.exact, np.array([t1]), n_comp))[
                                :, 0
                            ]
                        if ex.shape != (n_comp,):
                            raise ValueError(f"exact must have shape ({n_comp},), got {ex.shape}")
                        err = _distance(y, ex[:, None], "final", component)
                    else:
                        t = t0 + (t1 - t0) * np.arange(int(n) + 1) / int(n)
                        t[-1] = t1
                        ex = exact_cache.get(int(n))
                        if ex is None:
                            assert prob.exact is not None  # norm="max" needs a callable exact (checked above)
                            ex = exact_cache.setdefault(int(n), _exact_on(prob.exact, t, n_comp))
                        if ex.shape != y.shape:
                            raise ValueError(f"exact(t) must return shape {y.shape}, got {ex.shape}")
                        err = _distance(y, ex, "max", component)
                    if not math.isfinite(err):
                        raise RuntimeError(f"method {m!r} with n_steps={n} gave a non-finite error")
                    errors.append(err)
                tables.append(
                    ConvergenceTable(
                        n_steps=steps, h=h, errors=np.array(errors), times=times, reference="exact", **common
                    )
                )
            elif ref == "successive":
                d = [_distance(ys[i], ys[i + 1][:, ::ratio], norm, component) for i in range(len(ys) - 1)]
                tables.append(
                    ConvergenceTable(
                        n_steps=steps[:-1],
                        h=h[:-1],
                        errors=np.array(d),
                        times=times[:-1],
                        reference="successive",
                        against=[f"N={int(n)}" for n in steps[1:]],
                        reference_note=f"the next run (N x {ratio})",
                        **common,
                    )
                )
            elif ref == "richardson":
                coarse, fine = ys[-2], ys[-1][:, ::ratio]
                if order is None:
                    d2 = _distance(ys[-3], coarse[:, ::ratio], norm, component)
                    d1 = _distance(coarse, fine, norm, component)
                    if d1 == 0 or d2 == 0:
                        raise RuntimeError(
                            f"method {m!r}: the finest runs agree exactly; the Richardson "
                            "order cannot be estimated (give order=)"
                        )
                    p = math.log(d2 / d1) / math.log(ratio)
                    how = f"p = {p:.3f} estimated from N = {steps[-3]}, {steps[-2]}, {steps[-1]}"
                else:
                    p, how = float(order), f"p = {float(order):g} given"
                if p <= 0:
                    raise RuntimeError(
                        f"method {m!r}: estimated Richardson order p = {p:.3g} <= 0; the "
                        "runs are not in the asymptotic range (increase n_steps)"
                    )
                y_r = fine + (fine - coarse) / (ratio**p - 1.0)
                n_c = int(steps[-2])
                errs = [
                    _distance(ys[i], y_r[:, :: n_c // int(steps[i])], norm, component)
                    for i in range(len(ys) - 1)
                ]
                tables.append(
                    ConvergenceTable(
                        n_steps=steps[:-1],
                        h=h[:-1],
                        errors=np.array(errs),
                        times=times[:-1],
                        reference="richardson",
                        against=["Richardson"] * (len(ys) - 1),
                        reference_note=(
                            f"the Richardson extrapolation y_M + (y_M - y_(M/{ratio}))/({ratio}^p - 1) "
                            f"of the two finest runs (M = {steps[-1]}, {how}), compared on the "
                            f"grid of N = {steps[-2]} and coarser"
                        ),
                        **common,
                    )
                )
            else:  # finest
                rm = reference_method or m
                assert n_ref is not None  # set above whenever "finest" is in refs
                key = (rm, int(n_ref))
                if key not in ref_runs:
                    ref_runs[key] = run(rm, n_ref)
                y_ref, ref_seconds = ref_runs[key]
                errs = [
                    _distance(y, y_ref[:, :: n_ref // int(n)] if norm == "max" else y_ref, norm, component)
                    for n, y in zip(steps, ys, strict=False)
                ]
                tables.append(
                    ConvergenceTable(
                        n_steps=steps,
                        h=h,
                        errors=np.array(errs),
                        times=times,
                        reference="finest",
                        against=[f"N={n_ref}"] * len(steps),
                        reference_note=(
                            f"a reference run of method `{rm}` with N = {n_ref} "
                            f"({ref_seconds:.3g} s; its own error biases the finest rows)"
                        ),
                        **common,
                    )
                )
    if methods is None and len(refs) == 1:
        return tables[0]
    return ConvergenceStudy(tables=tables, problem=name)
