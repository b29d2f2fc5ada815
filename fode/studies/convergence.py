"""Convergence studies: error against an exact solution over a sequence of step counts.

The empirical order of convergence (EOC) between two runs with steps ``h1 > h2`` and errors
``e1, e2`` is ``log(e1/e2) / log(h1/h2)`` (``log2(e_N / e_2N)`` when the step count doubles).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["ConvergenceTable", "convergence", "empirical_order"]

NORMS = ("final", "max")
_NORM_TEXT = {
    "final": "absolute error at the final time T",
    "max": "maximum absolute error over the grid",
}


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
    rows); ``times[i]`` is the wall time of run ``i`` in seconds.
    """

    method: str
    norm: str
    n_steps: np.ndarray
    h: np.ndarray
    errors: np.ndarray
    times: np.ndarray
    eoc: np.ndarray = field(init=False)
    problem: str = ""

    def __post_init__(self) -> None:
        self.n_steps = np.asarray(self.n_steps, dtype=int)
        self.h = np.asarray(self.h, dtype=float)
        self.errors = np.asarray(self.errors, dtype=float)
        self.times = np.asarray(self.times, dtype=float)
        self.eoc = empirical_order(self.h, self.errors)

    @property
    def norm_description(self) -> str:
        return _NORM_TEXT[self.norm]

    @property
    def final_order(self) -> float:
        """The EOC between the two finest runs (NaN only if one of their errors is zero)."""
        return float(self.eoc[-1])

    def to_rows(self) -> list[dict[str, Any]]:
        """One dict per run; ``eoc`` is ``None`` for the first run (no coarser run to compare)."""
        rows = []
        for i in range(len(self.n_steps)):
            eoc = None if i == 0 or math.isnan(self.eoc[i - 1]) else float(self.eoc[i - 1])
            rows.append({
                "problem": self.problem,
                "method": self.method,
                "norm": self.norm,
                "N": int(self.n_steps[i]),
                "h": float(self.h[i]),
                "error": float(self.errors[i]),
                "eoc": eoc,
                "seconds": float(self.times[i]),
            })
        return rows

    def to_markdown(self) -> str:
        """A Markdown table; the caption names the method and the norm."""
        title = f"{self.problem}, " if self.problem else ""
        lines = [
            f"{title}method `{self.method}`, {self.norm_description} "
            "(EOC = log(e_i/e_(i+1))/log(h_i/h_(i+1)); '-' on the first row):",
            "",
            "| N | h | error | EOC | seconds |",
            "|---:|---:|---:|---:|---:|",
        ]
        for row in self.to_rows():
            eoc = "-" if row["eoc"] is None else f"{row['eoc']:.3f}"
            lines.append(
                f"| {row['N']} | {row['h']:.3e} | {row['error']:.3e} | {eoc} | {row['seconds']:.3g} |"
            )
        return "\n".join(lines)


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


def convergence(
    fun: Callable[[float, np.ndarray], np.ndarray],
    t_span: tuple[float, float],
    y0: Any,
    alpha: Any,
    exact: np.ndarray | Callable[[np.ndarray], np.ndarray],
    *,
    method: str = "pece",
    n_steps: Sequence[int] = (64, 128, 256, 512, 1024),
    norm: str = "final",
    component: int | None = None,
    problem: str = "",
    solver: Callable[..., Any] | None = None,
    **solver_options: Any,
) -> ConvergenceTable:
    """Solve ``D^alpha y = fun(t, y)`` with each step count in ``n_steps`` and tabulate the error.

    ``exact`` is either ``y(T)`` (shape ``(n,)``; only with ``norm="final"``) or a callable
    ``exact(t) -> array (n, len(t))``. ``norm="final"`` measures ``|y_N - y(T)|``,
    ``norm="max"`` the maximum over the grid; both take the maximum over components, or the
    single component ``component``. ``solver`` defaults to :func:`fode.solve`;
    ``solver_options`` are passed to it.
    """
    if not callable(fun):
        raise ValueError("fun must be callable as fun(t, y)")
    if norm not in NORMS:
        raise ValueError(f"norm must be one of {NORMS}, got {norm!r}")
    if not isinstance(method, str):
        raise ValueError(f"method must be a method name (str), got {method!r}")
    steps = _check_n_steps(n_steps)
    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise ValueError(f"t_span must be a pair (t0, T) of numbers, got {t_span!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise ValueError(f"t_span must be finite with T > t0, got {t_span!r}")
    if callable(exact):
        exact_fn = exact
        exact_final = None
    else:
        if norm == "max":
            raise ValueError("exact must be a callable exact(t) -> (n, len(t)) for norm='max'")
        exact_fn = None
        exact_final = np.atleast_1d(np.asarray(exact, dtype=float))
        if exact_final.ndim != 1 or not np.all(np.isfinite(exact_final)):
            raise ValueError(f"exact must be a finite array of shape (n,), got shape {exact_final.shape}")
    if component is not None and (isinstance(component, bool) or not isinstance(component, (int, np.integer))):
        raise ValueError(f"component must be None or an integer index, got {component!r}")
    if solver is None:
        from fode.solvers.solve import solve as solver
    elif not callable(solver):
        raise ValueError("solver must be callable with the signature of fode.solve")

    errors, times = [], []
    for n in steps:
        start = time.perf_counter()
        result = solver(fun, (t0, t1), y0, alpha, n_steps=int(n), method=method, **solver_options)
        times.append(time.perf_counter() - start)
        if getattr(result, "status", 0) != 0:
            raise RuntimeError(
                f"method {method!r} with n_steps={n} stopped: status {result.status}, {result.message}"
            )
        y = np.asarray(result.y, dtype=float)
        t = np.asarray(result.t, dtype=float)
        if not math.isclose(t[-1], t1, rel_tol=1e-12, abs_tol=1e-12 * max(1.0, abs(t1))):
            raise RuntimeError(f"method {method!r} with n_steps={n} ended at t={t[-1]!r}, not T={t1!r}")
        n_comp = y.shape[0]
        if component is not None and not (-n_comp <= component < n_comp):
            raise ValueError(f"component must be in [0, {n_comp}), got {component}")
        if norm == "final":
            ref = exact_final if exact_fn is None else np.asarray(exact_fn(np.array([t1])), float)[:, 0]
            if ref.shape != (n_comp,):
                raise ValueError(f"exact must have shape ({n_comp},), got {ref.shape}")
            diff = np.abs(y[:, -1] - ref)
        else:
            ref = np.asarray(exact_fn(t), dtype=float)
            if ref.shape != y.shape:
                raise ValueError(f"exact(t) must return shape {y.shape}, got {ref.shape}")
            diff = np.max(np.abs(y - ref), axis=1)
        err = float(diff[component] if component is not None else np.max(diff))
        if not math.isfinite(err):
            raise RuntimeError(f"method {method!r} with n_steps={n} gave a non-finite error")
        errors.append(err)
    h = (t1 - t0) / steps
    return ConvergenceTable(method=method, norm=norm, n_steps=steps, h=h, errors=np.array(errors),
                            times=np.array(times), problem=problem)
