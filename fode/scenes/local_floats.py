"""Quiet steps of the local-event engine on Python floats: small scenes on a line, no numba.

:class:`fode.scenes.local_events.LocalEventEngine` takes each step with a few dozen numpy
calls. On a 1-D column of ten beads every array has a few entries, and each call costs far more
than its arithmetic. Where the compiled quiet steps (:mod:`fode.scenes.local_kernel`, the
``fast`` extra) are not available, :class:`FloatQuietStepper` takes the engine's quiet steps on
lists of Python floats instead.

A quiet step has no contact onset or release. It is the engine's pece step over the active
contacts: Heun for ``x``, ``v`` and the contact work ``W``, with the predictor at ``x + h v``,
``v + h a``. Then come the forces and accelerations at the new state, the running maximum
overlap (Walton-Braun: also the peak of the step's cubic Hermite where the overlap turned), the
gaps of the listed pairs, and the engine's test that no event is possible.

Every float is computed with the numpy step's operations in the same order, so the results are
the same bit for bit. Python floats and numpy's elementwise ufuncs round alike (IEEE double),
and the forces per body are summed in the order of the engine's scatter (``np.bincount``). The
stopping rules are the compiled loop's. A call stops *before* committing a step that

* may have an event (the engine then takes that step itself and handles its events),
* is not finite (the engine retakes it and reports),
* would need the neighbour list rebuilt first, or would be the run's last (shortened) step;

and it stops after a step the engine must record (``record_every``), or after ``max_n`` steps.

Scope: one space dimension, and active contacts whose laws the kernel codes
(:func:`fode.scenes.local_kernel.law_code`) without memory columns: linear, Kuwabara-Kono,
Walton-Braun, and a fractional law of order 0 or 1. A fractional contact with memory is
declined, and so is a scene whose bodies, listed pairs and contacts are more than
:data:`MAX_WORK` (numpy's vectorised steps are then as fast; :data:`MAX_WORK_SINGLE` where the
engine tests a stop after every step). The engine takes declined steps by numpy.
"""

from __future__ import annotations

import math
from operator import mul, sub
from typing import Any

import numpy as np

from fode.scenes.local_kernel import (
    KUWABARA_KONO,
    LINEAR,
    MAX_BACKOFF,
    MAX_BATCH,
    WALTON_BRAUN,
    _peak,
    law_code,
)

__all__ = ["FloatQuietStepper", "MAX_WORK", "MAX_WORK_SINGLE", "float_quiet_stepper"]

#: largest ``bodies + listed pairs + 4 x contacts`` stepped on floats (larger: numpy's steps)
MAX_WORK = 120
#: the same for one step per call (a stop tested after every step), where the conversions from
#: and to the engine's arrays are not shared by many steps
MAX_WORK_SINGLE = 60


