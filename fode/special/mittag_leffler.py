r"""Mittag-Leffler functions :math:`E^{\gamma}_{\alpha,\beta}(z)`, numpy-vectorised.

.. math::

    E^{\gamma}_{\alpha,\beta}(z) = \sum_{k=0}^{\infty}
        \frac{(\gamma)_k\, z^k}{k!\, \Gamma(\alpha k + \beta)}, \qquad
    E_{\alpha,\beta} = E^{1}_{\alpha,\beta}, \qquad E_{\alpha} = E_{\alpha,1}.

Three routes, chosen per point (all vectorised; points sharing the parameters are
evaluated together):

* power series (Horner) where :math:`R = |z|^{1/\alpha}` is small;
* the asymptotic expansion (:math:`\gamma = 1`) where :math:`R` is large: residues of the
  poles :math:`s_k` of the Laplace transform (:math:`s_k^{\alpha} = z`,
  :math:`|\arg s_k| \le \pi`) plus
  :math:`-\sum_{j=1}^{M} z^{-j} / \Gamma(\beta - \alpha j)`, used only where an explicit
  bound of the remainder (Hankel contour wrapped round the negative axis) is below 1e-16
  with :math:`M \le 64` terms;
* everywhere else the optimal parabolic contour (OPC) inversion of the Laplace transform
  :math:`t^{\beta-1} E^{\gamma}_{\alpha,\beta}(z t^{\alpha}) \leftrightarrow
  s^{\alpha\gamma - \beta} / (s^{\alpha} - z)^{\gamma}` at :math:`t = 1`, with the
  residues of the poles right of the contour: R. Garrappa, "Numerical evaluation of two and
  three parameter Mittag-Leffler functions", SIAM J. Numer. Anal. 53 (2015) 1350-1369
  (tolerance 1e-15, trapezoidal rule on the parabola :math:`s = \mu (1 + i u)^2`).

The derivatives :math:`d^k E_{\alpha,\beta} / dz^k` combine :math:`E_{\alpha,\beta-j}`,
:math:`j \le k` (see :func:`mittag_leffler_derivative`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from functools import lru_cache

import numpy as np
import numpy.typing as npt
from scipy.special import gammaln, poch, rgamma

__all__ = ["mittag_leffler", "mittag_leffler_derivative"]

#: what the public functions return: a numpy scalar (``float64``/``complex128``, subclasses
#: of ``float``/``complex``) for scalar input, else an array
MLValue = float | complex | np.ndarray
_Arrays3 = tuple[np.ndarray, np.ndarray, np.ndarray]

_LOG_EPS = math.log(np.finfo(float).eps)  # log of the round-off unit, -36.04...
_LOG_TOL = math.log(1e-15)  # Garrappa's target tolerance
_SERIES_R = 1.0  # series where |z|^(1/alpha) <= this
_ASYM_R = 20.0  # asymptotic expansion tried where |z|^(1/alpha) >= this
_ASYM_M = 64  # at most this many algebraic terms
_ASYM_LOG_TOL = math.log(1e-16)  # required bound of the asymptotic remainder
_CHUNK_NODES = 1 << 17  # quadrature nodes evaluated per numpy pass
_CHUNK_POINTS = 1 << 16  # points per group pass


# ----------------------------------------------------------------------------- validation


def _real_param(name: str, value: npt.ArrayLike, lo: float | None = None, lo_open: bool = True) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind == "c":
        if np.any(arr.imag != 0):
            raise ValueError(f"{name} must be real, got complex values")
        arr = arr.real
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"{name} must be a real number or array of them, got dtype {arr.dtype}")
    arr = arr.astype(float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    if lo is not None:
        bad = arr <= lo if lo_open else arr < lo
        if np.any(bad):
            op = ">" if lo_open else ">="
            raise ValueError(f"{name} must be {op} {lo:g}, got {arr[bad].ravel()[0]!r}")
    return arr


def _z_array(z: npt.ArrayLike) -> np.ndarray:
    arr = np.asarray(z)
    if arr.dtype.kind not in "biufc":
        raise ValueError(f"z must be a real or complex number or array, got dtype {arr.dtype}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("z must be finite (no nan or inf)")
    return arr


def _groups(*params: np.ndarray) -> Iterator[tuple[tuple[float, ...] | None, slice | np.ndarray]]:
    """Yield (values, flat index array or slice) for each distinct parameter tuple."""
    flat = [p.ravel() for p in params]
    if all(p.size == 0 or np.all(p == p[0]) for p in flat):
        yield tuple(float(p[0]) for p in flat) if flat[0].size else None, slice(None)
        return
    keys = np.stack(flat, axis=1)
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[order], np.arange(len(uniq) + 1))
    for i, row in enumerate(uniq):
        yield tuple(float(v) for v in row), order[bounds[i] : bounds[i + 1]]


# ----------------------------------------------------------------------------- power series


def _series_terms(rmax: float, alpha: float, beta: float, gamma: float, k_extra: int = 0) -> int:
    """Number of series terms so that the tail is below 1e-17 of the largest term for |z| <= rmax."""
    if rmax == 0:
        return 1
    k = np.arange(0, 4000)
    logt = k * math.log(rmax) - gammaln(np.maximum(alpha * k + beta, 1e-300))
    if gamma != 1 or k_extra:
        logt = logt + gammaln(k + gamma + 1e-300) - gammaln(k + 1.0) + k_extra * np.log1p(k)
    peak = np.max(logt)
    below = np.nonzero((logt < peak + math.log(1e-17)) & (k > np.argmax(logt)))[0]
    return int(below[0]) + 2 if below.size else 4000


@lru_cache(maxsize=256)
def _series_reach(alpha: float, beta: float, gamma: float, k_extra: int = 0) -> float:
    """The largest ``|z| <= 1`` whose series tail falls below 1e-17 of the largest term within
    the terms :func:`_series_terms` sums (4000). For small ``alpha`` the terms
    ``|z|^k / Gamma(alpha k + beta)`` decay only once ``alpha k`` is large, i.e. after
    ``~ 20 / alpha`` terms at ``|z| = 1`` (E_1e-3(-1) summed to 4000 terms was 0.479 instead of
    0.49986): points beyond the reach go to the contour instead. Found by bisection (the number
    of terms grows with ``|z|``)."""
    cap = 4000

    def fits(r: float) -> bool:
        return _series_terms(r, alpha, beta, gamma, k_extra) < cap

    if fits(_SERIES_R):
        return _SERIES_R
    lo, hi = 0.0, _SERIES_R
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if fits(mid):
            lo = mid
        else:
            hi = mid
    return lo


def _horner(z: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    acc = np.full(z.shape, coeffs[-1], dtype=np.result_type(z, coeffs))
    for c in coeffs[-2::-1]:
        acc *= z
        acc += c
    return acc


def _series(z: np.ndarray, alpha: float, beta: float, gamma: float) -> np.ndarray:
    K = _series_terms(float(np.max(np.abs(z))), alpha, beta, gamma)
    k = np.arange(K, dtype=float)
    c = rgamma(alpha * k + beta)
    if gamma != 1:
        c = c * poch(gamma, k) * rgamma(k + 1.0)
    return _horner(z, c)


# ----------------------------------------------------------------------------- poles


def _poles(z: np.ndarray, alpha: float, closed: bool) -> _Arrays3:
    """Poles s_k^alpha = z of the Laplace transform, arg s_k in (-pi, pi] ([-pi, pi] if closed).

    Returns (s, log s, valid), each of shape (n, P); |s| = |z|^(1/alpha) is taken from one
    pow (not exp(log|z|/alpha)) so that e^s carries only the unavoidable error |s| eps.
    """
    theta = np.angle(z)
    absz = np.abs(z)
    with np.errstate(over="ignore", divide="ignore", under="ignore"):  # (tiny alpha: inf, no valid pole)
        R = absz ** (1.0 / alpha)
        logR = np.log(absz) / alpha
    lo = (-alpha * np.pi - theta) / (2 * np.pi)
    hi = (alpha * np.pi - theta) / (2 * np.pi)
    kmin = np.ceil(lo) if closed else np.floor(lo) + 1
    kmax = np.floor(hi)
    P = int(math.floor(alpha)) + 2
    j = np.arange(P)
    k = kmin[:, None] + j[None, :]
    valid = k <= kmax[:, None]
    ang = (theta[:, None] + 2 * np.pi * k) / alpha
    valid &= (ang > -np.pi - 1e-15 * closed) & (ang <= np.pi + 1e-15 * closed)
    ang = np.where(valid, ang, 0.0)
    with np.errstate(invalid="ignore"):
        s = R[:, None] * (np.cos(ang) + 1j * np.sin(ang))
    logs = logR[:, None] + 1j * ang
    return s, logs, valid


def _residues(s: np.ndarray, logs: np.ndarray, valid: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """sum of (1/alpha) s^(1-beta) e^s over the valid poles (gamma = 1)."""
    r = _cexp(s + (1.0 - beta) * logs - math.log(alpha))
    return np.where(valid, r, 0.0).sum(axis=1)


def _cexp(x: np.ndarray) -> np.ndarray:
    """exp of complex x that overflows to (+-inf, +-inf or 0), never to nan."""
    with np.errstate(over="ignore", invalid="ignore"):
        mag = np.exp(x.real)
        c, s = np.cos(x.imag), np.sin(x.imag)
        out = np.empty(np.shape(x), dtype=complex)
        out.real = np.where(c == 0, 0.0, mag * c)
        out.imag = np.where(s == 0, 0.0, mag * s)
    return out


# ----------------------------------------------------------------------------- asymptotics


def _asymptotic_mask(z: np.ndarray, alpha: float, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Points where the remainder bound after M <= _ASYM_M terms is below 1e-16; (mask, M)."""
    absz = np.abs(z)
    theta = np.angle(z)
    # distance of z from the rays r^alpha e^{+-i alpha pi} (images of the two lips of the cut)
    d_ang = np.full(z.shape, np.pi)
    for ray in (alpha * np.pi, -alpha * np.pi):
        diff = np.abs(np.mod(theta - ray + np.pi, 2 * np.pi) - np.pi)
        d_ang = np.minimum(d_ang, diff)
    d = np.where(d_ang >= np.pi / 2, absz, absz * np.sin(d_ang))
    M = np.arange(_ASYM_M + 1, dtype=float)
    x = alpha * (M + 1) - beta + 1.0
    lg = np.where(x > 0, gammaln(np.maximum(x, 1e-300)), np.inf)
    with np.errstate(divide="ignore"):
        logb = lg[None, :] - M[None, :] * np.log(absz)[:, None] - np.log(np.pi * d)[:, None]
    ok = logb <= _ASYM_LOG_TOL
    mask = ok.any(axis=1)
    Mi = np.argmax(ok, axis=1)
    return mask, Mi


