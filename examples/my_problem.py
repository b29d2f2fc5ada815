"""A problem file for ``fode convergence``: copy it, edit the equation, run the study.

    fode convergence examples/my_problem.py:problem --methods pi-rect,pece,pi-trap,flmm-trap
    fode convergence examples/my_problem.py:relaxation --reference exact,successive

Each function takes no arguments and returns a dict with

* ``fun(t, y)``: the right-hand side of ``D^alpha y = fun(t, y)`` (Caputo), an array of shape (n,);
* ``t_span = (t0, T)``, ``y0`` (shape (n,), or (2, n) holding y(t0) and y'(t0) when an order
  exceeds 1) and ``alpha`` (a number, or one order per component, in (0, 2]);
* optionally ``exact(t)`` (y at time t: shape (n,) for one time, or (n, len(t)) for an array),
  ``options`` (passed to ``fode.solve`` for every method), ``jac(t, y)`` (for the implicit
  methods) and ``name`` (names the output files).

Without ``exact`` the study is reference-free: it measures |y_N - y_2N| between successive
refinements, whose EOC tends to the method's order just as the error's does.
"""

import numpy as np


def problem():
    """A nonlinear fractional oscillator with no closed-form solution: D^1.5 y = -sin(y),
    y(0) = 1, y'(0) = 0 on [0, 4] (a fractionally damped pendulum)."""
    return {
        "name": "pendulum-a1.5",
        "fun": lambda t, y: -np.sin(y),
        "jac": lambda t, y: np.array([[-np.cos(y[0])]]),
        "t_span": (0.0, 4.0),
        "y0": [[1.0], [0.0]],
        "alpha": 1.5,
    }


def relaxation():
    """D^0.5 y = -y, y(0) = 1 on [0, 1]; exact y = E_0.5(-t^0.5) = exp(t) erfc(sqrt t)."""
    from scipy.special import erfcx

    return {
        "name": "relaxation-a0.5",
        "fun": lambda t, y: -y,
        "t_span": (0.0, 1.0),
        "y0": [1.0],
        "alpha": 0.5,
        "exact": lambda t: erfcx(np.sqrt(t)),
    }