class _Layout:
    """The engine's contacts and neighbour list as lists of Python numbers (built again when
    the engine changes its contacts or rebuilds its list)."""

    def __init__(self, e: Any) -> None:
        self.key = (e.f_rows, e.li, e.lactive, e.x_build, e.gidx)  # (identities: see current)
        groups = e.cgrp.tolist()
        codes = [law_code(law) for law in e.glaws]
        present = [codes[g] for g in set(groups)]  # (the law groups of the contacts)
        laws = [codes[g] for g in groups]
        #: None: some contact's law is not coded, or has a memory (the numpy steps take it)
        self.laws: list[tuple[int, float, float]] | None = laws
        if any(c is None or c[0] not in (LINEAR, KUWABARA_KONO, WALTON_BRAUN) for c in present):
            self.laws = None
        #: per contact (k, c) where every law is linear (else None)
        self.linear = None
        if laws and all(c is not None and c[0] == LINEAR for c in present):
            self.linear = ([c[1] for c in laws], [c[2] for c in laws])  # type: ignore[index]
        pp, pw = e.pp.tolist(), e.pw.tolist()
        pp_i, pp_j = e.pp_i.tolist(), e.pp_j.tolist()
        pw_i = e.pw_i.tolist()
        #: particle pairs (contact, j, i, r_i + r_j) and plate contacts (contact, i, offset, normal)
        self.pairs = list(zip(pp, pp_j, pp_i, e.rsum.tolist(), strict=True))
        self.plates = list(zip(pw, pw_i, e.pw_off.tolist(), e.pw_n[:, 0].tolist(), strict=True))
        # the engine's one scatter: +P e on j of the particle pairs, -P e on i, +P n on the plates' beads
        self.on_j = list(zip(pp, pp_j, strict=True))
        self.on_i = list(zip(pp, pp_i, strict=True))
        self.on_plate = list(zip(pw, pw_i, strict=True))
        self.tracked = [k for k, g in enumerate(groups) if e.law_track[g]]
        self.eps = e.eps.tolist()
        nl = e.li.size
        free = (~e.lactive).tolist()
        #: listed particle pairs (j, i, r_i + r_j, free) and plate pairs (i, normal, offset, free)
        self.list_pairs = list(zip(e.lj.tolist(), e.li.tolist(), e.l_rsum.tolist(), free[:nl], strict=True))
        self.list_plates = list(
            zip(e.qi.tolist(), e.q_n[:, 0].tolist(), e.q_off.tolist(), free[nl:], strict=True)
        )
        self.nl = nl
        self.x_build = e.x_build[:, 0].tolist()
        self.inv_m = e.inv_m[:, 0].tolist()

    def current(self, e: Any) -> bool:
        """Still the engine's contacts and list (each change replaces these arrays)."""
        return all(
            a is b for a, b in zip(self.key, (e.f_rows, e.li, e.lactive, e.x_build, e.gidx), strict=True)
        )


def _geometry(x, v, lay: _Layout, nc: int):
    """Overlap, overlap rate and normal (a sign) of the contacts, as the engine's 1-D geometry."""
    z, zd, nv = [0.0] * nc, [0.0] * nc, [0.0] * nc
    for k, j, i, rsum in lay.pairs:
        dx = x[j] - x[i]
        e = 1.0 if dx > 0.0 else (-1.0 if dx < 0.0 else 0.0)
        z[k] = rsum - abs(dx)
        zd[k] = -((v[j] - v[i]) * e)
        nv[k] = e
    for k, i, off, nrm in lay.plates:
        z[k] = off - x[i] * nrm
        zd[k] = -(v[i] * nrm)
        nv[k] = nrm
    return z, zd, nv


def _forces(z, zd, zmax, laws, linear) -> list[float]:
    """The laws' forces (the formulas of ``law.force``; ``zmax``: before the step; ``linear``:
    the stiffness and damping of each contact where all are linear)."""
    if linear is not None:
        return [c * zdk + k * zk for zk, zdk, k, c in zip(z, zd, *linear, strict=False)]
    P = []
    for zk, zdk, zm, (code, k, c) in zip(z, zd, zmax, laws, strict=True):
        if code == LINEAR:
            P.append(c * zdk + k * zk)
        elif code == WALTON_BRAUN:  # (c: k_unload)
            P.append(k * zk if zk >= zm else max(c * (zk - zm * (1.0 - k / c)), 0.0))
        else:  # Kuwabara-Kono
            az = abs(zk)
            sg = 1.0 if zk > 0.0 else (-1.0 if zk < 0.0 else 0.0)
            P.append(sg * math.sqrt(az) * (c * zdk + k * az))
    return P


def _accelerations(P, nv, lay: _Layout, n: int, g: float) -> list[float]:
    """Gravity plus the pair forces per unit mass, summed in the order of the engine's scatter."""
    Pn = list(map(mul, P, nv))  # (-P e on i: exactly -(P e))
    F = [0.0] * n
    for k, j in lay.on_j:
        F[j] += Pn[k]
    for k, i in lay.on_i:
        F[i] -= Pn[k]
    for k, i in lay.on_plate:
        F[i] += Pn[k]
    return [f * im + g for f, im in zip(F, lay.inv_m, strict=True)]


