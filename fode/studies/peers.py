"""Adapters that solve a catalogue problem (:class:`fode.verification.exact.Problem`) with pycaputo.

pycaputo (Fikl, MIT) is an optional peer (the ``bench`` extra), imported only when used.
Its ``PECE`` (fractional Adams-Bashforth-Moulton, Diethelm-Ford-Freed) and ``Trapezoidal``
(implicit product-integration trapezoidal rule, solved with ``scipy.optimize``) run on the
same uniform grid ``t_k = t0 + k h`` as fode, driven by ``pycaputo.stepping.evolve`` with a
fixed-step controller.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from fode.verification.exact import Problem

__all__ = ["PEER_METHODS", "PeerSolution", "pycaputo_available", "solve_pycaputo"]

#: peer method name -> pycaputo class in pycaputo.fode.caputo
PEER_METHODS: dict[str, str] = {"pycaputo-pece": "PECE", "pycaputo-trap": "Trapezoidal"}


class PeerSolution(NamedTuple):
    """Result of :func:`solve_pycaputo`.

    Parameters
    ----------
    y_final : numpy.ndarray
        :math:`y(T)` from the peer, shape ``(n,)``.
    seconds : float
        Wall time of its time loop in seconds.
    nfev : int
        Number of calls of the problem's ``fun``.

    Examples
    --------
    >>> import numpy as np
    >>> from fode.studies.peers import PeerSolution
    >>> s = PeerSolution(np.array([0.5]), 0.01, 128)
    >>> print(s.y_final, s.nfev)
    [0.5] 128
    """

    y_final: np.ndarray
    seconds: float
    nfev: int


def pycaputo_available() -> bool:
    """True when pycaputo can be imported.

    Returns
    -------
    bool

    Examples
    --------
    >>> from fode.studies.peers import pycaputo_available
    >>> isinstance(pycaputo_available(), bool)
    True
    """
    try:
        import pycaputo  # noqa: F401
    except ImportError:
        return False
    return True


def solve_pycaputo(problem: Problem, n_steps: int, method: str = "pycaputo-pece") -> PeerSolution:
    r"""Solve ``problem`` with ``n_steps`` uniform steps by pycaputo's ``method``.

    Parameters
    ----------
    problem : Problem
        The problem (see :mod:`fode.verification.exact`).
    n_steps : int
        Number of uniform steps, an integer ``>= 1``.
    method : str, optional
        ``"pycaputo-pece"`` (default): PECE with one corrector iteration;
        ``"pycaputo-trap"``: Trapezoidal with the problem's Jacobian (see
        :data:`PEER_METHODS`).

    Returns
    -------
    PeerSolution

    Raises
    ------
    ValueError
        If ``method`` is not in :data:`PEER_METHODS` or ``n_steps`` is not an integer ``>= 1``
        (checked before pycaputo is imported).
    ImportError
        If pycaputo is not installed.
    RuntimeError
        If a pycaputo step fails or it takes a number of steps other than ``n_steps``.

    Examples
    --------
    >>> from fode.studies.peers import solve_pycaputo
    >>> from fode.verification.exact import relaxation
    >>> solve_pycaputo(relaxation(0.5), 64, method="pycaputo-bdf")
    Traceback (most recent call last):
        ...
    ValueError: method must be one of ['pycaputo-pece', 'pycaputo-trap'], got 'pycaputo-bdf'

    With pycaputo installed (the ``bench`` extra; skipped here, as pycaputo is optional), PECE
    on :math:`D^{1/2} y = -y` with 256 steps lands within 1e-4 of
    :math:`y(1) = \operatorname{erfcx}(1)` (fode's own PECE, the same scheme, is 6.9e-6 off):

    >>> sol = solve_pycaputo(relaxation(0.5), 256)  # doctest: +SKIP
    >>> print(abs(sol.y_final[0] - 0.427583576156) < 1e-4)  # doctest: +SKIP
    True
    """
    if method not in PEER_METHODS:
        raise ValueError(f"method must be one of {sorted(PEER_METHODS)}, got {method!r}")
    if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    from pycaputo.controller import make_fixed_controller
    from pycaputo.derivatives import CaputoDerivative
    from pycaputo.events import StepCompleted, StepFailed
    from pycaputo.fode import caputo
    from pycaputo.stepping import evolve

    t0, t1 = problem.t_span
    n_steps = int(n_steps)
    dt = (t1 - t0) / n_steps
    y0 = np.asarray(problem.y0, dtype=float)
    size = y0.size
    calls = [0]

    def source(t: float, y: np.ndarray) -> np.ndarray:
        calls[0] += 1
        return problem.fun(t, y)

    kwargs: dict[str, object] = {}
    if method == "pycaputo-pece":
        kwargs["corrector_iterations"] = 1
    else:
        jac = problem.jac
        if jac is None:
            kwargs["source_jac"] = None
        elif size == 1:  # pycaputo's scalar root finder wants df/dy with the shape of y
            kwargs["source_jac"] = lambda t, y: np.reshape(jac(t, y), (1,))
        else:
            kwargs["source_jac"] = jac

    control = make_fixed_controller(dt, tstart=t0, tfinal=t1, nsteps=n_steps)
    stepper = getattr(caputo, PEER_METHODS[method])(
        ds=tuple(CaputoDerivative(problem.alpha) for _ in range(size)),
        control=control,
        source=source,
        y0=(y0,),
        **kwargs,
    )
    start = time.perf_counter()
    last = None
    for event in evolve(stepper, dtinit=dt):
        if isinstance(event, StepFailed):
            raise RuntimeError(f"pycaputo {method} failed at t={event.t}: {event.reason}")
        if isinstance(event, StepCompleted):
            last = event
    seconds = time.perf_counter() - start
    if last is None or last.iteration != n_steps:
        raise RuntimeError(f"pycaputo {method} took {getattr(last, 'iteration', 0)} steps, not {n_steps}")
    return PeerSolution(np.ravel(np.asarray(last.y, dtype=float)), seconds, calls[0])