def _asymptotic(z: np.ndarray, alpha: float, beta: float, Mi: np.ndarray) -> np.ndarray:
    s, logs, valid = _poles(z, alpha, closed=False)
    res = _residues(s, logs, valid, alpha, beta)
    Mmax = int(Mi.max()) if Mi.size else 0
    if Mmax == 0:
        return res
    j = np.arange(Mmax + 1, dtype=float)
    c = -rgamma(beta - alpha * j)
    c[0] = 0.0
    w = 1.0 / z
    acc = np.zeros(z.shape, dtype=complex)
    for jj in range(Mmax, 0, -1):
        acc = acc * w + np.where(Mi >= jj, c[jj], 0.0)
    return res + acc * w


# ----------------------------------------------------------------------------- OPC (Garrappa)


def _param_rb(
    phi_j: np.ndarray, phi_j1: np.ndarray, p_j: np.ndarray, q_j: np.ndarray, L: np.ndarray
) -> _Arrays3:
    """Optimal parabola in a right-bounded region (Garrappa 2015, OptimalParam_RB), vectorised."""
    fac = 1.01
    f_max = np.exp(L - _LOG_EPS)
    sq_j = np.sqrt(phi_j)
    thr = 2 * np.sqrt(L - _LOG_EPS)
    sq_j1 = np.minimum(np.sqrt(phi_j1), thr - sq_j)
    case_b = p_j < 1e-14
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        fmin_b = np.where(sq_j > 0, fac * (sq_j / (sq_j1 - sq_j)) ** q_j, fac)
        fmin_d = fac * (sq_j + sq_j1) / (sq_j1 - sq_j) ** np.maximum(p_j, q_j)
        fmin = np.where(case_b, fmin_b, fmin_d)
        adm = fmin < f_max
        f = np.where(case_b, fmin, np.maximum(fmin, 1.5))
        fbar = f + f / f_max * (f_max - f)
        fq = fbar ** (-1.0 / q_j)
        fp = np.where(case_b, 0.0, fbar ** (-1.0 / np.where(case_b, 1.0, p_j)))
        w = -phi_j1 / L
        den = 2 + w - (1 + w) * fp + fq
        sqb_j = np.where(case_b, sq_j, ((2 + w + fq) * sq_j + fp * sq_j1) / den)
        sqb_j1 = np.where(
            case_b,
            (2 * sq_j1 - fq * sq_j) / (2 + fq),
            (-(1 + w) * fq * sq_j + (2 + w - (1 + w) * fp) * sq_j1) / den,
        )
        L2 = L - np.log(fbar)
        w = -(sqb_j1**2) / L2
        mu = (((1 + w) * sqb_j + sqb_j1) / (2 + w)) ** 2
        h = -2 * np.pi / L2 * (sqb_j1 - sqb_j) / ((1 + w) * sqb_j + sqb_j1)
        N = np.ceil(np.sqrt(1 - L2 / mu) / h)
    ok = adm & np.isfinite(N) & (N > 0) & (mu > 0) & (h > 0)
    return np.where(ok, mu, 0.0), np.where(ok, h, 0.0), np.where(ok, N, np.inf)


