"""``starting_correction=True`` on systems (the array path, :class:`.StartingCorrection`):
a linear system of one order in (0, 1) against its Mittag-Leffler solution (mpmath series),
and a decoupled one against its components run one at a time (the float path)."""

from __future__ import annotations

from typing import Any

import mpmath as mp
import numpy as np
import pytest

import fode

A_ORDER = 0.3
# D^a y = M y, M = V diag(-1, -2) V^-1 with V = [[1, 1], [1, -1]]: y0 = [1, 2] = 1.5 (1, 1) - 0.5 (1, -1)
M = np.array([[-1.5, 0.5], [0.5, -1.5]])


def _ml(z: float, a: float) -> float:
    """``E_a(z) = sum_k z^k / Gamma(a k + 1)`` (mpmath, 40 digits; ``|z| <= 2`` here)."""
    with mp.workdps(40):
        z_mp, total, k = mp.mpf(z), mp.mpf(0), 0
        while True:
            term = z_mp**k / mp.gamma(a * k + 1)
            total += term
            k += 1
            if k > 10 and abs(term) < mp.mpf(10) ** -30:
                return float(total)


def _exact(t: np.ndarray) -> np.ndarray:
    e1 = np.array([_ml(-(s**A_ORDER), A_ORDER) for s in t])
    e2 = np.array([_ml(-2.0 * s**A_ORDER, A_ORDER) for s in t])
    return np.vstack([1.5 * e1 - 0.5 * e2, 1.5 * e1 + 0.5 * e2])


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
@pytest.mark.parametrize("tol", [1e-4, 1e-6])
def test_coupled_system_matches_mittag_leffler(method: str, tol: float) -> None:
    sol = fode.solve(
        lambda t, y: M @ y,
        (0.0, 1.0),
        [1.0, 2.0],
        A_ORDER,
        method=method,
        rtol=tol,
        atol=tol,
        starting_correction=True,
    )
    assert sol.success
    exact = _exact(sol.t)
    err = np.max(np.abs(sol.y - exact) / (tol + tol * np.abs(exact)))
    assert err < 2.0, err


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_decoupled_system_agrees_with_its_components(method: str) -> None:
    tol = 1e-6
    rates = np.array([-1.0, -2.0, -0.5])
    y0 = np.array([1.0, 2.0, -1.0])
    kw: dict[str, Any] = dict(method=method, rtol=tol, atol=tol, starting_correction=True)
    sol = fode.solve(lambda t, y: rates * y, (0.0, 1.0), y0, A_ORDER, **kw)
    assert sol.success
    for i, (lam, v0) in enumerate(zip(rates.tolist(), y0.tolist(), strict=True)):
        one = fode.solve(lambda t, y, lam=lam: lam * y, (0.0, 1.0), [v0], A_ORDER, **kw)
        assert one.success
        exact = v0 * _ml(lam, A_ORDER)
        assert abs(sol.y[i, -1] - exact) < 2.0 * tol * (1.0 + abs(exact))
        assert abs(sol.y[i, -1] - one.y[0, -1]) < 2.0 * tol * (1.0 + abs(exact))