def _gaps(x, v, lay: _Layout, lgd0) -> tuple[list[float], list[float]] | None:
    """Gaps and gap rates of the listed pairs, as the engine's 1-D ``pair_gaps``; None when a
    free pair is below contact or turned towards it (``lgd0``: the rates before the step)."""
    lg, lgd = [], []
    for (j, i, rsum, free), d0 in zip(lay.list_pairs, lgd0, strict=False):
        dx = x[j] - x[i]
        gap = abs(dx) - rsum
        rate = (1.0 if dx > 0.0 else (-1.0 if dx < 0.0 else 0.0)) * (v[j] - v[i])
        if free and (gap < 0.0 or (d0 < 0.0 and rate > 0.0)):
            return None
        lg.append(gap)
        lgd.append(rate)
    for (i, nrm, off, free), d0 in zip(lay.list_plates, lgd0[lay.nl :], strict=False):
        gap = x[i] * nrm - off
        rate = v[i] * nrm
        if free and (gap < 0.0 or (d0 < 0.0 and rate > 0.0)):
            return None
        lg.append(gap)
        lgd.append(rate)
    return lg, lgd


class FloatQuietStepper:
    """The quiet steps of one 1-D :class:`~fode.scenes.local_events.LocalEventEngine` on
    Python floats (see the module doc). ``advance(t_end)`` takes as many quiet steps as it may
    (none when the next step may have an event, or the scene is declined) and returns how many."""

    def __init__(self, engine: Any) -> None:
        self.e = engine
        self._layout: _Layout | None = None
        self._skip = self._backoff = 0  # (steps left to the numpy steps after a refused call)

    def advance(self, t_end: float) -> int:
        """Quiet steps from the engine's state; its arrays are replaced by the new state's."""
        e = self.e
        if self._skip:  # (events in step after step: asked again later)
            self._skip -= 1
            return 0
        if e.lc.size or e.mem_idx.size:  # (memory columns: the numpy steps)
            return 0
        if e.stop_when is not None or (e.stop_when_separated and e.nc == 0 and e.g_norm == 0.0):
            max_n = 1  # (the engine tests its stop after every step)
        else:
            max_n = min(MAX_BATCH, e.max_steps - e.nsteps)
        if e.n + e.lactive.size + 4 * e.nc > (MAX_WORK if max_n > 1 else MAX_WORK_SINGLE):
            return 0
        lay = self._layout
        if lay is None or not lay.current(e):
            lay = self._layout = _Layout(e)
        if lay.laws is None:
            return 0
        taken, state = self._steps(lay, float(t_end), max_n)
        if not taken:  # the first step may have an event: after the second refusal in a row,
            self._skip = self._backoff  # leave the next few steps to numpy
            self._backoff = min(2 * self._backoff + 1, MAX_BACKOFF)
            return 0
        self._backoff = 0
        n, nc = e.n, e.nc
        x, v, acc, W, z, zd, P, nv, lg, lgd, zmax, t = state
        e.x, e.v, e.acc = (np.array(a).reshape(n, 1) for a in (x, v, acc))
        e.W, e.z, e.zd, e.P = (np.array(a, dtype=float) for a in (W, z, zd, P))
        e.nv = np.array(nv, dtype=float).reshape(nc, 1)
        e.lg, e.lgd = np.array(lg, dtype=float), np.array(lgd, dtype=float)
        e.zmax[:] = zmax  # (in place, as the numpy step updates it)
        e.wtot = np.zeros(nc)
        e.t = t
        e.nsteps += taken
        e.nfev += 2 * taken
        e.contact_steps += taken * nc
        if e.memory_laws:  # (the memory's nodes go on: no column, nothing else to add)
            none = np.zeros(0)
            for _ in range(taken):
                e.mem.push(e.h, none)
        return taken

    def _steps(self, lay: _Layout, t_end: float, max_n: int):
        """The loop of quiet steps on floats; returns ``(steps taken, the new state)``."""
        e = self.e
        n, nc, h, t = e.n, e.nc, e.h, e.t
        hh = 0.5 * h
        g = float(e.grav[0])
        gravity = [g] * n  # (the accelerations without contacts)
        abs_g = math.sqrt(1.0) * abs(g)  # (their largest, as the rebuild test takes it)
        laws, linear, eps, tracked, x_build = lay.laws, lay.linear, lay.eps, lay.tracked, lay.x_build
        root_d, half_skin, stop = math.sqrt(1.0), 0.5 * e.skin, t_end * (1 - 1e-14)
        x, v, acc = e.x[:, 0].tolist(), e.v[:, 0].tolist(), e.acc[:, 0].tolist()
        W, z, zd, P = e.W.tolist(), e.z.tolist(), e.zd.tolist(), e.P.tolist()
        nv, zmax = e.nv[:, 0].tolist(), e.zmax.tolist()
        lg, lgd = e.lg.tolist(), e.lgd.tolist()
        nsteps, record_every = e.nsteps, e.record_every
        taken = 0
        while taken < max_n:
            T = t + h
            if not t < stop or not T < stop:
                break  # (the run's last step is the engine's)
            if taken:  # (the engine checked its list before the first step)
                disp = root_d * max(map(abs, map(sub, x, x_build)))
                vmax = root_d * max(map(abs, v))
                amax = abs_g if acc is gravity else root_d * max(map(abs, acc))
                if disp + h * vmax + 0.5 * h * h * amax >= half_skin:
                    break
            # predictor, forces there, Heun
            if nc:
                vP = [a + h * b for a, b in zip(v, acc, strict=False)]
                xP = [a + h * b for a, b in zip(x, v, strict=False)]
                zP, zdP, nvP = _geometry(xP, vP, lay, nc)
                PP = _forces(zP, zdP, zmax, laws, linear)
                accP = _accelerations(PP, nvP, lay, n, g)
                W1 = [
                    w + hh * (p0 * d0 + p1 * d1) for w, p0, d0, p1, d1 in zip(W, P, zd, PP, zdP, strict=False)
                ]
                x1 = [a + hh * (b + c) for a, b, c in zip(x, v, vP, strict=False)]
                v1 = [a + hh * (b + c) for a, b, c in zip(v, acc, accP, strict=False)]
            else:  # (gravity only: vP = v + h acc, in the same operations)
                accP, W1 = gravity, W
                x1 = [a + hh * (b + (b + h * c)) for a, b, c in zip(x, v, acc, strict=False)]
                v1 = [a + hh * (b + g) for a, b in zip(v, acc, strict=False)]
            # the new state: its gaps and contacts, and the engine's test for an event
            gaps = _gaps(x1, v1, lay, lgd)
            if gaps is None:
                break
            if nc:
                z1, zd1, nv1 = _geometry(x1, v1, lay, nc)
                if any(a < -b for a, b in zip(z1, eps, strict=False)):
                    break
                P1 = _forces(z1, zd1, zmax, laws, linear)
                acc1 = _accelerations(P1, nv1, lay, n, g)
            else:
                z1, zd1, nv1, P1, acc1 = z, zd, nv, P, gravity
            if not math.isfinite(sum(x1) + sum(v1) + (g if acc1 is gravity else sum(acc1))):
                break  # (a huge but finite state may stop here too: the engine's step takes it)
            # commit
            if nc:
                zmax = [max(a, b) for a, b in zip(zmax, z1, strict=False)]
                for k in tracked:  # (Walton-Braun: the step's peak where the overlap turned)
                    if zd[k] > 0.0 and zd1[k] <= 0.0:
                        zmax[k] = max(zmax[k], _peak(z[k], zd[k], z1[k], zd1[k], h))
            x, v, acc, W, z, zd, P, nv = x1, v1, acc1, W1, z1, zd1, P1, nv1
            lg, lgd = gaps
            t = T
            taken += 1
            if (nsteps + taken) % record_every == 0:
                break
        return taken, (x, v, acc, W, z, zd, P, nv, lg, lgd, zmax, t)


def float_quiet_stepper(engine: Any) -> FloatQuietStepper | None:
    """The quiet steps on floats for a 1-D ``engine`` (else None: every step by numpy)."""
    return FloatQuietStepper(engine) if engine.d == 1 else None