def _param_ru(phi_j: np.ndarray, p_j: np.ndarray, L: np.ndarray) -> _Arrays3:
    """Optimal parabola in the right-unbounded region (Garrappa 2015, OptimalParam_RU)."""
    sq_phi = np.sqrt(phi_j)
    phibar = np.where(phi_j > 0, phi_j * 1.01, 0.01)
    sqb = np.sqrt(phibar)
    f_tar = 5.0
    p_safe = np.where(p_j < 1e-14, 1.0, p_j)
    active = np.ones(phi_j.shape, dtype=bool)
    N = A = sq_mu = np.zeros(phi_j.shape)
    for _ in range(100):
        lept = L / phibar
        N_new = np.ceil(phibar / np.pi * (1 - 1.5 * lept + np.sqrt(1 - 2 * lept)))
        A_new = np.pi * N_new / phibar
        sq_mu_new = sqb * np.abs(4 - A_new) / np.abs(7 - np.sqrt(1 + 12 * A_new))
        N = np.where(active, N_new, N)
        A = np.where(active, A_new, A)
        sq_mu = np.where(active, sq_mu_new, sq_mu)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            fbar = ((sqb - sq_phi) / sq_mu) ** (-p_j)
        stop = (p_j < 1e-14) | ((fbar > 1.0) & (fbar < 10.0))
        active &= ~stop
        if not active.any():
            break
        sqb = np.where(active, f_tar ** (-1.0 / p_safe) * sq_mu + sq_phi, sqb)
        phibar = sqb**2
    mu = sq_mu**2
    h = (-3 * A - 2 + 2 * np.sqrt(1 + 12 * A)) / (4 - A) / N
    thr = L - _LOG_EPS
    big = mu > thr
    if np.any(big):
        Q = np.where(p_j < 1e-14, 0.0, f_tar ** (-1.0 / p_safe) * np.sqrt(mu))
        phib = (Q + sq_phi) ** 2
        ok = phib < thr
        w = np.sqrt(_LOG_EPS / (_LOG_EPS - L))
        u = np.sqrt(-phib / _LOG_EPS)
        with np.errstate(divide="ignore", invalid="ignore"):
            N2 = np.ceil(w * L / 2 / np.pi / (u * w - 1))
            h2 = w / N2
        mu = np.where(big, np.where(ok, thr, 0.0), mu)
        N = np.where(big, np.where(ok, N2, np.inf), N)
        h = np.where(big, np.where(ok, h2, 0.0), h)
    return mu, h, N


