r"""Accuracy of fode's float64 Mittag-Leffler function against the mpmath reference.

For each alpha band the worst scaled error :math:`\max |E - E_\mathrm{ref}| / (1 + |E_\mathrm{ref}|)`
over a grid of :math:`\beta \in [0.1, 3]` and :math:`|z| \le 100` at several arguments of
``z`` (plus the real axis). A point passes when its error is at most

.. math::

    \mathrm{tol}(z) = \max\left(10^{-14},\ 8 \varepsilon \frac{|z E'(z)|}{1 + |E|}\right),

the 1e-14 target, or 8 round-off units times the condition number of ``E`` with respect to
a relative perturbation of ``z`` where that is larger (where ``E`` grows or oscillates like
:math:`\exp(|z|^{1/\alpha})`:
:math:`|z E'(z)| \approx \sum_k |s_k| |r_k| / \alpha` over the poles
:math:`s_k = z^{1/\alpha}` with residues :math:`r_k = s_k^{1-\beta} e^{s_k} / \alpha`; no
float64 algorithm can do better, since the input ``z`` itself carries a relative error
:math:`\varepsilon`). Points where :math:`|E_\mathrm{ref}|` overflows float64 are left out
and counted.

Run ``python -m fode.verification.ml_accuracy [--quick]`` to print the table.
"""

from __future__ import annotations

import math

import numpy as np

from fode.special.mittag_leffler import mittag_leffler
from fode.verification.reference import mittag_leffler_ref

__all__ = ["accuracy_summary", "error_tolerance", "ALPHA_BANDS", "TARGET"]

TARGET = 1e-14
_EPS = float(np.finfo(float).eps)
ALPHA_BANDS = ((0.1, 0.5), (0.5, 1.0), (1.0, 1.5), (1.5, 1.9))


