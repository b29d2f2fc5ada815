"""numba twins of the right-hand sides of :func:`fode.verification.exact.catalogue` (the benchmarks'
``--compiled`` mode), so that the compiled uniform kernels and the compiled adaptive loops take part.

Each twin is the problem's ``fun`` of ``verification/exact.py`` written again for
``numba.njit("float64[::1](float64, float64[::1])")``, with the parameters read from that
``fun``'s closure (so a changed default in the catalogue moves the twin with it); :func:`twin`
checks it against the Python ``fun`` at seeded random points before it is used.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import numpy as np

SIGNATURE = "float64[::1](float64, float64[::1])"


def _source(name: str, v: dict[str, Any]) -> Callable:
    """The twin's Python source for the catalogue problem ``name`` with closure values ``v``."""
    if name.startswith("relax-"):
        lam = float(v["lam"])

        def relax(t, y):
            return lam * y

        return relax
    if name.startswith("forced-ml-"):
        lam, c = float(v["lam"]), float(v["c"])

        def forced_ml(t, y):
            return lam * y + c

        return forced_ml
    if name.startswith("forced-poly-"):
        a, c3 = float(v["a"]), float(v["c3"])

        def forced_poly(t, y):
            return -y + c3 * t ** (3.0 - a) + t**3

        return forced_poly
    if name.startswith("dff-"):
        a, c8, c4, c0 = (float(v[k]) for k in ("a", "c8", "c4", "c0"))

        def dff(t, y):
            src = c8 * t ** (8.0 - a) - c4 * t ** (4.0 - a / 2.0) + c0 + (1.5 * t ** (a / 2.0) - t**4) ** 3
            return src - y * np.sqrt(np.abs(y))

        return dff
    if name.startswith("multi-order-"):

        def multi_order(t, y):
            out = np.empty(2)
            out[0] = -y[0]
            out[1] = y[0] - y[1]
            return out

        return multi_order
    if name.startswith("contact-system-"):
        F, K, m = float(v["F"]), float(v["K"]), float(v["m"])

        def contact_system(t, y):
            out = np.empty(3)
            out[0] = y[1]
            out[1] = (F - K * y[2]) / m
            out[2] = y[1]
            return out

        return contact_system
    if name.startswith("contact-oscillator-"):
        lam, cf, a = float(v["lam"]), float(v["cf"]), float(v["a"])

        def contact_oscillator(t, y):
            return -lam * y + cf * t**a

        return contact_oscillator
    raise KeyError(f"no compiled twin for the catalogue problem {name!r}")


def twin(problem: Any, points: int = 50, seed: int = 17) -> Any:
    """``problem.fun`` compiled (a numba dispatcher for :data:`SIGNATURE`), checked against the
    Python ``fun`` at ``points`` seeded random ``(t, y)`` (t in the span, y in [-2, 2]; relative
    1e-13). Raises ``AssertionError`` where they differ."""
    import numba

    values = inspect.getclosurevars(problem.fun).nonlocals
    compiled = numba.njit(SIGNATURE)(_source(problem.name, values))
    n = problem.n
    rng = np.random.default_rng(seed)
    t0, t1 = problem.t_span
    for _ in range(points):
        t = float(rng.uniform(t0, t1))
        y = rng.uniform(-2.0, 2.0, n)
        want = np.asarray(problem.fun(t, y.copy()), dtype=float)
        got = compiled(t, y.copy())
        if not np.allclose(got, want, rtol=1e-13, atol=1e-13 * (1.0 + np.max(np.abs(want)))):
            raise AssertionError(
                f"{problem.name}: the compiled twin gives {got} at t={t}, y={y}; fun gives {want}"
            )
    return compiled
