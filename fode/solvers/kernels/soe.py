r"""One interval absorbed into the exponential moments of a sum-of-exponentials history.

The far history of the adaptive loop (:mod:`fode.solvers.adaptive`) is kept as the moments
``U_l = sum_j int_j e^(-lam_l (t_p - s)) f(s) ds`` of the nodes ``lam_l`` of an
:class:`fode.solvers.history.soe.SOEKernel` (Jiang, Zhang, Zhang, Zhang 2017). Moving the
oldest window interval ``[t_p, t_p + h]`` into them (``f`` linear on it) is

    U <- e^(-lam h) U + A0 f_left + A1 f_right,

``A0, A1`` the moments of :func:`fode.solvers.history.soe.absorb_factors` (``h (phi1 - phi2)``
and ``h phi2`` of ``z = lam h``, Taylor series below ``z = 1e-3``). :func:`soe_absorb` does it
in place: compiled (one fused loop, no temporaries) when numba is already imported and not
switched off (``FODE_NO_NUMBA``), else by numpy, the reference (``absorb_factors`` and three
array updates). The two agree to rounding (``tests/test_kernels_soe.py``).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from .jit import Kernel, numba_enabled, signature

__all__ = ["soe_absorb", "soe_absorb_numpy", "soe_absorb_steps"]


def soe_absorb_numpy(
    U: np.ndarray, lam: np.ndarray, h: float, f_left: np.ndarray, f_right: np.ndarray
) -> None:
    """The numpy reference of :func:`soe_absorb` (the adaptive loop's own arithmetic)."""
    from ..history.soe import absorb_factors

    E, A0, A1 = absorb_factors(lam, float(h))
    U *= E[:, None]
    U += A0[:, None] * f_left
    U += A1[:, None] * f_right


def _soe_absorb_steps(U, lam, h, f_left, f_right):
    """The loop over nodes ``l`` and columns ``c`` of :func:`soe_absorb` (same series, same
    branch at ``z = 1e-3`` as ``absorb_factors``)."""
    L, nc = U.shape
    for i in range(L):
        z = lam[i] * h
        if z < 1e-3:
            phi1 = 1.0 - z * (0.5 - z * (1.0 / 6.0 - z * (1.0 / 24.0)))
            phi2 = 0.5 - z * (1.0 / 6.0 - z * (1.0 / 24.0 - z * (1.0 / 120.0)))
        else:
            em = -math.expm1(-z)  # 1 - e^-z
            phi1 = em / z
            phi2 = (z - em) / (z * z)
        a1 = h * phi2
        a0 = h * phi1 - a1
        e = math.exp(-z)
        for c in range(nc):
            U[i, c] = U[i, c] * e + a0 * f_left[c] + a1 * f_right[c]


soe_absorb_steps = Kernel(_soe_absorb_steps, signature("void", "f8[:,::1] f8[::1] f8 f8[::1] f8[::1]"))


def soe_absorb(U: np.ndarray, lam: np.ndarray, h: float, f_left: np.ndarray, f_right: np.ndarray) -> None:
    """``U <- e^(-lam h) U + A0(lam, h) f_left + A1(lam, h) f_right`` in place.

    Parameters
    ----------
    U : ndarray, shape (L, ncols)
        The moments, C-contiguous float64 (changed in place).
    lam : ndarray, shape (L,)
        The kernel's nodes, ascending, >= 0.
    h : float
        Length of the absorbed interval, > 0.
    f_left, f_right : ndarray, shape (ncols,)
        ``f`` at its two ends (both ``f_left`` for a piecewise-constant rule).

    Examples
    --------
    >>> import numpy as np
    >>> from fode.solvers.kernels.soe import soe_absorb
    >>> U = np.zeros((2, 1))
    >>> soe_absorb(U, np.array([0.0, 2.0]), 0.5, np.array([1.0]), np.array([1.0]))
    >>> U[:, 0].round(12).tolist()  # int_0^0.5 e^(-lam (0.5 - u)) du: 0.5 and (1 - e^-1)/2
    [0.5, 0.316060279414]
    """
    if "numba" in sys.modules and U.flags.c_contiguous and U.dtype == np.float64 and numba_enabled():
        soe_absorb_steps(
            U,
            np.ascontiguousarray(lam, dtype=float),
            float(h),
            np.ascontiguousarray(f_left, dtype=float),
            np.ascontiguousarray(f_right, dtype=float),
        )
    else:
        soe_absorb_numpy(U, lam, h, f_left, f_right)
