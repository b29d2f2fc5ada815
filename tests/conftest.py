"""Shared test helpers: independent references (mpmath) for the solver tests."""
from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=None)
def ml_ref(z: float, alpha: float, beta: float = 1.0, dps: int = 30) -> float:
    """E_{alpha,beta}(z) from the mpmath reference (independent of fode's fast code)."""
    from fode.verification.reference import mittag_leffler_mp

    return float(mittag_leffler_mp(z, alpha, beta, 1, dps=dps))


def eoc(errors) -> np.ndarray:
    """Empirical orders for step halving."""
    e = np.asarray(errors, dtype=float)
    return np.log2(e[:-1] / e[1:])
