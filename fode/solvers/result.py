"""The result of :func:`fode.solve`, shaped like ``scipy.integrate.solve_ivp``'s."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["FodeResult"]


@dataclass
class FodeResult:
    """Solution of a Caputo problem.

    Attributes follow ``scipy.integrate.solve_ivp``: ``t`` (grid), ``y`` (shape
    ``(n, len(t))``), ``status`` (0: reached the end, 1: a terminal event, -1: failed),
    ``message``, ``success`` (``status >= 0``), ``nfev`` (right-hand side evaluations),
    ``njev`` (Jacobian evaluations), ``nsteps`` (accepted steps), ``nrejected`` (rejected
    steps of an adaptive run, 0 on a uniform grid), ``t_events``/``y_events`` (one array per
    event function), plus ``method`` and the uniform step ``h`` (``None`` for an adaptive run,
    whose steps are ``numpy.diff(t)`` when ``t_eval`` is not given).

    The same names mean the same on every fode result (:class:`fode.solvers.stepper.StepReport`,
    :class:`fode.contact.ReboundResult`, :class:`fode.scenes.SceneResult`): ``nsteps``,
    ``nrejected``, ``nfev``, ``status`` (0 finished, 1 a terminal event, other positive codes
    as each result documents, -1 failed), ``success`` and ``message``.
    """

    t: np.ndarray
    y: np.ndarray
    status: int
    message: str
    nfev: int = 0
    njev: int = 0
    nsteps: int = 0
    nrejected: int = 0
    t_events: list | None = None
    y_events: list | None = None
    method: str = ""
    h: float | None = None
    alpha: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def success(self) -> bool:
        return self.status >= 0

    def __repr__(self) -> str:  # short: the arrays can be long
        return (
            f"FodeResult(method={self.method!r}, status={self.status}, message={self.message!r}, "
            f"nsteps={self.nsteps}, nrejected={self.nrejected}, nfev={self.nfev}, t=[{self.t[0]:g} .. {self.t[-1]:g}], "
            f"y.shape={self.y.shape})"
        )