def _condition_scale(z: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """sum_k |s_k| |r_k| / alpha: |z E'(z)| from the exponential (pole) part of E."""
    z = np.asarray(z, dtype=complex)
    theta = np.angle(z)
    absz = np.abs(z)
    out = np.zeros(z.shape)
    with np.errstate(divide="ignore", over="ignore"):
        R = absz ** (1.0 / alpha)
        logR = np.log(absz) / alpha
        for k in range(-int(alpha) - 2, int(alpha) + 3):
            ang = (theta + 2 * np.pi * k) / alpha
            ok = (ang > -np.pi) & (ang <= np.pi) & (absz > 0)
            # log(|s| |r| / alpha) = log R + (1 - beta) log R + Re s - 2 log alpha
            logterm = (2.0 - beta) * logR + R * np.cos(ang) - 2.0 * math.log(alpha)
            out += np.where(ok, np.exp(np.minimum(logterm, 700.0)), 0.0)
    return out


def error_tolerance(z, alpha: float, beta: float, e_ref) -> np.ndarray:
    r"""The documented bound of the scaled error, :math:`\max(10^{-14}, 8 \varepsilon |z E'(z)| / (1 + |E|))`.

    Parameters
    ----------
    z : array_like
        Points (real or complex).
    alpha, beta : float
        Parameters of :math:`E_{\alpha,\beta}`.
    e_ref : array_like
        Reference values :math:`E_{\alpha,\beta}(z)` (same shape as ``z``).

    Returns
    -------
    numpy.ndarray
        The tolerance per point.

    Examples
    --------
    On the negative axis the target 1e-14 applies; at :math:`z = 10`, :math:`\alpha = 1/2` the
    single pole :math:`s = 100` gives :math:`|z E'| \approx 400 e^{100}` against
    :math:`E = e^{100} \operatorname{erfc}(-10) \approx 2 e^{100}`, so
    :math:`8 \varepsilon \cdot 200 = 3.55 \times 10^{-13}`:

    >>> import math
    >>> import numpy as np
    >>> from fode.verification.ml_accuracy import error_tolerance
    >>> e_ref = np.array([math.e * math.erfc(1.0), math.exp(100.0) * math.erfc(-10.0)])
    >>> tol = error_tolerance(np.array([-1.0, 10.0]), 0.5, 1.0, e_ref)
    >>> print(" ".join(f"{v:.3e}" for v in tol), f"{8 * np.finfo(float).eps * 200:.3e}")
    1.000e-14 3.553e-13 3.553e-13
    """
    cond = _condition_scale(z, alpha, beta) / (1.0 + np.abs(np.asarray(e_ref)))
    return np.maximum(TARGET, 8.0 * _EPS * cond)


def _grid(quick: bool):
    if quick:
        alphas = {0: [0.3], 1: [0.75], 2: [1.25], 3: [1.7]}
        betas = [0.4, 1.0, 2.6]
        radii = [0.4, 3.0, 20.0, 100.0]
        n_arg = 5
    else:
        alphas = {0: [0.1, 0.25, 0.4], 1: [0.5, 0.65, 0.9], 2: [1.0, 1.2, 1.45], 3: [1.5, 1.75, 1.9]}
        betas = [0.1, 0.5, 1.0, 1.7, 2.3, 3.0]
        radii = [0.05, 0.5, 1.5, 4.0, 10.0, 30.0, 60.0, 100.0]
        n_arg = 12
    args = np.linspace(-np.pi, np.pi, n_arg, endpoint=False) + np.pi / (2 * n_arg)
    zc = (np.array(radii)[:, None] * np.exp(1j * args)[None, :]).ravel()
    zr = np.concatenate([-np.array(radii), np.array(radii)])
    return alphas, betas, zc, zr


def _fmt_point(z, alpha: float, beta: float) -> str:
    zs = f"{z.real:.4g}" if np.isreal(z) else f"{complex(z):.4g}"
    return f"z={zs}, alpha={alpha:g}, beta={beta:g}"


def accuracy_summary(quick: bool = False) -> list[dict]:
    """Worst scaled error of :func:`~fode.special.mittag_leffler.mittag_leffler` per alpha band.

    Parameters
    ----------
    quick : bool, optional
        A smaller grid (one alpha per band, 3 betas, 4 radii, 5 arguments; mpmath at 20
        digits) instead of the full one (7824 points, 25 digits).

    Returns
    -------
    list of dict
        One row per band of :data:`ALPHA_BANDS`: ``alpha_band``, ``n_points``,
        ``worst_abs_error_scaled``, ``worst_point``, ``passed`` (every point within
        :func:`error_tolerance`), ``worst_ratio_to_tolerance``, ``n_condition_limited`` (points
        whose tolerance exceeds 1e-14) and ``n_overflow`` (left out).

    Examples
    --------
    Slow (thousands of mpmath evaluations), hence skipped here:

    >>> from fode.verification.ml_accuracy import accuracy_summary
    >>> rows = accuracy_summary(quick=True)  # doctest: +SKIP
    >>> [r["passed"] for r in rows]  # doctest: +SKIP
    [True, True, True, True]
    """
    alphas, betas, zc, zr = _grid(quick)
    rows = []
    dps = 20 if quick else 25
    for band, (lo, hi) in enumerate(ALPHA_BANDS):
        worst = (-1.0, "")
        worst_ratio = 0.0
        n = 0
        n_cond = 0
        n_over = 0
        for a in alphas[band]:
            for b in betas:
                for z in (zr, zc):
                    ref = mittag_leffler_ref(z, a, b, dps=dps)
                    val = mittag_leffler(z, a, b)
                    fin = np.isfinite(ref) & (np.abs(ref) < 1e300)
                    n_over += int(np.count_nonzero(~fin))
                    with np.errstate(invalid="ignore", over="ignore"):
                        err = np.where(fin, np.abs(val - ref) / (1.0 + np.abs(ref)), 0.0)
                    err = np.where(fin & ~np.isfinite(err), np.inf, err)
                    tol = error_tolerance(z, a, b, np.where(fin, ref, 0.0))
                    n += int(np.count_nonzero(fin))
                    n_cond += int(np.count_nonzero(fin & (tol > TARGET)))
                    i = int(np.argmax(err))
                    if err[i] > worst[0]:
                        worst = (float(err[i]), _fmt_point(z[i], a, b))
                    worst_ratio = max(worst_ratio, float(np.max(np.where(fin, err / tol, 0.0))))
        band_name = f"[{lo}, {hi}]" if band == len(ALPHA_BANDS) - 1 else f"[{lo}, {hi})"
        rows.append(
            {
                "alpha_band": band_name,
                "n_points": n,
                "worst_abs_error_scaled": worst[0],
                "worst_point": worst[1],
                "passed": bool(worst_ratio <= 1.0),
                "worst_ratio_to_tolerance": worst_ratio,
                "n_condition_limited": n_cond,
                "n_overflow": n_over,
            }
        )
    return rows


if __name__ == "__main__":  # pragma: no cover
    import sys
    import time

    t0 = time.perf_counter()
    for row in accuracy_summary(quick="--quick" in sys.argv):
        print(row)
    print(f"{time.perf_counter() - t0:.1f} s")
