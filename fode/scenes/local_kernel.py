"""Quiet steps of the local-event engine, compiled: the optional ``fast`` extra (numba).

A *quiet* step of :class:`fode.scenes.local_events.LocalEventEngine` is one with no contact
onset or release: the engine's pece step over the active contacts (Heun for x, v and the
contact work ``W``, predictor at ``x + h v``, ``v + h a``), the forces and accelerations at the
new state, the running maximum overlap, the gaps of the listed pairs, and the engine's test that
no event is possible (no free listed gap below 0 or turned towards contact, no contact past its
release overlap). :func:`_quiet_steps` takes such steps one after another in one compiled loop,
with the same arithmetic in the same order as the engine's numpy step, and stops *before*
committing a step that

* may have an event (the engine then takes that step itself, numpy, and handles its events),
* is not finite (the engine retakes it and reports),
* would need the neighbour list rebuilt first, or would be the run's last (shortened) step;

and after a step the engine must record (``record_every``), or after ``max_n`` steps.

Scope: numba importable and not switched off (``FODE_NO_NUMBA``, as the solver kernels of
:mod:`fode.solvers.kernels`; else :func:`quiet_stepper` returns ``None`` and the engine takes
every step by numpy), and active contacts whose laws are of the exact types
:class:`~fode.contact.laws.LinearSpringDashpot`, :class:`~fode.contact.laws.KuwabaraKono`,
:class:`~fode.contact.laws.WaltonBraun` (its running maximum overlap updated as the engine does,
with the peak of the step's cubic Hermite where the overlap turned) or
:class:`~fode.contact.laws.Fractional` (other laws: numpy steps). Fractional contacts carry
memory: while one has a memory column, a call takes one step, with the known part of the memory
and the new interval's weights from :meth:`fode.solvers.history.memory.CaputoMemory.known` (the
same predictor-corrector: ``w~_P = K + cP f_n``, ``w~ = K + cL f_n + cR f_P``, ``w = c(t) +
w~``), and the engine's memory takes the step's node after it (``push``, then
``flush_pending``) as after its numpy step; without columns, many steps per call, each node
pushed after.
``quiet_steps_kernel.py`` runs the same source as plain Python: the reference of the tests.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.special import gamma as _gamma

from fode.contact.laws import ContactLaw, Fractional, KuwabaraKono, LinearSpringDashpot, WaltonBraun
from fode.solvers.kernels.jit import Kernel, numba_enabled

__all__ = ["QuietStepper", "law_code", "quiet_stepper"]

#: force codes of the kernel: ``P = c zdot + k z``, Kuwabara-Kono's
#: ``P = sign(z) |z|^(1/2) (c zdot + k |z|)``, the fractional law's ``P = K w`` (``k``: K), and
#: Walton-Braun's (``c``: k_unload; its running maximum overlap kept by the kernel)
LINEAR, KUWABARA_KONO, MEMORY, WALTON_BRAUN = 0, 1, 2, 3
#: most steps of one call (the engine checks interrupts and updates its progress in between)
MAX_BATCH = 4096
#: after 2, 3, 4, ... calls in a row that took no step (an event in their first), the next 1, 3,
#: 7, ... steps (at most this many) are the numpy steps' (the same steps: a scene with events in
#: every step spends few compiled steps in vain)
MAX_BACKOFF = 63


def law_code(law: ContactLaw) -> tuple[int, float, float] | None:
    """``(code, k, c)`` of a law the kernel computes with the numpy law's own arithmetic, or
    ``None``. A fractional law of order 0 (``k z + 0 zdot``) or 1 (``c zdot + 0 z``) is the
    linear law with ``c = 0`` or ``k = 0``: the same floating-point values; of an order in
    between, ``K w`` with ``K`` its stiffness factor."""
    kind = type(law)
    if kind is LinearSpringDashpot:
        return LINEAR, float(law.k), float(law.c)  # type: ignore[attr-defined]
    if kind is WaltonBraun:
        return WALTON_BRAUN, float(law.k), float(law.k_unload)  # type: ignore[attr-defined]
    if kind is KuwabaraKono:
        return KUWABARA_KONO, float(law.k), float(law.c)  # type: ignore[attr-defined]
    if kind is Fractional and not callable(law.alpha):  # type: ignore[attr-defined]
        alpha = float(law.alpha)  # type: ignore[attr-defined]
        if alpha == 0.0:
            return LINEAR, float(law.k), 0.0  # type: ignore[attr-defined]
        if alpha == 1.0:
            return LINEAR, 0.0, float(law.c)  # type: ignore[attr-defined]
        return MEMORY, float(law.stiffness_factor), 0.0  # type: ignore[attr-defined]
    return None


# --------------------------------------------------------------------------- the kernel
def _along_normal(x, v, i, normals, c):
    """``(x_i . n_c, v_i . n_c)``: particle ``i``'s position and velocity along the normal
    ``normals[c]`` of a plate (on a line: one product each)."""
    d = x.shape[1]
    if d == 1:
        return x[i, 0] * normals[c, 0], v[i, 0] * normals[c, 0]
    s = 0.0
    r = 0.0
    for a in range(d):
        s += x[i, a] * normals[c, a]
        r += v[i, a] * normals[c, a]
    return s, r


#: inlined into :func:`_geometry` and :func:`_gaps` (found there as a kernel by its name)
_along_normal_kernel = Kernel(
    _along_normal, lambda t: t.UniTuple(t.float64, 2)(*_types(t, "FFnFn")), inline=True
)


def _geometry(x, v, pp, pp_i, pp_j, rsum, pw, pw_i, pw_n, pw_off, z, zd, nv):
    """Overlap ``z``, rate ``zd`` and unit normal ``nv`` of the contacts, as
    ``LocalEventEngine.geometry`` (on a line: the signs and absolute values of its 1-D path)."""
    d = x.shape[1]
    for c in range(pp.size):
        k, i, j = pp[c], pp_i[c], pp_j[c]
        if d == 1:
            dx = x[j, 0] - x[i, 0]
            e = 1.0 if dx > 0.0 else (-1.0 if dx < 0.0 else 0.0)
            z[k] = rsum[c] - abs(dx)
            zd[k] = -((v[j, 0] - v[i, 0]) * e)
            nv[k, 0] = e
        else:
            s = 0.0
            for a in range(d):
                s += (x[j, a] - x[i, a]) * (x[j, a] - x[i, a])
            dist = math.sqrt(s)
            r = 0.0
            for a in range(d):
                e = (x[j, a] - x[i, a]) / dist
                nv[k, a] = e
                r += (v[j, a] - v[i, a]) * e
            z[k] = rsum[c] - dist
            zd[k] = -r
    for c in range(pw.size):
        k = pw[c]
        s, r = _along_normal(x, v, pw_i[c], pw_n, c)
        z[k] = pw_off[c] - s
        zd[k] = -r
        for a in range(d):
            nv[k, a] = pw_n[c, a]


def _forces(z, zd, w, zmax, code, lk, lc, P):
    """The contact forces ``P`` of the codes of :func:`law_code` (``w``: the memory variables,
    ``zmax``: the running maximum overlaps before the step)."""
    for k in range(z.size):
        if code[k] == 0:
            P[k] = lc[k] * zd[k] + lk[k] * z[k]
        elif code[k] == 2:
            P[k] = lk[k] * w[k]
        elif code[k] == 3:
            unload = max(lc[k] * (z[k] - zmax[k] * (1.0 - lk[k] / lc[k])), 0.0)
            P[k] = lk[k] * z[k] if z[k] >= zmax[k] else unload
        else:
            az = abs(z[k])
            sg = 1.0 if z[k] > 0.0 else (-1.0 if z[k] < 0.0 else 0.0)
            P[k] = sg * math.sqrt(az) * (lc[k] * zd[k] + lk[k] * az)


def _peak(z0, zd0, z1, zd1, h):
    """The largest overlap on the step's cubic Hermite of a contact whose overlap turned in it,
    as ``LocalEventEngine._peak`` (the interior minimum of the gap's cubic, by the stable
    quadratic formula of ``_cubic_argmin``; none: the step's end)."""
    g0, d0, g1, d1 = -z0, -zd0, -z1, -zd1
    a = 6 * g0 + 3 * h * d0 - 6 * g1 + 3 * h * d1
    b = -6 * g0 - 4 * h * d0 + 6 * g1 - 2 * h * d1
    c = h * d0
    disc = math.sqrt(max(b * b - 4 * a * c, 0.0))
    q = -0.5 * (b + (disc if b >= 0 else -disc))
    u = math.inf
    for num, den in ((q, a), (c, q)):
        if den != 0.0:
            cand = num / den
            if math.isfinite(cand) and 0.0 <= cand <= 1.0 and 2 * a * cand + b > 0:
                u = min(u, cand)
    if not math.isfinite(u):
        u = 1.0
    u2 = u * u
    u3 = u2 * u
    val = (
        (2 * u3 - 3 * u2 + 1) * g0 + (u3 - 2 * u2 + u) * h * d0 + (-2 * u3 + 3 * u2) * g1 + (u3 - u2) * h * d1
    )
    return -val


def _accelerations(P, nv, pp, pp_i, pp_j, pw, pw_i, inv_m, grav, F, acc):
    """Gravity plus the pair forces per unit mass, summed in the order of the engine's one
    scatter (``+P e`` on j for the particle pairs, then ``-P e`` on i, then ``+P n`` on the
    plates' beads)."""
    n, d = acc.shape
    F[:, :] = 0.0
    for c in range(pp.size):
        k = pp[c]
        for a in range(d):
            F[pp_j[c], a] += P[k] * nv[k, a]
    for c in range(pp.size):
        k = pp[c]
        for a in range(d):
            F[pp_i[c], a] += -P[k] * nv[k, a]
    for c in range(pw.size):
        k = pw[c]
        for a in range(d):
            F[pw_i[c], a] += P[k] * nv[k, a]
    for b in range(n):
        for a in range(d):
            acc[b, a] = F[b, a] * inv_m[b] + grav[a]


def _memory(t, wt, ccol, partial, pA, pB, pb, pts, pt1, pg1, pg2, w):
    """``w = c(t) + w~`` of every contact, as ``LocalEventEngine.memory_now``: ``w~`` the value
    ``wt`` of its memory column (none: 0) and ``c(t)`` the first partial interval's memory
    (:func:`fode.scenes.local_events.partial_interval_memory`) of the contacts ``partial``, from
    their terms ``pA, pB, pb, pts, pt1`` (A, B, the order b, t*, t1) and ``pg1, pg2 = Gamma(b+1),
    Gamma(b+2)``, one entry per partial contact."""
    for k in range(w.size):
        w[k] = wt[ccol[k]] if ccol[k] >= 0 else 0.0
    for c in range(partial.size):
        k = partial[c]
        b = pb[c]
        p, q = t - pts[c], t - pt1[c]
        pw, qw = p**b, q**b
        w[k] = w[k] + ((pA[c] + pB[c] * p) * (pw - qw) / pg1[c] - pB[c] * b * (pw * p - qw * q) / pg2[c])


def _column_values(f, ccol, out):
    """Per memory column: the value ``f`` of its contact."""
    out[:] = 0.0
    for k in range(f.size):
        if ccol[k] >= 0:
            out[ccol[k]] = f[k]


def _gaps(x, v, li, lj, l_rsum, qi, q_n, q_off, g, gd):
    """Gaps ``g`` and gap rates ``gd`` of the listed pairs (particle pairs, then plates), as
    ``LocalEventEngine.pair_gaps``."""
    d = x.shape[1]
    nl = li.size
    for c in range(nl):
        i, j = li[c], lj[c]
        if d == 1:
            dx = x[j, 0] - x[i, 0]
            e = 1.0 if dx > 0.0 else (-1.0 if dx < 0.0 else 0.0)
            g[c] = abs(dx) - l_rsum[c]
            gd[c] = e * (v[j, 0] - v[i, 0])
        else:
            s = 0.0
            r = 0.0
            for a in range(d):
                s += (x[j, a] - x[i, a]) * (x[j, a] - x[i, a])
                r += (v[j, a] - v[i, a]) * (x[j, a] - x[i, a])
            dist = math.sqrt(s)
            g[c] = dist - l_rsum[c]
            gd[c] = r / dist
    for c in range(qi.size):
        s, r = _along_normal(x, v, qi[c], q_n, c)
        g[nl + c] = s - q_off[c]
        gd[nl + c] = r


def _quiet_steps(
    x, v, acc, W, z, zd, P, nv, zmax, lg, lgd,
    pp, pp_i, pp_j, rsum, pw, pw_i, pw_n, pw_off, code, lk, lc, eps,
    ccol, wt, Kn, cP, cL, cR, partial, pA, pB, pb, pts, pt1, gm1, gm2, wtot,
    li, lj, l_rsum, qi, q_n, q_off, lactive,
    inv_m, grav, x_build, skin, h, t, t_end, max_n, nsteps, record_every,
):  # fmt: skip
    """Quiet steps of length ``h`` from ``t`` (see the module doc); the state arrays are updated
    in place after each step that is taken. Returns ``(steps taken, t)``.

    The memory columns: ``wt`` (w~ now, updated), ``Kn, cP, cL, cR`` the known part and the new
    interval's weights of the step (``CaputoMemory.known``): with columns, one step only (the
    memory takes its new node between steps)."""
    n, d = x.shape
    nc = z.size
    nlist = lg.size
    x1, v1, acc1, F = np.empty((n, d)), np.empty((n, d)), np.empty((n, d)), np.empty((n, d))
    xP, vP, accP, nvP = np.empty((n, d)), np.empty((n, d)), np.empty((n, d)), np.empty((nc, d))
    zP, zdP, PP = np.empty(nc), np.empty(nc), np.empty(nc)
    z1, zd1, P1, nv1 = np.empty(nc), np.empty(nc), np.empty(nc), np.empty((nc, d))
    g1, gd1 = np.empty(nlist), np.empty(nlist)
    ncols = wt.size
    fm, fmP, wtP, wt1 = np.empty(ncols), np.empty(ncols), np.empty(ncols), np.empty(ncols)
    wP, w1 = np.empty(nc), np.empty(nc)
    if ncols:
        max_n = min(max_n, 1)
    root_d = math.sqrt(d)
    hh = 0.5 * h
    taken = 0
    while taken < max_n:
        T = t + h
        if not t < t_end * (1 - 1e-14) or not T < t_end * (1 - 1e-14):
            break  # (the run's last step is the engine's)
        if taken:  # (the engine checked the list before the first step)
            disp, vmax, amax = 0.0, 0.0, 0.0
            for b in range(n):
                for a in range(d):
                    disp = max(disp, abs(x[b, a] - x_build[b, a]))
                    vmax = max(vmax, abs(v[b, a]))
                    amax = max(amax, abs(acc[b, a]))
            if root_d * disp + h * (root_d * vmax) + 0.5 * h * h * (root_d * amax) >= 0.5 * skin:
                break
        # predictor, forces there, Heun
        for b in range(n):
            for a in range(d):
                xP[b, a] = x[b, a] + h * v[b, a]
                vP[b, a] = v[b, a] + h * acc[b, a]
        _column_values(zd, ccol, fm)
        for c in range(ncols):
            wtP[c] = Kn[c] + cP[c] * fm[c]
        _geometry(xP, vP, pp, pp_i, pp_j, rsum, pw, pw_i, pw_n, pw_off, zP, zdP, nvP)
        _memory(T, wtP, ccol, partial, pA, pB, pb, pts, pt1, gm1, gm2, wP)
        _forces(zP, zdP, wP, zmax, code, lk, lc, PP)
        _accelerations(PP, nvP, pp, pp_i, pp_j, pw, pw_i, inv_m, grav, F, accP)
        finite = True
        for b in range(n):
            for a in range(d):
                x1[b, a] = x[b, a] + hh * (v[b, a] + vP[b, a])
                v1[b, a] = v[b, a] + hh * (acc[b, a] + accP[b, a])
                if not (math.isfinite(x1[b, a]) and math.isfinite(v1[b, a])):
                    finite = False
        if not finite:
            break
        # the new state: its contacts, gaps, and the engine's test for an event
        _geometry(x1, v1, pp, pp_i, pp_j, rsum, pw, pw_i, pw_n, pw_off, z1, zd1, nv1)
        _gaps(x1, v1, li, lj, l_rsum, qi, q_n, q_off, g1, gd1)
        event = False
        for c in range(nlist):
            if not lactive[c] and (g1[c] < 0.0 or (lgd[c] < 0.0 and gd1[c] > 0.0)):
                event = True
        for k in range(nc):
            if z1[k] < -eps[k]:
                event = True
        if event:
            break
        _column_values(zdP, ccol, fmP)
        for c in range(ncols):
            wt1[c] = Kn[c] + cL[c] * fm[c] + cR[c] * fmP[c]
        _memory(T, wt1, ccol, partial, pA, pB, pb, pts, pt1, gm1, gm2, w1)
        _forces(z1, zd1, w1, zmax, code, lk, lc, P1)
        _accelerations(P1, nv1, pp, pp_i, pp_j, pw, pw_i, inv_m, grav, F, acc1)
        # commit
        for k in range(nc):
            W[k] = W[k] + hh * (P[k] * zd[k] + PP[k] * zdP[k])
            zmax[k] = max(zmax[k], z1[k])
            if code[k] == 3 and zd[k] > 0 and zd1[k] <= 0:  # (Walton-Braun: the step's peak)
                zmax[k] = max(zmax[k], _peak(z[k], zd[k], z1[k], zd1[k], h))
            z[k], zd[k], P[k], wtot[k] = z1[k], zd1[k], P1[k], w1[k]
            for a in range(d):
                nv[k, a] = nv1[k, a]
        x[:, :] = x1
        v[:, :] = v1
        acc[:, :] = acc1
        lg[:] = g1
        lgd[:] = gd1
        wt[:] = wt1
        t = T
        taken += 1
        if (nsteps + taken) % record_every == 0:
            break
    return taken, t


def _types(types: Any, spec: str) -> list[Any]:
    """numba argument types, one letter each: ``F`` float64[:, ::1], ``f`` float64[::1],
    ``i`` int64[::1], ``b`` boolean[::1], ``s`` a float64 scalar, ``n`` an int64 scalar."""
    table = {
        "F": types.float64[:, ::1],
        "f": types.float64[::1],
        "i": types.int64[::1],
        "b": types.boolean[::1],
        "s": types.float64,
        "n": types.int64,
    }
    return [table[code] for code in spec]


def _void(spec: str) -> Any:
    return lambda types: types.void(*_types(types, spec))


#: the arguments of _quiet_steps, by line of its signature
_QUIET_ARGS = "FFFffffFfff" + "iiifiiFfifff" + "ifffffiffffffff" + "iifiFfb" + "ffFssssnnn"

_SUBKERNELS = {
    "_geometry": Kernel(_geometry, _void("FFiiifiiFfffF")),
    "_forces": Kernel(_forces, _void("ffffifff")),
    "_peak": Kernel(_peak, lambda t: t.float64(*[t.float64] * 5)),
    "_memory": Kernel(_memory, _void("sfiiffffffff")),
    "_column_values": Kernel(_column_values, _void("fif")),
    "_accelerations": Kernel(_accelerations, _void("fFiiiiiffFF")),
    "_gaps": Kernel(_gaps, _void("FFiifiFfff")),
}

quiet_steps_kernel = Kernel(
    _quiet_steps,
    lambda types: types.Tuple((types.int64, types.float64))(*_types(types, _QUIET_ARGS)),
    calls=_SUBKERNELS,
)


# --------------------------------------------------------------------------- the engine's hook
def _as_type(a: Any, code: str) -> Any:
    """``a`` as the kernel argument of type ``code`` (:func:`_types`)."""
    if code == "s":
        return float(a)
    if code == "n":
        return int(a)
    dtype = {"F": np.float64, "f": np.float64, "i": np.int64, "b": np.bool_}[code]
    return np.ascontiguousarray(a, dtype=dtype)


def _per_column(a: Any, ncols: int) -> np.ndarray:
    """A float64 array of ``ncols`` from a per-column array or one value for all."""
    if isinstance(a, np.ndarray) and a.shape == (ncols,) and a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    return np.full(ncols, a, dtype=float) if np.ndim(a) == 0 else np.array(a, dtype=float)


class QuietStepper:
    """The compiled quiet steps of one :class:`~fode.scenes.local_events.LocalEventEngine`.

    ``advance(t_end)`` takes as many quiet steps as it may (none when the next step may have an
    event) and returns how many; ``compiled=False`` runs the kernel's source as plain Python
    (the reference of the tests)."""

    def __init__(self, engine: Any, compiled: bool = True) -> None:
        self.e = engine
        self.run = quiet_steps_kernel.compiled() if compiled else quiet_steps_kernel.py
        self._laws_of: Any = None  # (the contacts' law groups the law arrays below are for)
        self._skip = self._backoff = 0  # (steps left to the numpy steps after a refused call)

    def _law_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(code, k, c)`` per active contact, or None when some contact's law is not the
        kernel's (:func:`law_code`) or carries a memory variable (its steps are numpy's)."""
        e = self.e
        key = (e.cgrp, len(e.glaws))  # (an order switch changes cgrp in place: compared too)
        old = self._laws_of
        if old is None or old[0] is not key[0] or old[1] != key[1] or not np.array_equal(old[2], e.cgrp):
            codes = [law_code(law) for law in e.glaws]
            table = np.array([c if c is not None else (-1, 0.0, 0.0) for c in codes] or np.zeros((0, 3)))
            rows = table[e.cgrp] if e.nc else np.zeros((0, 3))
            self._arrays = (rows[:, 0].astype(np.int64), rows[:, 1].copy(), rows[:, 2].copy())
            self._laws_of = (*key, e.cgrp.copy())
        if (self._arrays[0] < 0).any():
            return None
        return self._arrays

    def _zmax(self) -> np.ndarray:
        """The engine's running maximum overlaps, as a C-contiguous float64 array (the kernel
        updates it in place, as the numpy step does)."""
        e = self.e
        if not (e.zmax.flags.c_contiguous and e.zmax.dtype == np.float64 and e.zmax.flags.writeable):
            e.zmax = np.array(e.zmax, dtype=float, order="C")
        return e.zmax

    def advance(self, t_end: float) -> int:
        """Quiet steps from the engine's state, its arrays replaced by the new state's."""
        e = self.e
        if self._skip:  # (events in step after step: the kernel is asked again later)
            self._skip -= 1
            return 0
        if e.stop_when is not None or (e.stop_when_separated and e.nc == 0 and e.g_norm == 0.0):
            max_n = 1  # (the engine tests its stop after every step)
        else:
            max_n = min(MAX_BATCH, e.max_steps - e.nsteps)
        laws = self._law_arrays()
        if laws is None:
            return 0
        code, lk, lc = laws
        x, v, acc, W, z, zd, P, nv, lg, lgd = (
            np.array(a, dtype=float, order="C")
            for a in (e.x, e.v, e.acc, e.W, e.z, e.zd, e.P, e.nv, e.lg, e.lgd)
        )  # (copies: the engine's arrays are never changed in place)
        ncols = e.mem.ncols if e.lc.size else 0
        if ncols:  # the known part of the memory and the new interval's weights (one step)
            K, wts = e.mem.known(e.h)
            Kn, cP, cL, cR = (_per_column(a, ncols) for a in (K, wts.cP, wts.cL, wts.cR))
        else:
            Kn = cP = cL = cR = np.zeros(0)
        wt = np.array(e.wt if ncols else np.zeros(0), dtype=float)
        wtot = np.zeros(e.nc)
        k = e.partial
        terms = getattr(e, "partial_terms", None)  # (as the engine's memory_now reads them)
        if terms is None:
            terms = (e.c_A[k], e.c_B[k], e.border[k], e.c_ts[k], e.c_t1[k])
        gammas = getattr(e, "partial_gammas", None)
        if gammas is None:
            gammas = (_gamma(terms[2] + 1.0), _gamma(terms[2] + 2.0))
        args = [
            x, v, acc, W, z, zd, P, nv, self._zmax(), lg, lgd,
            e.pp, e.pp_i, e.pp_j, e.rsum, e.pw, e.pw_i, e.pw_n, e.pw_off, code, lk, lc, e.eps,
            e.ccol, wt, Kn, cP, cL, cR, k, *terms, *gammas, wtot,
            e.li, e.lj, e.l_rsum, e.qi, e.q_n, e.q_off, e.lactive,
            e.inv_m[:, 0], e.grav, e.x_build, e.skin, e.h, e.t, float(t_end), max_n,
            e.nsteps, e.record_every,
        ]  # fmt: skip
        try:  # (the engine's arrays as they are: their types are the kernel's)
            taken, t = self.run(*args)
        except TypeError:  # (else converted to them)
            taken, t = self.run(*(_as_type(a, code) for a, code in zip(args, _QUIET_ARGS, strict=True)))
        if not taken:  # the first step may have an event: after the second refusal in a row,
            self._skip = self._backoff  # leave the next few steps to numpy
            self._backoff = min(2 * self._backoff + 1, MAX_BACKOFF)
            return 0
        self._backoff = 0
        e.x, e.v, e.acc, e.W, e.z, e.zd, e.P, e.nv, e.lg, e.lgd = x, v, acc, W, z, zd, P, nv, lg, lgd
        e.wtot = wtot
        if ncols:
            e.wt = wt
        e.t = t
        e.nsteps += taken
        e.nfev += 2 * taken
        e.contact_steps += taken * e.nc
        if ncols:  # the step's node, as the numpy step adds it (one step: taken = 1)
            e.mem.push(e.h, e.column_values(e.zd))
            e.flush_pending()
        elif e.memory_laws:  # (the memory's nodes go on: no column, nothing else to add)
            none = np.zeros(0)
            for _ in range(taken):
                e.mem.push(e.h, none)
        return int(taken)


def quiet_stepper(engine: Any) -> QuietStepper | None:
    """The compiled quiet steps for ``engine`` where they apply (see the module doc), else None."""
    return QuietStepper(engine) if numba_enabled() else None