def _opc_parameters(
    z: np.ndarray, alpha: float, beta: float, gamma: float, enclose_all: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Contour (mu, h, N) per point and the residue sum of the poles right of it.

    enclose_all: use only the region right of every pole (no residues), which is valid for
    any integer gamma (poles of order gamma).
    """
    n = z.size
    if gamma == 1 or enclose_all:
        s, logs, valid = _poles(z, alpha, closed=True)
        # phi(s) = (Re s + |s|)/2 = |s| cos^2(arg s / 2): the parabola through s
        phi = np.abs(s) * np.cos(logs.imag / 2) ** 2
        valid &= phi > 1e-15
        phi = np.where(valid, phi, np.inf)
        order = np.argsort(phi, axis=1)
        phi = np.take_along_axis(phi, order, axis=1)
        s = np.take_along_axis(s, order, axis=1)
        logs = np.take_along_axis(logs, order, axis=1)
        valid = np.take_along_axis(valid, order, axis=1)
    else:  # only used where no pole lies in the principal sheet
        phi = np.zeros((n, 0))
        s = np.zeros((n, 0), dtype=complex)
        logs = np.zeros((n, 0), dtype=complex)
        valid = np.zeros((n, 0), dtype=bool)
    P = phi.shape[1]
    Phi = np.concatenate([np.zeros((n, 1)), phi, np.full((n, 1), np.inf)], axis=1)
    p0 = max(0.0, -2.0 * (alpha * gamma - beta + 1.0))
    L = np.full(n, _LOG_TOL)
    todo = np.arange(n)
    mu_sel = np.zeros(n)
    h_sel = np.zeros(n)
    N_sel = np.zeros(n)
    reg_sel = np.zeros(n, dtype=int)
    for _relax in range(12):
        Ph = Phi[todo]
        Lt = L[todo]
        best_N = np.full(todo.size, np.inf)
        best = (np.zeros(todo.size), np.zeros(todo.size), np.zeros(todo.size, dtype=int))
        for j in range(P + 1):
            pj_ = np.full(todo.size, p0 if j == 0 else gamma)
            lo, hi = Ph[:, j], Ph[:, j + 1]
            adm = (lo < (Lt - _LOG_EPS)) & (lo < hi)
            if enclose_all:
                adm &= ~np.isfinite(hi)
            if not adm.any():
                continue
            bounded = np.isfinite(hi)
            mu = np.zeros(todo.size)
            h = np.zeros(todo.size)
            N = np.full(todo.size, np.inf)
            sel = adm & bounded
            if sel.any():
                m_, h_, N_ = _param_rb(lo[sel], hi[sel], pj_[sel], np.full(sel.sum(), gamma), Lt[sel])
                mu[sel], h[sel], N[sel] = m_, h_, N_
            sel = adm & ~bounded
            if sel.any():
                m_, h_, N_ = _param_ru(lo[sel], pj_[sel], Lt[sel])
                mu[sel], h[sel], N[sel] = m_, h_, N_
            better = N < best_N
            best_N = np.where(better, N, best_N)
            best[0][better] = mu[better]
            best[1][better] = h[better]
            best[2][better] = j
        done = best_N <= 200
        idx = todo[done]
        mu_sel[idx], h_sel[idx], N_sel[idx], reg_sel[idx] = (
            best[0][done],
            best[1][done],
            best_N[done],
            best[2][done],
        )
        todo = todo[~done]
        if todo.size == 0:
            break
        L[todo] += math.log(10.0)
    else:
        raise FloatingPointError("Mittag-Leffler: no admissible integration contour found")
    # residues of the poles beyond the selected region (pole m sits at Phi column m)
    if P and gamma == 1 and not enclose_all:
        m = np.arange(1, P + 1)
        right = valid & (m[None, :] > reg_sel[:, None])
        res = _residues(s, logs, right, alpha, beta)
    else:
        res = np.zeros(n, dtype=complex)
    return mu_sel, h_sel, N_sel.astype(np.int64), res


def _opc_sum(
    z: np.ndarray,
    alpha: float,
    beta: float,
    gamma: float,
    mu: np.ndarray,
    h: np.ndarray,
    N: np.ndarray,
    real: bool,
) -> np.ndarray:
    """Trapezoidal sum on the parabolas s = mu (1 + i u)^2, u = h k; vectorised over points."""
    out = np.empty(z.size, dtype=float if real else complex)
    counts = N + 1 if real else 2 * N + 1
    ends = np.cumsum(counts)
    start_pt = 0
    total_pts = z.size
    ag_b = alpha * gamma - beta
    while start_pt < total_pts:
        base = ends[start_pt - 1] if start_pt else 0
        stop_pt = int(np.searchsorted(ends, base + _CHUNK_NODES, side="right"))
        stop_pt = max(stop_pt, start_pt + 1)
        sl = slice(start_pt, stop_pt)
        cnt = counts[sl]
        offs = np.concatenate([[0], np.cumsum(cnt)[:-1]])
        tot = int(cnt.sum())
        pt = np.repeat(np.arange(stop_pt - start_pt), cnt)
        k = np.arange(tot) - np.repeat(offs, cnt)
        if not real:
            k = k - np.repeat(N[sl], cnt)
        mu_p = mu[sl][pt]
        u = h[sl][pt] * k
        # log s = log mu + log(1 + u^2) + 2 i atan(u): no complex log needed
        lr = np.log(mu_p) + np.log1p(u * u)
        th = 2.0 * np.arctan(u)
        if real and gamma == 1:
            # Im of e^s s^(a-b) / (s^a - z) * ds/du in real arithmetic (z real)
            zp = z.real[sl][pt]
            with np.errstate(over="ignore", invalid="ignore"):
                eA = np.exp(mu_p * (1.0 - u * u) + ag_b * lr)
                B = 2.0 * mu_p * u + ag_b * th
                cB, sB = np.cos(B), np.sin(B)
                C = np.exp(alpha * lr)
                D = alpha * th
                dr = C * np.cos(D) - zp
                di = C * np.sin(D)
                # ds/du = 2 mu (i - u): numerator e^{A+iB} (i - u)
                nr = -u * cB - sB
                ni = cB - u * sB
                gi = (2.0 * mu_p) * eA * (ni * dr - nr * di) / (dr * dr + di * di)
            gi[offs] *= 0.5
            out[sl] = h[sl] / np.pi * np.add.reduceat(gi, offs)
            start_pt = stop_pt
            continue
        ls = lr + 1j * th
        s = mu_p * (1.0 - u * u) + 2j * mu_p * u
        zp = z[sl][pt]
        with np.errstate(over="ignore", invalid="ignore"):
            if gamma == 1:
                g = np.exp(s + ag_b * ls) / (np.exp(alpha * ls) - zp)
            else:
                g = np.exp(s + ag_b * ls - gamma * np.log(np.exp(alpha * ls) - zp))
        g *= (2.0 * mu_p) * (1j - u)  # ds/du = 2 i mu (1 + i u)
        if real:
            g[offs] *= 0.5
            sums = np.add.reduceat(g.imag, offs)
            out[sl] = h[sl] / np.pi * sums
        else:
            sums = np.add.reduceat(g, offs)
            out[sl] = h[sl] * sums / (2j * np.pi)
        start_pt = stop_pt
    return out


def _opc(z: np.ndarray, alpha: float, beta: float, gamma: float, enclose_all: bool = False) -> np.ndarray:
    mu, h, N, res = _opc_parameters(z, alpha, beta, gamma, enclose_all)
    out = np.array(res, dtype=complex)
    real = z.imag == 0
    for mask, is_real in ((real, True), (~real, False)):
        if mask.any():
            idx = np.nonzero(mask)[0]
            out[idx] += _opc_sum(z[idx], alpha, beta, gamma, mu[idx], h[idx], N[idx], is_real)
    return out


# ----------------------------------------------------------------------------- one parameter set


def _ml_group(z: np.ndarray, alpha: float, beta: float, gamma: float) -> np.ndarray:
    """E^gamma_{alpha,beta} at the complex points z (1-d) for one parameter set."""
    out = np.empty(z.size, dtype=complex)
    if z.size == 0:
        return out
    if z.size > _CHUNK_POINTS:  # bounded temporaries (the asymptotic bound table is n x 65)
        for i in range(0, z.size, _CHUNK_POINTS):
            out[i : i + _CHUNK_POINTS] = _ml_group(z[i : i + _CHUNK_POINTS], alpha, beta, gamma)
        return out
    if gamma != 1 and float(gamma).is_integer():
        m = int(gamma) - 1  # E^{m+1}_{a,b}(z) = (1/m!) d^m/dz^m E_{a,b-a m}(z)
        return _derivative_group(z, alpha, beta - alpha * m, m) / math.factorial(m)
    absz = np.abs(z)
    with np.errstate(divide="ignore", over="ignore", under="ignore"):
        R = np.exp(np.log(absz) / alpha)
    todo = np.ones(z.size, dtype=bool)
    ser = (R <= _SERIES_R) & (absz <= _series_reach(alpha, beta, gamma))
    if ser.any():
        zs = z[ser]
        out[ser] = (
            _series(zs.real, alpha, beta, gamma) if np.all(zs.imag == 0) else _series(zs, alpha, beta, gamma)
        )
        todo &= ~ser
    if gamma == 1:
        cand = todo & (R >= _ASYM_R)
        if cand.any():
            idx = np.nonzero(cand)[0]
            ok, Mi = _asymptotic_mask(z[idx], alpha, beta)
            if ok.any():
                out[idx[ok]] = _asymptotic(z[idx[ok]], alpha, beta, Mi[ok])
                todo[idx[ok]] = False
    else:
        rest = z[todo]
        if rest.size and (alpha >= 1 or np.any(np.abs(np.angle(rest)) <= alpha * np.pi)):
            raise ValueError(
                "gamma: a non-integer gamma != 1 is supported only where the power series converges "
                f"within 4000 terms (here |z| <= {_series_reach(alpha, beta, gamma):.6g}), or for "
                f"0 < alpha < 1 with |arg z| > alpha*pi (got alpha={alpha:g}, gamma={gamma:g})"
            )
    if todo.any():
        out[todo] = _opc(z[todo], alpha, beta, gamma)
    return out


# ----------------------------------------------------------------------------- derivative


def _derivative_coefficients(alpha: float, beta: float, k: int) -> np.ndarray:
    """c_j with d^k/dz^k E_{a,b}(z) = z^-k sum_{j=0}^k c_j E_{a,b-j}(z).

    From d/dz E_{a,b}(z) = (E_{a,b-1}(z) - (b-1) E_{a,b}(z)) / (a z).
    """
    c = np.zeros(k + 1)
    c[0] = 1.0
    for m in range(k):
        new = np.zeros(k + 1)
        for j in range(m + 1):
            new[j] += c[j] * (-m - (beta - j - 1.0) / alpha)
            new[j + 1] += c[j] / alpha
        c = new
    return c


def _derivative_group(z: np.ndarray, alpha: float, beta: float, k: int) -> np.ndarray:
    """d^k/dz^k E_{alpha,beta} = k! E^{k+1}_{alpha,beta+alpha k}: series, contour, recurrence."""
    out = np.empty(z.size, dtype=complex)
    if k == 0:
        return _ml_group(z, alpha, beta, 1.0)
    absz = np.abs(z)
    with np.errstate(divide="ignore", over="ignore", under="ignore"):
        R = np.exp(np.log(absz) / alpha)
    ser = (R <= _SERIES_R) & (absz <= _series_reach(alpha, beta, 1.0, k))
    if ser.any():
        zs = z[ser]
        K = _series_terms(float(np.max(np.abs(zs))), alpha, beta, 1.0, k_extra=k)
        n = np.arange(K, dtype=float)
        c = poch(n + 1.0, k) * rgamma(alpha * (n + k) + beta)
        out[ser] = _horner(zs.real, c) if np.all(zs.imag == 0) else _horner(zs, c)
    rest = ~ser
    if rest.any():
        zr = z[rest]
        c = _derivative_coefficients(alpha, beta, k)
        acc = np.zeros(zr.size, dtype=complex)
        size = np.zeros(zr.size)
        for j in range(k + 1):
            if c[j] != 0:
                ej = c[j] * _ml_group(zr, alpha, beta - j, 1.0)
                acc += ej
                size += np.abs(ej)
        with np.errstate(invalid="ignore", over="ignore"):
            val = acc / zr**k
            est = 4 * np.finfo(float).eps * size / np.abs(zr) ** k  # round-off of the combination
        out[rest] = val
        # where the combination cancels (|z| ~ 1), the contour right of all poles (of order
        # k+1) instead, if they lie close to the origin (e^mu amplifies its round-off)
        bad = (est > 2.5e-15 * (1.0 + np.abs(val))) & (np.abs(zr) < _DERIV_CONTOUR_Z)
        if bad.any():
            ps, pl, pv = _poles(zr[bad], alpha, closed=True)
            phimax = np.max(np.where(pv, np.abs(ps) * np.cos(pl.imag / 2) ** 2, 0.0), axis=1)
            use = np.nonzero(bad)[0][phimax <= _DERIV_CONTOUR_PHI]
            if use.size:
                idx = np.nonzero(rest)[0][use]
                out[idx] = math.factorial(k) * _opc(
                    z[idx], alpha, beta + alpha * k, float(k + 1), enclose_all=True
                )
    return out


_DERIV_CONTOUR_Z = 4.0  # below this |z| the recurrence's z^-k amplifies round-off
_DERIV_CONTOUR_PHI = 3.0  # enclose poles only this far right: e^mu amplifies round-off


# ----------------------------------------------------------------------------- public API


def _finish(out: np.ndarray, shape: tuple[int, ...], complex_in: bool) -> MLValue:
    if np.isnan(out.real).any() or (complex_in and np.isnan(out.imag).any()):
        raise FloatingPointError("Mittag-Leffler evaluation produced nan (overflow of e^(z^(1/alpha))?)")
    res = out.reshape(shape)
    if not complex_in:
        res = res.real.copy()
    return res[()] if res.ndim == 0 else res


def mittag_leffler(
    z: npt.ArrayLike, alpha: npt.ArrayLike, beta: npt.ArrayLike = 1.0, gamma: npt.ArrayLike = 1.0
) -> MLValue:
    r"""Mittag-Leffler function :math:`E^{\gamma}_{\alpha,\beta}(z)`, broadcast over all four arguments.

    .. math::

        E^{\gamma}_{\alpha,\beta}(z) = \sum_{k=0}^{\infty}
            \frac{(\gamma)_k\, z^k}{k!\, \Gamma(\alpha k + \beta)}

    Method: power series for small :math:`|z|^{1/\alpha}`, the asymptotic expansion (with a
    remainder bound) for large, and otherwise Garrappa's (2015) optimal parabolic contour
    inversion of the Laplace transform with residues.

    Parameters
    ----------
    z : array_like, real or complex
        Argument(s); finite.
    alpha : array_like, real
        Order :math:`\alpha > 0`.
    beta : array_like, real, optional
        Second parameter :math:`\beta` (any finite real), default 1.
    gamma : array_like, real, optional
        Prabhakar parameter :math:`\gamma > 0`, default 1 (see the notes for
        :math:`\gamma \ne 1`).

    Returns
    -------
    float or complex or ndarray
        :math:`E^{\gamma}_{\alpha,\beta}(z)` with the broadcast shape of the arguments. Real
        ``z`` gives a real result (a ``numpy.float64`` scalar for scalar input), complex ``z``
        a complex one. Overflow (``|E| > 1.8e308``) gives ``inf``.

    Raises
    ------
    ValueError
        If ``z`` is not numeric or not finite; if ``alpha`` or ``gamma`` is not a finite real
        ``> 0`` or ``beta`` not a finite real; if ``gamma`` is a non-integer other than 1
        outside the region where it is supported (see the notes).
    FloatingPointError
        If the evaluation produced NaN (overflow inside the contour sum), or no admissible
        integration contour was found.

    Notes
    -----
    Accuracy, measured against the mpmath reference (``python -m
    fode.verification.ml_accuracy``: 7824 points, :math:`\alpha \in [0.1, 1.9]`,
    :math:`\beta \in [0.1, 3]`, :math:`|z| \le 100`, 12 arguments of ``z`` and the real axis):
    :math:`|E - E_\mathrm{ref}| \le 10^{-14} (1 + |E|)` wherever ``E`` does not grow or
    oscillate exponentially, in particular on the whole negative real axis. Where it does
    (:math:`|\arg z| \le \alpha\pi/2` and near it: :math:`E \sim \exp(z^{1/\alpha})/\alpha`),
    the error is bounded by :math:`8 \varepsilon |z E'(z)| / (1 + |E|)`, 8 round-off units
    times the condition number of ``E``, which is about :math:`|z|^{1/\alpha}/\alpha` and limits
    every float64 evaluation (measured: at most 0.6 of that bound; e.g. 8e-13 at
    :math:`\alpha = 0.65, |z| = 100`, 6e-8 at :math:`\alpha = 0.25, |z| = 100` where
    :math:`|z|^{1/\alpha} = 10^8`). :math:`\alpha > 2` works the same way (spot checks up to
    :math:`\alpha = 5`: within 5e-14). Small orders: the power series is used only where it
    converges within 4000 terms (for :math:`\alpha = 10^{-4}` up to :math:`|z| \approx 0.99`),
    the contour beyond; on the negative real axis near :math:`z = -1` (:math:`0.5 \le -z \le 2`,
    :math:`10^{-6} \le \alpha \le 0.1`) within 1e-14 of an mpmath quadrature of the integral
    representation (``tests/test_mittag_leffler_small_order.py``).

    :math:`\gamma \ne 1` (Prabhakar): integer :math:`\gamma` anywhere, through
    :math:`E^{m+1}_{a,b}(z) = \frac{1}{m!} \frac{d^m}{dz^m} E_{a,b-am}(z)` (accuracy as for
    the derivative); non-integer :math:`\gamma` only for :math:`|z|^{1/\alpha} \le 1`
    (series) or for :math:`0 < \alpha < 1` and :math:`|\arg z| > \alpha\pi` (where the Laplace
    transform has no branch point off the negative axis, as in Garrappa 2015; measured within
    1e-14 there); elsewhere a ValueError.

    Examples
    --------
    Closed forms: :math:`E_1(z) = e^z`, :math:`E_2(-x^2) = \cos x`,
    :math:`E_{1/2}(-x) = e^{x^2} \operatorname{erfc}(x)` and
    :math:`E^{2}_{1,1}(z) = (1 + z) e^z`:

    >>> import math
    >>> from fode.special.mittag_leffler import mittag_leffler
    >>> print(f"{mittag_leffler(1.0, 1.0):.12f}  {math.e:.12f}")
    2.718281828459  2.718281828459
    >>> print(f"{mittag_leffler(-1.0, 2.0):.12f}  {math.cos(1.0):.12f}")
    0.540302305868  0.540302305868
    >>> print(f"{mittag_leffler(-1.0, 0.5):.12f}  {math.e * math.erfc(1.0):.12f}")
    0.427583576156  0.427583576156
    >>> print(f"{mittag_leffler(1.0, 1.0, gamma=2.0):.12f}  {2 * math.e:.12f}")
    5.436563656918  5.436563656918

    Arrays broadcast; complex input gives complex output (:math:`E_1(i\pi) = -1`):

    >>> import numpy as np
    >>> print(np.round(mittag_leffler(np.array([0.0, -1.0, -2.0]), 0.5), 6))
    [1.       0.427584 0.255396]
    >>> w = mittag_leffler(1j * np.pi, 1.0)
    >>> print(f"{w.real:.12f} {abs(w.imag) < 1e-14}")
    -1.000000000000 True

    Invalid parameters raise a ValueError naming them:

    >>> mittag_leffler(1.0, 0.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    ValueError: alpha must be > 0, got ...0.0...
    """
    zarr = _z_array(z)
    a = _real_param("alpha", alpha, 0.0)
    b = _real_param("beta", beta)
    g = _real_param("gamma", gamma, 0.0)
    complex_in = zarr.dtype.kind == "c"
    zb, ab, bb, gb = np.broadcast_arrays(zarr.astype(complex), a, b, g)
    shape = zb.shape
    zf = zb.ravel()
    out = np.empty(zf.size, dtype=complex)
    for key, idx in _groups(ab, bb, gb):
        if key is None:
            break
        out[idx] = _ml_group(zf[idx], *key)
    return _finish(out, shape, complex_in)


def mittag_leffler_derivative(
    z: npt.ArrayLike, alpha: npt.ArrayLike, beta: npt.ArrayLike = 1.0, k: int = 1
) -> MLValue:
    r"""k-th derivative :math:`\frac{d^k}{dz^k} E_{\alpha,\beta}(z) = k!\, E^{k+1}_{\alpha,\beta+\alpha k}(z)`.

    Power series :math:`\sum_n (n+1)\cdots(n+k)\, z^n / \Gamma(\alpha (n+k) + \beta)` where
    :math:`|z|^{1/\alpha} \le 1`; elsewhere :math:`z^{-k} \sum_j c_j E_{\alpha,\beta-j}(z)`,
    from :math:`\frac{d}{dz} E_{a,b} = (E_{a,b-1} - (b-1) E_{a,b})/(a z)`, except where that
    combination cancels (:math:`|z| < 4`, estimated round-off > 2.5e-15) and the poles lie left
    of the parabola through 3: there the OPC contour for :math:`k!\, E^{k+1}_{a,b+ak}` right of
    all poles (of order :math:`k+1`).

    Parameters
    ----------
    z : array_like, real or complex
        Argument(s); finite.
    alpha : array_like, real
        Order :math:`\alpha > 0`.
    beta : array_like, real, optional
        Second parameter :math:`\beta`, default 1.
    k : int, optional
        Order of the derivative, an integer ``>= 0`` (default 1; ``k = 0`` gives
        :math:`E_{\alpha,\beta}` itself).

    Returns
    -------
    float or complex or ndarray
        The derivative, with the broadcast shape of ``z``, ``alpha``, ``beta``; real for real
        ``z``, complex for complex ``z``.

    Raises
    ------
    ValueError
        If ``k`` is not an integer ``>= 0`` (``bool`` is refused), ``z`` is not finite and
        numeric, ``alpha`` is not a finite real ``> 0`` or ``beta`` not a finite real.
    FloatingPointError
        If the evaluation produced NaN.

    Notes
    -----
    Measured against :math:`k!\, E^{k+1}` from the mpmath series: scaled error < 3e-13 for
    :math:`\alpha \in [0.1, 1.9]`, :math:`k \le 3`, worst near :math:`|z| \sim 1`-2
    (``tests/test_mittag_leffler.py``). For the contact release:
    :math:`\frac{d}{ds}[s E_{g,2}(-s^g)] = E_{g,2}(z) + g z E'_{g,2}(z) = E_{g,1}(z)`,
    :math:`z = -s^g`.

    Examples
    --------
    :math:`\frac{d}{dz} e^z = e^z` and, from :math:`E_2(z) = \cos\sqrt{-z}` for
    :math:`z < 0`, :math:`E_2'(-1) = \sin(1)/2`:

    >>> import math
    >>> from fode.special.mittag_leffler import mittag_leffler_derivative
    >>> print(f"{mittag_leffler_derivative(0.5, 1.0):.12f}  {math.exp(0.5):.12f}")
    1.648721270700  1.648721270700
    >>> print(f"{mittag_leffler_derivative(0.5, 1.0, k=2):.12f}")
    1.648721270700
    >>> print(f"{mittag_leffler_derivative(-1.0, 2.0):.12f}  {math.sin(1.0) / 2:.12f}")
    0.420735492404  0.420735492404

    The contact-release identity at :math:`g = 1.5`, :math:`s = 1.2`, :math:`z = -s^g`
    (the value checked against the mpmath series of :math:`E_{1.5}(z)`):

    >>> from fode.special.mittag_leffler import mittag_leffler
    >>> g, z = 1.5, -(1.2 ** 1.5)
    >>> lhs = mittag_leffler(z, g, 2.0) + g * z * mittag_leffler_derivative(z, g, 2.0)
    >>> print(f"{lhs:.10f}  {mittag_leffler(z, g):.10f}")
    0.2596223141  0.2596223141

    >>> mittag_leffler_derivative(1.0, 0.5, k=-1)
    Traceback (most recent call last):
        ...
    ValueError: k must be an integer >= 0, got -1
    """
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise ValueError(f"k must be an integer >= 0, got {k!r}")
    k = int(k)
    zarr = _z_array(z)
    a = _real_param("alpha", alpha, 0.0)
    b = _real_param("beta", beta)
    complex_in = zarr.dtype.kind == "c"
    zb, ab, bb = np.broadcast_arrays(zarr.astype(complex), a, b)
    shape = zb.shape
    zf = zb.ravel()
    out = np.empty(zf.size, dtype=complex)
    for key, idx in _groups(ab, bb):
        if key is None:
            break
        out[idx] = _derivative_group(zf[idx], key[0], key[1], k)
    return _finish(out, shape, complex_in)
