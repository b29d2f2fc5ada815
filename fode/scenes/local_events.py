"""A fixed-step scene integrator whose contact events are local to the pair that has them.

:class:`fode.scenes.simulate.SceneEngine` (``events="global"``) cuts the *whole* system's step
at every contact onset and release and re-takes it with the exact shortened length. Here
(``events="local"``) every step has the fixed length ``h``, and an event changes only the two
bodies of its pair:

* **the step**: the scheme of :class:`fode.CaputoStepper` with ``method="pece"`` on the same
  state (positions, velocities and contact work of order 1: Heun's method; the memory
  ``w`` of each fractional contact, order ``1 - a``: the product-integration predictor-
  corrector on :class:`fode.solvers.history.memory.CaputoMemory`), over the active contacts
  only, with no error estimate;
* **onset**: a free pair whose gap ``g`` falls below 0 in the step (or dips below 0 and comes
  back: a graze) has its onset time ``t*`` at the first root of the cubic Hermite
  interpolant of ``g`` through ``g, g'`` at both ends of the step (:func:`hermite_root`;
  error ``O(h^4)``). The contact force over the rest of the step, ``[t*, t_n+1]``, is
  added to that pair only, by the same predictor-corrector on the sub-interval of length
  ``s = t_n+1 - t*`` (force ``P0`` at ``t*``: ``z = 0``, ``zdot`` the impact velocity; ``P1``
  at the predicted end): ``dv = s/2 (a0 + a1)``, ``dx = s^2/6 (2 a0 + a1)`` per body;
* **the contact's memory** starts at ``t*``, not at a grid node: with ``zdot`` linear on the
  partial interval (through its values at ``t*`` and ``t_n+1``, the product trapezoid's
  assumption),
  ``w(t) = c(t) + w~(t)``, where ``c(t) = 1/Gamma(b) int_{t*}^{t_n+1} (t - u)^(b-1) zdot(u) du``
  (``b = 1 - a``) is known in closed form (:func:`partial_interval_memory`) for every later
  ``t``, and ``w~`` is an ordinary memory column added at the node ``t_n+1`` with value 0
  (the decomposition is exact: ``w~`` is the Volterra integral from ``t_n+1`` on);
* **release**: an active contact whose overlap ``z`` falls below ``-eps`` has its release
  time ``t_off`` at the root of the cubic Hermite of ``z + eps``; the force that the step
  applied over ``[t_off, t_n+1]`` is taken back from that pair only (the same trapezoid
  with the force at ``t_off`` and at the end) and from its absorbed work; its memory column
  is freed. A contact that opens and closes inside one step gets both corrections.

Free pairs are found on a Verlet neighbour list with a skin (:mod:`fode.scenes.neighbours`),
rebuilt when a body may have moved half the skin since the last build; the work per step is
proportional to the bodies, the listed pairs and the active contacts.

Scope: fixed steps of ``method="pece"`` and ``release="overlap"`` (other settings: the global
engine). Walton-Braun's running maximum overlap is taken at the step ends and at the peak of
the step's cubic Hermite (no step is cut at the peak).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.special import gamma as _gamma

from fode.contact.laws import ContactLaw, Fractional
from fode.scenes.contacts import RELEASE_EPS, elastic_energy
from fode.scenes.local_floats import float_quiet_stepper
from fode.scenes.local_kernel import quiet_stepper
from fode.scenes.model import TOUCH_TOL, Scene
from fode.scenes.neighbours import particle_pairs, plate_pairs
from fode.scenes.results import STATUS_FAILED, ContactInterval, SceneEvent, SceneResult
from fode.scenes.simulate import _EngineBase, _may_have_memory, scene_result
from fode.solvers.history.memory import CaputoMemory

__all__ = ["LocalEventEngine", "hermite_root", "partial_interval_memory", "local_events_unsupported"]

#: Further onset passes of one step (gaps closed by the corrections of the pass before).
MAX_KICK_PASSES = 8
#: From this many active contacts on, the contact forces are summed per body by a sparse
#: matrix product instead of a gather and a bincount, once the contacts have been the same for
#: :data:`SPARSE_SCATTER_AFTER` sums (building the matrix costs more than a few bincounts: in a
#: scene with events in every step the contacts change after each step's two sums); both add
#: each body's forces in the same order (the same sums, bit for bit).
SPARSE_SCATTER_FROM = 1000
SPARSE_SCATTER_AFTER = 2
#: Overlap (relative to the largest radius) that a free pair may start a step with and still
#: open there: what the pair-local corrections of the step before can leave (a pair released
#: in a step and pushed back by another pair's correction); deeper is a missed onset.
KICK_TOL = 1e-6


# --------------------------------------------------------------------------- row arithmetic
def _dot_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of two ``(m, d)`` arrays from column views (``einsum("ck,ck->c",
    a, b)`` loops over the rows, a few numbers at a time), summed in the order in which numpy's
    einsum adds them (three terms: ``(0 + 2) + 1``), so that the engine's answers are those it
    gave with the einsum."""
    d = a.shape[1]
    if d == 3:
        return (a[:, 0] * b[:, 0] + a[:, 2] * b[:, 2]) + a[:, 1] * b[:, 1]
    if d == 2:
        return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]
    if d == 1:  # (einsum's one term is 0 + a b: -0.0 comes out as 0.0)
        return a[:, 0] * b[:, 0] + 0.0
    return np.einsum("ck,ck->c", a, b)


def _div_rows(a: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``a / s[:, None]`` for an ``(m, d)`` array ``a`` on flat arrays (broadcasting a column
    against ``d`` coordinates loops over the rows)."""
    d = a.shape[1]
    return (a.reshape(-1) / np.repeat(s, d)).reshape(-1, d)


# --------------------------------------------------------------------------- the event time
def _hermite(g0, d0, g1, d1, h, u):
    """The cubic Hermite through ``g0, d0`` at 0 and ``g1, d1`` at ``h``, and its derivative,
    at ``s = u h`` (``u`` in [0, 1])."""
    u2 = u * u
    u3 = u2 * u
    val = (
        (2 * u3 - 3 * u2 + 1) * g0 + (u3 - 2 * u2 + u) * h * d0 + (-2 * u3 + 3 * u2) * g1 + (u3 - u2) * h * d1
    )
    der = (
        (6 * u2 - 6 * u) * g0
        + (3 * u2 - 4 * u + 1) * h * d0
        + (-6 * u2 + 6 * u) * g1
        + (3 * u2 - 2 * u) * h * d1
    ) / h
    return val, der


def _cubic_argmin(g0, d0, g1, d1, h) -> np.ndarray:
    """``u`` in [0, 1] of the interior minimum of the cubic Hermite (1 where there is none):
    the root of its derivative ``a u^2 + b u + c`` with ``2 a u + b > 0``, by the stable
    quadratic formula."""
    a = 6 * g0 + 3 * h * d0 - 6 * g1 + 3 * h * d1
    b = -6 * g0 - 4 * h * d0 + 6 * g1 - 2 * h * d1
    c = h * d0
    disc = np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))
    q = -0.5 * (b + np.where(b >= 0, disc, -disc))
    with np.errstate(divide="ignore", invalid="ignore"):
        cand = np.stack([q / a, c / q])
        ok = np.isfinite(cand) & (cand >= 0) & (cand <= 1) & (2 * a * cand + b > 0)
    u = np.where(ok, cand, np.inf).min(axis=0)
    return np.where(np.isfinite(u), u, 1.0)


def hermite_root(g0, d0, g1, d1, h) -> tuple[np.ndarray, np.ndarray]:
    """First downward root after the start of a step of the cubic Hermite of several functions.

    ``g0, d0`` (value, rate) at the step's start and ``g1, d1`` at its end, arrays of one
    length; every entry must have ``g0 > 0`` and a minimum of the cubic at or below 0 on
    ``[0, h]`` (``g1 <= 0``, or a dip: a graze). ``h``: a scalar or one length per entry.
    The root is bracketed (from 0 to the end, or to the cubic's minimum for a dip) and found
    by safeguarded Newton steps, vectorised, to a few ulps of ``h``. Returns ``(s, rate)``:
    the root's distance from the start and the cubic's rate there. Interpolation error:
    ``O(h^4)`` in the value, so the root is ``O(h^4 / |rate|)`` from the function's own.
    """
    g0, d0, g1, d1 = (np.asarray(a, dtype=float) for a in (g0, d0, g1, d1))
    if g0.size <= FEW_ROOTS:
        return _hermite_root_few(g0, d0, g1, d1, h)
    hh = np.broadcast_to(np.asarray(h, dtype=float), g0.shape)
    # monomial coefficients in u = s / h: c3 u^3 + c2 u^2 + c1 u + c0
    c0, c1 = g0, hh * d0
    c2 = -3 * g0 - 2 * hh * d0 + 3 * g1 - hh * d1
    c3 = 2 * g0 + hh * d0 - 2 * g1 + hh * d1
    lo = np.zeros(g0.shape)
    hi = np.ones(g0.shape)
    dip = g1 > 0  # both ends positive: bracket [0, argmin of the cubic]
    if np.any(dip):
        hi[dip] = _cubic_argmin(g0[dip], d0[dip], g1[dip], d1[dip], hh[dip])
    c3x3, c2x2 = 3 * c3, 2 * c2
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(dip, 0.5 * hi, g0 / (g0 - g1))  # the secant's root to start from
        u = np.clip(np.where(np.isnan(u), 0.5, u), 0.0, hi)  # (+-inf: to the bracket's ends)
        for _ in range(80):
            val = ((c3 * u + c2) * u + c1) * u + c0
            der = (c3x3 * u + c2x2) * u + c1
            pos = val > 0
            np.copyto(lo, u, where=pos)
            np.copyto(hi, u, where=~pos)
            step = u - val / der
            # (a non-finite step fails one of the bounds)
            new = np.where((step >= lo) & (step <= hi), step, 0.5 * (lo + hi))
            moved = np.abs(new - u).max()
            u = new
            if moved <= 1e-13:  # (Newton's last step was quadratic: u is at a few ulps)
                break
    der = (c3x3 * u + c2x2) * u + c1
    return u * hh, der / hh


#: Up to this many roots, :func:`hermite_root` runs on Python floats (:func:`_hermite_root_few`).
FEW_ROOTS = 8


def _quotient(a: float, b: float) -> float:
    """``a / b`` as numpy divides float64 (``+-inf`` or ``nan`` for ``b = 0``)."""
    if b != 0.0:
        return a / b
    if a == 0.0 or a != a:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _hermite_root_few(g0, d0, g1, d1, h) -> tuple[np.ndarray, np.ndarray]:
    """:func:`hermite_root` on Python floats, for a few roots (where each numpy call costs more
    than its arithmetic): the same operations in the same order, the same safeguards and the
    same stopping rule (all roots in lock step), so the same numbers. (The bracket of a dip,
    rare, is :func:`_cubic_argmin`'s.)"""
    n = g0.size
    if np.ndim(h) == 0:
        hs, HH = None, [float(h)] * n
    else:
        hs = np.broadcast_to(np.asarray(h, dtype=float), g0.shape)
        HH = hs.tolist()
    G0, D0, G1, D1 = g0.tolist(), d0.tolist(), g1.tolist(), d1.tolist()
    dip = [g > 0 for g in G1]
    hi = [1.0] * n
    if any(dip):
        kd = np.array(dip)
        h_dip = float(h) if hs is None else hs[kd]
        u_min = _cubic_argmin(g0[kd], d0[kd], g1[kd], d1[kd], h_dip).tolist()
        for k, uk in zip(kd.nonzero()[0].tolist(), u_min, strict=True):
            hi[k] = uk
    lo = [0.0] * n
    c3, c2, c1, c0, c3x3, c2x2, u = [], [], [], [], [], [], []
    for k in range(n):
        a0, b0, a1, b1, hk = G0[k], D0[k], G1[k], D1[k], HH[k]
        c1k = hk * b0
        c2k = -3 * a0 - 2 * hk * b0 + 3 * a1 - hk * b1
        c3k = 2 * a0 + hk * b0 - 2 * a1 + hk * b1
        c0.append(a0)
        c1.append(c1k)
        c2.append(c2k)
        c3.append(c3k)
        c3x3.append(3 * c3k)
        c2x2.append(2 * c2k)
        uk = 0.5 * hi[k] if dip[k] else _quotient(a0, a0 - a1)  # (the secant's root)
        if uk != uk:
            uk = 0.5
        u.append(0.0 if uk < 0.0 else (hi[k] if uk > hi[k] else uk))  # (np.clip's order)
    for _ in range(80):
        moved = 0.0
        for k, uk in enumerate(u):
            val = ((c3[k] * uk + c2[k]) * uk + c1[k]) * uk + c0[k]
            der = (c3x3[k] * uk + c2x2[k]) * uk + c1[k]
            if val > 0:
                lo[k] = uk
            else:
                hi[k] = uk
            step = uk - _quotient(val, der)
            new = step if lo[k] <= step <= hi[k] else 0.5 * (lo[k] + hi[k])
            d = abs(new - uk)
            if d > moved or d != d:  # (a nan stays: numpy's max)
                moved = d
            u[k] = new
        if moved <= 1e-13:
            break
    s = [uk * hk for uk, hk in zip(u, HH, strict=True)]
    rate = [
        ((c3x3[k] * uk + c2x2[k]) * uk + c1[k]) / hk for k, (uk, hk) in enumerate(zip(u, HH, strict=True))
    ]
    return np.array(s, dtype=float), np.array(rate, dtype=float)


def partial_interval_memory(A, B, b, p, q, gammas=None) -> np.ndarray:
    """``1/Gamma(b) int_{t*}^{t1} (t - u)^(b-1) (A + B (u - t*)) du`` at ``p = t - t*``,
    ``q = t - t1`` (``p >= q >= 0``): the memory a fractional contact took from the part of
    its first step after its onset ``t*`` (``zdot`` linear there), seen at a later ``t``:

        (A + B p)(p^b - q^b) / Gamma(b+1) - B b (p^(b+1) - q^(b+1)) / Gamma(b+2).

    ``gammas``: ``(Gamma(b+1), Gamma(b+2))`` if known.
    """
    pb, qb = p**b, q**b
    g1, g2 = (_gamma(b + 1.0), _gamma(b + 2.0)) if gammas is None else gammas
    return (A + B * p) * (pb - qb) / g1 - B * b * (pb * p - qb * q) / g2


def local_events_unsupported(scene: Scene, method: str, rtol: float | None) -> str | None:
    """Why ``events="local"`` cannot run this scene with these settings (None: it can)."""
    if rtol is not None:
        return "events='local' takes fixed steps (h); error control (rtol) needs events='global'"
    if method != "pece":
        return f"events='local' uses method 'pece', got method {method!r}; use events='global'"
    if scene.release != "overlap":
        return f"events='local' releases at zero overlap; release={scene.release!r} needs events='global'"
    return None


class _Ledger:
    """What the recorder reads of the active contacts: their count, work slots and elastic energy."""

    def __init__(self, engine: LocalEventEngine) -> None:
        self.e = engine

    @property
    def n(self) -> int:
        return self.e.nc

    @property
    def W(self) -> np.ndarray:
        return np.arange(self.e.nc)

    def elastic(self, z: np.ndarray) -> float:
        e = self.e
        return sum(
            float(np.sum(elastic_energy(e.glaws[g], z[idx], e.zmax[idx])))
            for g, idx in zip(e.gact, e.gidx, strict=True)
        )


# --------------------------------------------------------------------------- the engine
class LocalEventEngine(_EngineBase):
    """One fixed-step run of a scene with local contact events (see the module doc).

    The same interface as :class:`fode.scenes.simulate.SceneEngine` (``run``, ``result``);
    built by :func:`fode.scenes.simulate` with ``events="local"``. ``skin``: the neighbour
    list's skin (default ``0.2 r_max``)."""

    def __init__(
        self,
        scene: Scene,
        h: float,
        *,
        history: str = "auto",
        soe_tol: float = 1e-10,
        record_every: int = 1,
        stop_when_separated: bool = False,
        max_steps: int = 10_000_000,
        stop_when=None,
        skin: float | None = None,
        trajectory=None,
    ) -> None:
        self.init_run(scene, h, record_every, stop_when_separated, max_steps, stop_when, trajectory)
        geo = self.geo
        self.r, self.m = geo.r, geo.m
        self.inv_m = (1.0 / self.m)[:, None]
        self.inv_m_flat = np.repeat(self.inv_m[:, 0], self.d)  # (per flat coordinate)
        self.grav_only = np.broadcast_to(self.grav, (self.n, self.d))  # accelerations without contacts
        self.grav_flat = np.tile(self.grav, self.n)
        self.nrm, self.offset = geo.nrm, geo.offset
        self.kick_tol = KICK_TOL * float(np.max(self.r))
        self.skin = float(skin) if skin is not None else 0.2 * float(np.max(self.r))
        self.cluster_scope = scene.order_scope == "cluster"
        self.order_rules = any(
            isinstance(law, Fractional) and law.variable_order
            for law in (scene.particle_law, scene.plate_law)
            if law is not None
        )
        #: some law of the scene may carry a memory variable (else no memory is kept)
        self.memory_laws = any(
            _may_have_memory(law) for law in (scene.particle_law, scene.plate_law) if law is not None
        )
        if history == "auto":
            history = (
                "soe"
                if any(_may_have_memory(law) for law in (scene.particle_law, scene.plate_law) if law)
                else "direct"
            )
        self.mem = CaputoMemory(history, soe_tol, None, 1e3)
        self.mem.start(np.zeros(0))
        self.t = 0.0
        self.nsteps = 0
        self.nfev = 0
        self.contact_steps = 0
        self.kicked = np.zeros(self.n, dtype=bool)  # bodies moved by pair-local corrections
        self.x = np.array(scene.positions, dtype=float)
        self.v = np.array(scene.velocities, dtype=float)
        self._init_contacts()
        self.ledger = _Ledger(self)
        self.build_list()
        self.open_at_start()
        self.evaluate()
        self.flush_pending()
        self.failure: str | None = None
        self.record_state()
        #: the quiet steps compiled (:mod:`fode.scenes.local_kernel`), else on floats for a scene on
        #: a line (:mod:`fode.scenes.local_floats`); None: every step by numpy
        self.quiet = quiet_stepper(self) or float_quiet_stepper(self)

    # ------------------------------------------------------------ contact arrays
    def _init_contacts(self) -> None:
        e0 = np.zeros(0)
        i0 = np.zeros(0, dtype=int)
        self.nc = 0
        self.ci, self.cj, self.cplate = i0, i0.copy(), np.zeros(0, dtype=bool)
        self.cgrp = i0.copy()  # law group of each contact (index into self.glaws)
        self.glaws: list[ContactLaw] = []
        self.law_ids: dict[Any, int] = {}
        self.law_track: list[bool] = []  # per group: the law tracks the running maximum overlap
        self.law_mem: list[bool] = []  # per group: the law has a memory variable
        # per group: its memory order b (0.0: none), its fractional order (None: not fractional),
        # and Gamma(b + 1), Gamma(b + 2)
        self.law_order: list[float] = []
        self.law_alpha: list[float | None] = []
        self.law_gammas = np.zeros((2, 0))
        self.crec = i0.copy()
        self.clist = i0.copy()  # list entry of each contact (see mark_active)
        self.W = e0.copy()
        self.zmax = e0.copy()
        self.eps = e0.copy()
        self.has_mem = np.zeros(0, dtype=bool)
        self._switch_recs = i0.copy()  # records of onsets whose order may switch their cluster
        self.border = e0.copy()  # memory order b = 1 - a (0: none)
        # the first partial interval of the memory (c(t) of the module doc)
        self.c_ts, self.c_t1, self.c_A, self.c_B = e0.copy(), e0.copy(), e0.copy(), e0.copy()
        self.ccol = i0.copy()  # memory column of each contact (-1: none, or not yet)
        self.lc = i0.copy()  # contacts that have a column
        self.lc_col = i0.copy()  # their columns
        # per memory column: w~ now and the order
        self.wt = e0.copy()
        self.col_order = e0.copy()
        self.z, self.zd, self.P, self.wtot = e0.copy(), e0.copy(), e0.copy(), e0.copy()
        self._groups()

    def _groups(self) -> None:
        """Law groups (one vectorised force call each) and the index arrays of the kernels."""
        split = self._law_split(self.cgrp)
        self.gact = [g for g, _ in split]
        self.gidx = [np.arange(self.nc) if pos is None else pos for _, pos in split]
        self.gtrack = [self.law_track[g] for g in self.gact]
        self.gmem = [self.law_mem[g] for g in self.gact]
        self.mem_idx = self.has_mem.nonzero()[0]  # contacts with a memory variable
        self._columns()
        self.pp = (~self.cplate).nonzero()[0]
        self.pw = self.cplate.nonzero()[0]
        self.pp_i, self.pp_j = self.ci[self.pp], self.cj[self.pp]
        self.c_other = np.where(self.cplate, self.ci, self.cj)  # the other body (a plate's: i)
        self.pw_i, self.pw_p = self.ci[self.pw], self.cj[self.pw]
        self.pw_n = self.nrm[self.pw_p] if self.pw.size else np.zeros((0, self.d))
        self.rsum = self.r[self.pp_i] + self.r[self.pp_j]
        self.pw_off = self.offset[self.pw_p] + self.r[self.pw_i] if self.pw.size else np.zeros(0)
        # one scatter for all pair forces: +P e on j, -P e on i (particle pairs), +P n on i (plates)
        npp = self.pp.size
        self.f_rows = np.concatenate([self.pp, self.pp, self.pw])
        self.f_sign = np.ones(self.f_rows.size)
        self.f_sign[npp : 2 * npp] = -1.0
        bodies = np.concatenate([self.pp_j, self.pp_i, self.pw_i])
        self.f_bodies = bodies
        self.f_slot: np.ndarray | None = None  # (the bincount's slots, built when first needed)
        self._scatter = None  # (the sparse form, built when first needed)
        self._sums = 0  # (force sums since the contacts changed)
        partial = self.has_mem & (self.c_t1 > self.c_ts)
        self.partial = k = partial.nonzero()[0]
        # their terms of c(t), gathered once per change of the contacts
        if k.size == self.nc:  # (every contact: its arrays as they are, replaced when they change)
            self.partial_terms = (self.c_A, self.c_B, self.border, self.c_ts, self.c_t1)
        else:
            self.partial_terms = (self.c_A[k], self.c_B[k], self.border[k], self.c_ts[k], self.c_t1[k])
        if len(self.glaws) == 1:  # (each contact's order is its group's)
            g1, g2 = (np.full(k.size, g) for g in self.law_gammas[:, 0])
        else:
            g1, g2 = self.law_gammas[:, self.cgrp[k]]
        self.partial_gammas = (g1, g2)
        self._c_now: tuple[float, np.ndarray] | None = None  # (c(t) of the last time asked)

    # ------------------------------------------------------------ geometry and forces
    def geometry(self, x, v):
        """Overlap, overlap rate and unit normal (i towards j; plate normal) of the contacts."""
        nc, d = self.nc, self.d
        if d == 1:
            return self._geometry_1d(x, v)
        z, zd, nv = np.empty(nc), np.empty(nc), np.empty((nc, d))
        if self.pp.size:
            i, j = self.pp_i, self.pp_j
            dx = x.take(j, axis=0) - x.take(i, axis=0)
            dist = np.sqrt(_dot_rows(dx, dx))
            e = _div_rows(dx, dist)
            z[self.pp] = self.rsum - dist
            zd[self.pp] = -_dot_rows(v.take(j, axis=0) - v.take(i, axis=0), e)
            nv[self.pp] = e
        if self.pw.size:
            i = self.pw_i
            z[self.pw] = self.pw_off - _dot_rows(x.take(i, axis=0), self.pw_n)
            zd[self.pw] = -_dot_rows(v.take(i, axis=0), self.pw_n)
            nv[self.pw] = self.pw_n
        return z, zd, nv

    def _geometry_1d(self, x, v):
        """:meth:`geometry` on a line (gathers of the coordinate vectors; normals are signs)."""
        nc = self.nc
        xs, vs = x[:, 0], v[:, 0]
        z, zd, nv = np.empty(nc), np.empty(nc), np.empty((nc, 1))
        if self.pp.size:
            i, j = self.pp_i, self.pp_j
            dx = xs[j] - xs[i]
            e = np.sign(dx)
            z[self.pp] = self.rsum - np.abs(dx)
            zd[self.pp] = -((vs[j] - vs[i]) * e)
            nv[self.pp, 0] = e
        if self.pw.size:
            i, n_ = self.pw_i, self.pw_n[:, 0]
            z[self.pw] = self.pw_off - xs[i] * n_
            zd[self.pw] = -(vs[i] * n_)
            nv[self.pw, 0] = n_
        return z, zd, nv

    def geometry_of(self, ks: np.ndarray, x, v):
        """:meth:`geometry` of the contacts ``ks`` only."""
        if self.d == 1:
            return self._geometry_of_1d(ks, x, v)
        i, j, plate = self.ci[ks], self.cj[ks], self.cplate[ks]
        d = self.d
        z, zd, nv = np.empty(ks.size), np.empty(ks.size), np.empty((ks.size, d))
        pp, pw = ~plate, plate
        if pp.any():
            a, b = i[pp], j[pp]
            dx = x[b] - x[a]
            dist = np.sqrt(_dot_rows(dx, dx))
            e = _div_rows(dx, dist)
            z[pp] = self.r[a] + self.r[b] - dist
            zd[pp] = -_dot_rows(v[b] - v[a], e)
            nv[pp] = e
        if pw.any():
            a, q = i[pw], j[pw]
            n_ = self.nrm[q]
            z[pw] = self.offset[q] + self.r[a] - _dot_rows(x[a], n_)
            zd[pw] = -_dot_rows(v[a], n_)
            nv[pw] = n_
        return z, zd, nv

    def _geometry_of_1d(self, ks: np.ndarray, x, v):
        """:meth:`geometry_of` on a line: the same operations on the coordinate vectors (a dot
        product of one coordinate is ``0 + a b``, a square needs no 0; the normal ``dx / |dx|``)."""
        i, j, plate = self.ci[ks], self.cj[ks], self.cplate[ks]
        xs, vs = x[:, 0], v[:, 0]
        if not plate.any():
            dx = xs[j] - xs[i]
            dist = np.sqrt(dx * dx)
            e = dx / dist
            return self.r[i] + self.r[j] - dist, -((vs[j] - vs[i]) * e + 0.0), e[:, None]
        z, zd, nv = np.empty(ks.size), np.empty(ks.size), np.empty((ks.size, 1))
        pp, pw = ~plate, plate
        if pp.any():
            a, b = i[pp], j[pp]
            dx = xs[b] - xs[a]
            dist = np.sqrt(dx * dx)
            e = dx / dist
            z[pp] = self.r[a] + self.r[b] - dist
            zd[pp] = -((vs[b] - vs[a]) * e + 0.0)
            nv[pp, 0] = e
        a, q = i[pw], j[pw]
        n_ = self.nrm[q, 0]
        z[pw] = self.offset[q] + self.r[a] - (xs[a] * n_ + 0.0)
        zd[pw] = -(vs[a] * n_ + 0.0)
        nv[pw, 0] = n_
        return z, zd, nv

    def memory_now(self, t: float, wt: np.ndarray) -> np.ndarray:
        """``w = c(t) + w~`` of every contact (0 for contacts without memory; ``w~ = 0`` for
        the contacts opened in this step, which get their columns at its end); ``wt`` per
        memory column."""
        nc = self.nc
        if not self.mem_idx.size:
            return np.zeros(nc)
        lc, k = self.lc, self.partial
        if lc.size == nc:  # (every contact has its column)
            w = wt[self.lc_col]
        else:
            w = np.zeros(nc)
            w[lc] = wt[self.lc_col]
        if k.size == nc:
            w += self.partial_now(t)
        elif k.size:
            w[k] += self.partial_now(t)
        return w

    def partial_now(self, t: float) -> np.ndarray:
        """``c(t)`` of the contacts :attr:`partial` (kept for the last ``t``: the predictor
        and the step's end evaluate it at the same time)."""
        cached = self._c_now
        if cached is None or cached[0] != t:
            A, B, b, ts, t1 = self.partial_terms
            cached = self._c_now = (t, partial_interval_memory(A, B, b, t - ts, t - t1, self.partial_gammas))
        return cached[1]

    def forces(self, z, zd, w) -> np.ndarray:
        P = np.empty(self.nc)
        for g, idx, track, has_w in zip(self.gact, self.gidx, self.gtrack, self.gmem, strict=True):
            P[idx] = self.glaws[g].force(
                z[idx], zd[idx], w=w[idx] if has_w else None, max_overlap=self.zmax[idx] if track else None
            )
        return P

    def accelerations(self, P, nv) -> np.ndarray:
        """Gravity plus the contact forces ``P`` along ``nv`` (-P e on i, +P e on j; a plate
        pushes along its normal), per unit mass. (The arithmetic runs on flat arrays: numpy's
        broadcasting of an ``(n, 1)`` against an ``(n, d)`` array loops over rows of ``d``.)"""
        n, d = self.n, self.d
        if not self.nc:
            return self.grav_only
        self._sums += 1
        if self.nc >= SPARSE_SCATTER_FROM and (
            self._scatter is not None or self._sums > SPARSE_SCATTER_AFTER
        ):
            if self._scatter is None:
                self._scatter = self.scatter_matrix()
            F = (self._scatter @ (nv * np.repeat(P, d).reshape(-1, d))).ravel()
        else:
            if self.f_slot is None:  # (flat force slots: body * d + coordinate)
                bodies = self.f_bodies
                self.f_slot = bodies if d == 1 else (bodies[:, None] * d + np.arange(d)).reshape(-1)
            rows = self.f_rows
            Fv = nv.take(rows, axis=0).ravel() * np.repeat(P[rows] * self.f_sign, d)
            F = np.bincount(self.f_slot, weights=Fv, minlength=n * d)
        return (F * self.inv_m_flat + self.grav_flat).reshape(n, d)

    def scatter_matrix(self):
        """The (bodies x contacts) matrix of +-1 that sums the pair forces ``P nv`` per body:
        row ``b`` holds the entries of ``f_rows`` whose body is ``b``, in their order there
        (a stable sort), so that the product adds them in the order of the bincount."""
        from scipy.sparse import csr_matrix

        bodies = self.f_bodies
        keys = bodies.astype(np.uint16) if self.n <= np.iinfo(np.uint16).max else bodies
        order = np.argsort(keys, kind="stable")  # (radix sort for 16-bit keys)
        indptr = np.zeros(self.n + 1, dtype=np.int64)
        np.cumsum(np.bincount(bodies, minlength=self.n), out=indptr[1:])
        return csr_matrix((self.f_sign[order], self.f_rows[order], indptr), shape=(self.n, self.nc))

    def evaluate(self) -> None:
        """Geometry, memory, forces and accelerations at the current state (``f_n``)."""
        self.z, self.zd, self.nv = self.geometry(self.x, self.v)
        self.wtot = self.memory_now(self.t, self.wt)
        self.P = self.forces(self.z, self.zd, self.wtot)
        self.acc = self.accelerations(self.P, self.nv)
        self.nfev += 1

    # ------------------------------------------------------------ neighbour list
    def build_list(self) -> None:
        """Particle pairs and particle-plate pairs with a gap below the skin (the Verlet list),
        their gaps and gap rates now, and which of them are active contacts."""
        x, r = self.x, self.r
        li, lj, _ = particle_pairs(x, r, self.skin)
        self.li, self.lj = li, lj
        if self.n_plates:
            qi, qp, _ = plate_pairs(x, r, self.geo.pts, self.nrm, self.skin)
        else:
            qi = qp = np.zeros(0, dtype=int)
        self.qi, self.qp = qi, qp
        self.l_rsum = r[li] + r[lj]
        self.q_off = self.offset[qp] + r[qi] if qp.size else np.zeros(0)
        self.q_n = self.nrm[qp]
        self.x_build = x.copy()
        self.n_builds = getattr(self, "n_builds", 0) + 1
        self.list_gaps()
        self.mark_active()

    def list_gaps(self) -> None:
        """Gaps and gap rates of the listed pairs at the current state."""
        self.lg, self.lgd = self.pair_gaps(self.x, self.v)

    def pair_gaps(self, x, v):
        li, lj, qi = self.li, self.lj, self.qi
        if self.d == 1:  # (gathers of the coordinate vectors: fewer, cheaper calls)
            xs, vs = x[:, 0], v[:, 0]
            dx = xs[lj] - xs[li]
            g = np.abs(dx) - self.l_rsum
            gd = np.sign(dx) * (vs[lj] - vs[li])
            if qi.size:
                nq = self.q_n[:, 0]
                g = np.concatenate([g, xs[qi] * nq - self.q_off])
                gd = np.concatenate([gd, vs[qi] * nq])
            return g, gd
        dx = x.take(lj, axis=0) - x.take(li, axis=0)
        dvv = v.take(lj, axis=0) - v.take(li, axis=0)
        dist = np.sqrt(_dot_rows(dx, dx))
        g = dist - self.l_rsum
        gd = _dot_rows(dvv, dx) / dist
        if qi.size:
            nq = self.q_n
            g = np.concatenate([g, _dot_rows(x.take(qi, axis=0), nq) - self.q_off])
            gd = np.concatenate([gd, _dot_rows(v.take(qi, axis=0), nq)])
        return g, gd

    def list_keys(self) -> np.ndarray:
        n, npl = self.n, max(self.n_plates, 1)
        return np.concatenate([self.li * n + self.lj, self.n * self.n + self.qi * npl + self.qp])

    def contact_keys(self) -> np.ndarray:
        n, npl = self.n, max(self.n_plates, 1)
        return np.where(self.cplate, n * n + self.ci * npl + self.cj, self.ci * n + self.cj)

    def mark_active(self) -> None:
        """Which listed pairs are active contacts, and each contact's list entry (``clist``;
        -1 for a contact whose pair is not listed)."""
        lk = self.list_keys()
        self.lactive = np.zeros(lk.size, dtype=bool)
        self.clist = np.full(self.nc, -1, dtype=int)
        if not (self.nc and lk.size):
            return
        order = np.argsort(lk, kind="stable")
        pos = np.minimum(np.searchsorted(lk, self.contact_keys(), sorter=order), lk.size - 1)
        entry = order[pos]
        found = lk[entry] == self.contact_keys()
        self.clist[found] = entry[found]
        self.lactive[entry[found]] = True

    def list_pair(self, k: int) -> tuple[int, int, bool]:
        nl = self.li.size
        if k < nl:
            return int(self.li[k]), int(self.lj[k]), False
        return int(self.qi[k - nl]), int(self.qp[k - nl]), True

    def list_pairs(self, ks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`list_pair` of the list entries ``ks``: bodies ``i``, ``j`` (or plate) and
        whether ``j`` is a plate."""
        nl = self.li.size
        plate = ks >= nl
        if not plate.any():  # (particle pairs only)
            return self.li[ks].astype(int, copy=False), self.lj[ks].astype(int, copy=False), plate
        kp, kq = np.where(plate, 0, ks), np.where(plate, ks - nl, 0)
        i = np.where(plate, self.qi[kq] if self.qi.size else 0, self.li[kp] if nl else 0)
        j = np.where(plate, self.qp[kq] if self.qi.size else 0, self.lj[kp] if nl else 0)
        return i.astype(int), j.astype(int), plate

    # ------------------------------------------------------------ onset
    def open_at_start(self) -> None:
        """Pairs touching at t = 0 that are not separating: their contacts start at t = 0."""
        touching = (self.lg <= 0.0) | (self.lg <= TOUCH_TOL * np.concatenate([self.l_rsum, self.r[self.qi]]))
        k = (touching & (self.lgd <= 0.0)).nonzero()[0]
        if k.size:
            self.open_contacts(k, np.zeros(k.size), -self.lgd[k], at_start=True)

    def cluster_sizes(self, new_i, new_j, new_plate) -> np.ndarray:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        ii = np.concatenate([self.pp_i, np.asarray(new_i)[~np.asarray(new_plate, bool)]])
        jj = np.concatenate([self.pp_j, np.asarray(new_j)[~np.asarray(new_plate, bool)]])
        if not ii.size:
            return np.ones(self.n, dtype=int)
        graph = coo_matrix((np.ones(ii.size), (ii, jj)), shape=(self.n, self.n))
        labels = connected_components(graph, directed=False)[1]
        self._labels = labels
        return np.bincount(labels)[labels]

    def open_contacts(self, ks, s, vimp, at_start: bool = False) -> np.ndarray:
        """Open contacts for list entries ``ks`` with onsets ``s`` before the current time and
        impact velocities ``vimp``; returns their contact indices. Their law is fixed at the
        onset; the partial-step correction is applied by the caller."""
        ks = np.asarray(ks, dtype=int)
        ni, nj, npl = self.list_pairs(ks)
        if self.order_rules or self.cluster_scope:
            sizes = self.cluster_sizes(ni, nj, npl)[ni].tolist()
        else:
            sizes = [1] * ks.size
        gids, orders = [], []
        kind = "start" if at_start else "onset"
        vimp, s = np.asarray(vimp, dtype=float), np.asarray(s, dtype=float)
        for a, b, p, vi, sk, size in zip(
            ni.tolist(), nj.tolist(), npl.tolist(), vimp.tolist(), s.tolist(), sizes, strict=True
        ):
            base = self.scene.plate_law if p else self.scene.particle_law
            law = base.at_onset(vi, size)
            gid = self.law_id(law)
            gids.append(gid)
            orders.append(self.law_order[gid])
            t_on = self.t - sk
            self.records.append(
                ContactInterval(
                    a, b, p, t_on, None, vi, size, law.name or type(law).__name__, self.law_alpha[gid]
                )
            )
            self.events.append(SceneEvent(t_on, kind, len(self.records) - 1))
        k0 = self.nc
        m = ni.size
        rj = np.where(npl, 0.0, self.r[np.where(npl, 0, nj)])
        self.ci = np.concatenate([self.ci, ni])
        self.cj = np.concatenate([self.cj, nj])
        self.cplate = np.concatenate([self.cplate, npl])
        self.cgrp = np.concatenate([self.cgrp, np.array(gids, dtype=int)])
        self.crec = np.concatenate([self.crec, np.arange(len(self.records) - m, len(self.records))])
        self.W = np.concatenate([self.W, np.zeros(m)])
        self.zmax = np.concatenate([self.zmax, np.zeros(m)])
        self.eps = np.concatenate([self.eps, RELEASE_EPS * (self.r[ni] + rj)])
        border = np.array(orders)
        self.has_mem = np.concatenate([self.has_mem, border > 0])
        self.border = np.concatenate([self.border, border])
        self.c_ts = np.concatenate([self.c_ts, self.t - s])
        self.c_t1 = np.concatenate([self.c_t1, np.full(m, self.t)])
        self.c_A = np.concatenate([self.c_A, vimp])
        self.c_B = np.concatenate([self.c_B, np.zeros(m)])
        for name in ("z", "zd", "P", "wtot"):
            setattr(self, name, np.concatenate([getattr(self, name), np.zeros(m)]))
        self.nv = (
            np.concatenate([self.nv, np.zeros((m, self.d))]) if hasattr(self, "nv") else np.zeros((m, self.d))
        )
        self.nc += m
        self.lactive[ks] = True
        self.clist = np.concatenate([self.clist, ks])
        self.ccol = np.concatenate([self.ccol, np.full(m, -1)])
        if self.cluster_scope:  # (applied once the step's node is in the memory)
            self._switch_recs = np.concatenate([self._switch_recs, self.crec[k0:]])
        if at_start:
            self._groups()
        return np.arange(k0, self.nc)

    def law_id(self, law: ContactLaw) -> int:
        """The group of ``law`` (contacts of equal laws share one vectorised force call)."""
        gid = self.law_ids.get(law)
        if gid is None:
            gid = self.law_ids[law] = len(self.glaws)
            self.glaws.append(law)
            self.law_track.append(bool(law.tracks_max_overlap))
            self.law_mem.append(law.memory_order is not None)
            b = 0.0 if law.memory_order is None else float(law.memory_order)
            self.law_order.append(b)
            self.law_alpha.append(float(law.alpha) if isinstance(law, Fractional) else None)
            self.law_gammas = np.column_stack([self.law_gammas, _gamma(np.array([b + 1.0, b + 2.0]))])
        return gid

    def switch_cluster_orders(self) -> None:
        """The newest onset's fractional order replaces the order of every active fractional
        contact of its touching cluster (memory kept, re-read at the new order from each
        onset), as :meth:`fode.scenes.simulate.SceneEngine.switch_cluster_orders`."""
        recs, self._switch_recs = self._switch_recs, np.zeros(0, dtype=int)
        labels = getattr(self, "_labels", None)
        if labels is None or not recs.size:
            return
        is_new = np.isin(self.crec, recs)
        new = is_new.nonzero()[0]
        cols, switched, since = [], [], []
        for k in new:
            law = self.glaws[self.cgrp[k]]
            if not (isinstance(law, Fractional) and law.memory_order is not None):
                continue
            cluster = labels[self.ci[k]]
            t_on = self.records[self.crec[k]].t_on
            for c in (~is_new & self.has_mem).nonzero()[0]:
                old = self.glaws[self.cgrp[c]]
                if labels[self.ci[c]] != cluster or not isinstance(old, Fractional) or old == law:
                    continue
                col = int(self.ccol[c])
                self.mem.set_column_orders(np.array([col]), np.array([law.memory_order]))
                self.col_order[col] = law.memory_order
                self.cgrp[c] = self.law_id(law)
                self.border[c] = law.memory_order
                self.records[self.crec[c]].order_changes.append((float(t_on), float(law.alpha)))
                self.events.append(SceneEvent(float(t_on), "order-change", int(self.crec[c])))
                cols.append(col)
                switched.append(c)
                since.append(self.t - t_on)
        if cols:
            idx = np.array(cols)
            self.wt[idx] = self.mem.values_now()[idx]
            self._groups()
            P_old = self.P
            self.evaluate()
            # the new order acts from the onset that set it: its force difference over the
            # part of the step after that onset, on the switched contacts' pairs only
            ks = np.array(switched)
            dP = self.P[ks] - P_old[ks]
            s = np.array(since)
            self.pair_kick(ks, self.nv[ks], dP, dP, s)
            self.W[ks] += s * dP * self.zd[ks]
            self.evaluate()
            self.list_gaps()
            self.mem.set_current_left(self.column_values(self.zd))

    # ------------------------------------------------------------ release
    def close_contacts(self, ks: np.ndarray, t_off: np.ndarray, kind: str = "release") -> np.ndarray:
        """End contacts ``ks`` (at ``t_off``): records, released work, memory columns freed.
        Returns which of the contacts before were kept (a mask)."""
        ks = np.asarray(ks, dtype=int)
        for r, to, work, zm in zip(
            self.crec[ks].tolist(),
            np.asarray(t_off, dtype=float).tolist(),
            self.W[ks].tolist(),
            self.zmax[ks].tolist(),
            strict=True,
        ):
            rec = self.records[r]
            rec.t_off = to
            rec.work = work
            rec.elastic = 0.0
            rec.max_overlap = max(rec.max_overlap, zm)
            self.recorder.released_work += work
            self.events.append(SceneEvent(to, kind, r))
        cols = self.ccol[ks]
        cols = np.sort(cols[cols >= 0])
        if cols.size:  # the memory of a released contact is freed at once
            n_new = self.mem.ncols - cols.size
            src, dst = self.mem.remove_columns(cols)  # (the last columns fill the places)
            if src.size:
                new_index = np.arange(n_new + cols.size)
                new_index[src] = dst
                live = self.ccol >= 0
                self.ccol[live] = new_index[self.ccol[live]]
                self.wt[dst], self.col_order[dst] = self.wt[src], self.col_order[src]
            self.wt, self.col_order = self.wt[:n_new], self.col_order[:n_new]
        entries = self.clist[ks]
        self.lactive[entries[entries >= 0]] = False
        keep = np.ones(self.nc, dtype=bool)
        keep[ks] = False
        for name in (
            "ci", "cj", "cplate", "crec", "cgrp", "ccol", "clist", "W", "zmax", "eps", "has_mem",
            "border", "c_ts", "c_t1", "c_A", "c_B", "z", "zd", "P", "wtot", "nv",
        ):  # fmt: skip
            setattr(self, name, getattr(self, name)[keep])
        self.nc = int(np.count_nonzero(keep))
        self._columns()
        return keep

    # ------------------------------------------------------------ pair-local corrections
    def pair_kick(self, ks, nv, a0, a1, s) -> None:
        """Add to the bodies of contacts ``ks`` the effect of their force over the last ``s``
        of the step: ``P0`` at its start, ``P1`` at the step's end (per unit pair force along
        ``nv``): ``dv = s/2 (P0 + P1)``, ``dx = s^2/6 (2 P0 + P1)`` (trapezoid, and the
        position's moment of the linear force), each body by its mass and side."""
        dv = (0.5 * s * (a0 + a1))[:, None] * nv
        dx = (s * s / 6.0 * (2.0 * a0 + a1))[:, None] * nv
        rows, sign, sel = self._kick_rows(ks)
        self.kicked[rows] = True
        sm = (sign * self.m[rows])[:, None]  # (dv / -m on i: exactly -(dv / m))
        np.add.at(self.v, rows, dv[sel] / sm)
        np.add.at(self.x, rows, dx[sel] / sm)

    def _kick_rows(self, ks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The bodies that the pair forces of contacts ``ks`` act on, in the order i of the
        particle pairs, j of the particle pairs, the particles of plate contacts, the sign of
        the force on each (-1 on i of a particle pair), and the position in ``ks`` of each."""
        plate = self.cplate[ks]
        kp, kw = (~plate).nonzero()[0], plate.nonzero()[0]
        ipp = self.ci[ks[kp]]
        rows = np.concatenate([ipp, self.cj[ks[kp]], self.ci[ks[kw]]])
        sign = np.ones(rows.size)
        sign[: ipp.size] = -1.0
        return rows, sign, np.concatenate([kp, kp, kw])

    def add_forces(self, ks, dF) -> None:
        """Add the pair forces ``dF`` (shape (len(ks), d), along i -> j) of contacts ``ks`` to
        the accelerations now."""
        if not self.acc.flags.writeable:
            self.acc = self.acc.copy()
        rows, sign, sel = self._kick_rows(ks)
        np.add.at(self.acc, rows, dF[sel] * (sign[:, None] * self.inv_m[rows]))

    def memory_of(self, ks, t: float) -> np.ndarray:
        """:meth:`memory_now` of the contacts ``ks`` only."""
        w = np.zeros(ks.size)
        if not self.mem_idx.size:  # (no contact has a memory variable, nor a column)
            return w
        col = self.ccol[ks]
        has = col >= 0
        w[has] = self.wt[col[has]]
        part = self.has_mem[ks] & (self.c_t1[ks] > self.c_ts[ks])
        if part.any():
            k = ks[part]
            w[part] += partial_interval_memory(
                self.c_A[k],
                self.c_B[k],
                self.border[k],
                t - self.c_ts[k],
                t - self.c_t1[k],
                tuple(self.law_gammas[:, self.cgrp[k]]),
            )
        return w

    def refresh_kicked(self, in_acc: np.ndarray) -> None:
        """After the events of a step: the contacts and listed gaps of the bodies that the
        pair-local corrections moved, afresh (the others are unchanged); the accelerations
        take the change of those contacts' forces (``in_acc``: the contacts whose force they
        hold)."""
        kicked = self.kicked
        aff = (kicked[self.ci] | kicked[self.c_other]).nonzero()[0]
        if aff.size:
            z, zd, nv = self.geometry_of(aff, self.x, self.v)
            w = self.memory_of(aff, self.t)
            P = self._force_of(aff, z, zd, w)
            F_old = np.where(in_acc[aff, None], self.P[aff, None] * self.nv[aff], 0.0)
            self.add_forces(aff, P[:, None] * nv - F_old)
            self.z[aff], self.zd[aff], self.nv[aff], self.wtot[aff], self.P[aff] = z, zd, nv, w, P
            self.nfev += 1
        nl = self.li.size
        x, v = self.x, self.v
        pk = (kicked[self.li] | kicked[self.lj]).nonzero()[0]  # (listed particle pairs, then plates)
        if pk.size:
            a, b = self.li[pk], self.lj[pk]
            if self.d == 1:  # (:func:`_dot_rows` of one coordinate on the vectors)
                xs, vs = x[:, 0], v[:, 0]
                dx1 = xs[b] - xs[a]
                dist = np.sqrt(dx1 * dx1 + 0.0)
                self.lg[pk] = dist - self.l_rsum[pk]
                self.lgd[pk] = ((vs[b] - vs[a]) * dx1 + 0.0) / dist
            else:
                dx = x[b] - x[a]
                dist = np.sqrt(_dot_rows(dx, dx))
                self.lg[pk] = dist - self.l_rsum[pk]
                self.lgd[pk] = _dot_rows(v[b] - v[a], dx) / dist
        qk = kicked[self.qi].nonzero()[0]
        if qk.size:
            i, nq = self.qi[qk], self.nrm[self.qp[qk]]
            self.lg[nl + qk] = _dot_rows(x[i], nq) - self.q_off[qk]
            self.lgd[nl + qk] = _dot_rows(v[i], nq)
        kicked[:] = False

    def _law_split(self, grp: np.ndarray) -> list[tuple[int, np.ndarray | None]]:
        """The law groups present in ``grp`` (ascending) and the positions of each (None: all)."""
        if not grp.size:
            return []
        g0 = int(grp[0])
        if len(self.glaws) == 1:
            return [(g0, None)]
        first = grp == g0
        if first.all():
            return [(g0, None)]
        if len(self.glaws) == 2:  # (the two groups, ascending)
            g1 = 1 - g0
            split = [(g0, first.nonzero()[0]), (g1, (~first).nonzero()[0])]
            return split if g0 == 0 else split[::-1]
        return [(int(g), (grp == g).nonzero()[0]) for g in np.bincount(grp).nonzero()[0]]

    def _force_of(self, ks, z, zd, w, split=None) -> np.ndarray:
        """Forces of contacts ``ks`` at overlaps ``z``, rates ``zd`` and memories ``w`` (one
        call per law; ``split``: :meth:`_law_split` of ``ks``, if known)."""
        if split is None:
            split = self._law_split(self.cgrp[ks])
        if len(split) == 1:
            g = split[0][0]
            return self.glaws[g].force(
                z,
                zd,
                w=w if self.law_mem[g] else None,
                max_overlap=self.zmax[ks] if self.law_track[g] else None,
            )
        out = np.empty(len(ks))
        for g, pos in split:
            out[pos] = self.glaws[g].force(
                z[pos],
                zd[pos],
                w=w[pos] if self.law_mem[g] else None,
                max_overlap=self.zmax[ks[pos]] if self.law_track[g] else None,
            )
        return out

    def onset_corrections(self, new: np.ndarray, s: np.ndarray, split=None) -> None:
        """The force of new contacts over the last ``s`` of the step (their onset to now), by
        the predictor-corrector on that sub-interval, on their pairs only (``split``: see
        :meth:`_force_of`)."""
        z1, zd1, nv = self.geometry_of(new, self.x, self.v)
        A = self.c_A[new]
        b = self.border[new]
        P0 = self._force_of(new, np.zeros(new.size), A, np.zeros(new.size), split)
        # predictor: the end velocity with P0 over s
        mi = self.m[self.ci[new]]
        mj = np.where(self.cplate[new], np.inf, self.m[np.where(self.cplate[new], 0, self.cj[new])])
        zdP = zd1 - s * P0 * (1.0 / mi + 1.0 / mj)
        if (b > 0).any():
            with np.errstate(invalid="ignore"):
                wP = np.where(b > 0, A * s**b / _gamma(b + 1.0), 0.0)
        else:  # (no new contact has a memory)
            wP = np.zeros(new.size)
        PP = self._force_of(new, z1, zdP, wP, split)
        self.pair_kick(new, nv, P0, PP, s)
        self.W[new] = 0.5 * s * (P0 * A + PP * zdP)

    def release_corrections(self, ks, t_left, z0, zd0, w0, root=None) -> np.ndarray:
        """Release contacts ``ks`` whose overlap fell below ``-eps`` in ``[t_left, now]``: locate
        ``t_off`` (unless ``root``, its ``(s, rate)`` from :func:`hermite_root`, is given),
        take their force over ``[t_off, now]`` back from their pairs and their work; returns
        ``t_off``."""
        hs = np.maximum(self.t - t_left, 1e-300)
        e = self.eps[ks]
        if root is None:
            root = hermite_root(z0 + e, zd0, self.z[ks] + e, self.zd[ks], hs)
        s_root, rate = root
        s = hs - s_root
        u = s_root / hs
        w_off = w0 + u * (self.wtot[ks] - w0)
        P_off = self._force_of(ks, -e, rate, w_off)
        P1 = self.P[ks]
        self.pair_kick(ks, self.nv[ks], -P_off, -P1, s)
        self.W[ks] -= 0.5 * s * (P_off * rate + P1 * self.zd[ks])
        return t_left + s_root

    # ------------------------------------------------------------ one step
    def step(self) -> None:
        """One step of length h (pece), then the local events of its pairs."""
        h, t = self.h, self.t
        T = t + h
        x0, v0, W0, acc0 = self.x, self.v, self.W, self.acc
        z0, zd0, P0, w0 = self.z, self.zd, self.P, self.wtot
        nc = self.nc
        # predictor
        xP = x0 + h * v0
        vP = v0 + h * acc0
        if self.lc.size:
            K, wts = self.mem.known(h)
            fm = self.column_values(zd0)
            wtP = K + wts.cP * fm
        else:
            wtP = self.wt
        if nc:
            zP, zdP, nvP = self.geometry(xP, vP)
            PP = self.forces(zP, zdP, self.memory_now(T, wtP))
            accP = self.accelerations(PP, nvP)
            self.W = W0 + 0.5 * h * (P0 * zd0 + PP * zdP)
            if self.lc.size:
                self.wt = K + wts.cL * fm + wts.cR * self.column_values(zdP)
        else:
            accP = self.grav
        self.nfev += 1
        self.x = x0 + 0.5 * h * (v0 + vP)
        self.v = v0 + 0.5 * h * (acc0 + accP)
        self.t = T
        self.nsteps += 1
        self.contact_steps += nc
        lg0, lgd0 = self.lg, self.lgd
        self.evaluate()
        if nc:
            np.maximum(self.zmax, self.z, out=self.zmax)
            for idx in (idx for idx, tr in zip(self.gidx, self.gtrack, strict=True) if tr):
                rising = idx[(zd0[idx] > 0) & (self.zd[idx] <= 0)]
                if rising.size:
                    self.zmax[rising] = np.maximum(
                        self.zmax[rising], self._peak(z0[rising], zd0[rising], rising)
                    )
        self.list_gaps()
        if self.events_possible(lgd0):
            self.handle_events(t, lg0, lgd0, z0, zd0, w0)
        # the memory: the new node, then the columns of the contacts opened in this step
        if self.memory_laws:
            f = self.column_values(self.zd)
            self.mem.push(h, f)
            self.flush_pending(f)

    def column_values(self, f: np.ndarray) -> np.ndarray:
        """Per memory column: the value ``f`` of its contact."""
        out = np.zeros(self.mem.ncols)
        out[self.lc_col] = f if self.lc.size == f.size else f[self.lc]
        return out

    def _columns(self) -> None:
        """The contacts that have a memory column (``lc``) and their columns (``lc_col``)."""
        self.lc = (self.ccol >= 0).nonzero()[0]
        self.lc_col = self.ccol[self.lc]

    def flush_pending(self, pushed: np.ndarray | None = None) -> None:
        """Memory columns (value 0, lower terminal now) for the contacts opened in the step
        just taken, their rate now as the value going forward; then the order switches.
        ``pushed``: the column values of the node just pushed (``column_values(zd)``), if known."""
        pending = (self.has_mem & (self.ccol < 0)).nonzero()[0]
        if pending.size:
            need = self.border[pending]
            n0 = self.mem.ncols
            self.mem.add_columns(np.zeros(pending.size), need)
            self.wt = np.concatenate([self.wt, np.zeros(pending.size)])
            self.col_order = np.concatenate([self.col_order, need])
            self.ccol[pending] = n0 + np.arange(pending.size)
            self._columns()
            # (the old columns' values now are the ones just pushed, if given)
            f = self.column_values(self.zd) if pushed is None else np.concatenate([pushed, self.zd[pending]])
            self.mem.set_current_left(f)
        if self._switch_recs.size:
            self.switch_cluster_orders()

    def _peak(self, z0, zd0, ks) -> np.ndarray:
        """Largest overlap on the step's cubic Hermite (contacts whose overlap turned in it)."""
        h = self.h
        g0, d0, g1, d1 = -z0, -zd0, -self.z[ks], -self.zd[ks]
        u = _cubic_argmin(g0, d0, g1, d1, h)
        return -_hermite(g0, d0, g1, d1, h, u)[0]

    def events_possible(self, lgd0) -> bool:
        """Some free listed pair is below contact or turned towards it in the step, or some
        contact is past its release (else the step has no event: a quick test of few calls)."""
        maybe = (self.lg < 0.0) | ((lgd0 < 0.0) & (self.lgd > 0.0))
        maybe &= ~self.lactive
        return bool(maybe.any()) or bool(self.nc and (self.z < -self.eps).any())

    def handle_events(self, t, lg0, lgd0, z0, zd0, w0) -> None:
        """Onsets (free listed pairs whose gap crossed or dipped below 0) and releases
        (overlap below -eps) of the step just taken, each corrected on its pair only.

        A correction moves the bodies of its pair, and can so close the gap of another listed
        pair of one of them within the same step: such onsets are located in further passes
        (on the pair's cubic from its gap at the step's start to its refreshed gap now), until
        none is left. Releases the corrections cause are found in the next step."""
        self._events_pass(t, lg0, lgd0, z0, zd0, w0, releases=True)
        for _ in range(MAX_KICK_PASSES):
            if not (~self.lactive & (self.lg < 0.0) & (lg0 >= 0.0)).any():
                return
            self._events_pass(t, lg0, lgd0, z0, zd0, w0, releases=False)
        late = ~self.lactive & (self.lg < -self.touch) & (lg0 >= 0.0)
        if late.any():
            k = int(late.nonzero()[0][0])
            a, b, p = self.list_pair(k)
            self.failure = (
                f"the onset corrections of one step kept closing gaps (contact {a}-"
                f"{'plate ' if p else ''}{b} at t = {self.t}) after {MAX_KICK_PASSES} passes; reduce h"
            )

    def _events_pass(self, t, lg0, lgd0, z0, zd0, w0, releases: bool) -> None:
        """One pass of :meth:`handle_events` (``releases=False``: onsets only)."""
        lg1, lgd1 = self.lg, self.lgd
        free = ~self.lactive
        # (a free pair overlapping deeper than the touch tolerance is never passed over: it is
        # an onset, or, if it overlapped at the step's start already, a missed one below)
        crossed = free & (lg1 < 0.0) & ((lg0 >= 0.0) | (lg1 < lg0) | (lg1 < -self.touch))
        if not releases:  # (a later pass: the gaps the corrections closed)
            crossed &= lg0 >= 0.0
        dip = free & (lg1 >= 0.0) & (lgd0 < 0.0) & (lgd1 > 0.0) & (lg0 > 0.0)
        if dip.any():
            kd = dip.nonzero()[0]
            u_min = _cubic_argmin(lg0[kd], lgd0[kd], lg1[kd], lgd1[kd], self.h)
            hit = _hermite(lg0[kd], lgd0[kd], lg1[kd], lgd1[kd], self.h, u_min)[0] < 0.0
            crossed[kd[hit]] = True
        n_old = self.nc
        in_acc = np.ones(n_old, dtype=bool)  # (the contacts whose forces self.acc holds)
        ks = crossed.nonzero()[0]
        old_gone = (self.z < -self.eps).nonzero()[0] if n_old and releases else ks[:0]
        if not (ks.size or old_gone.size):
            return
        # one root solve for the onsets and the releases of the step's contacts
        e = self.eps[old_gone]
        roots, rates = hermite_root(
            np.concatenate([np.maximum(lg0[ks], 0.0), z0[old_gone] + e]),
            np.concatenate([lgd0[ks], zd0[old_gone]]),
            np.concatenate([lg1[ks], self.z[old_gone] + e]),
            np.concatenate([lgd1[ks], self.zd[old_gone]]),
            self.h,
        )
        gone, t_off = old_gone, ks[:0] * 0.0
        if old_gone.size:
            root = (roots[ks.size :], rates[ks.size :])
            t_off = self.release_corrections(
                old_gone, np.full(old_gone.size, t), z0[old_gone], zd0[old_gone], w0[old_gone], root
            )
        if ks.size:
            before = lg0[ks]
            if (before < -self.kick_tol).any():
                k = int(ks[np.argmin(before)])
                a, b, p = self.list_pair(k)
                self.failure = (
                    f"missed the onset of contact {a}-{'plate ' if p else ''}{b} before t = {t}; reduce h"
                )
            rate = rates[: ks.size]
            s = self.h - roots[: ks.size]
            new = self.open_contacts(ks, s, -rate)
            split = self._law_split(self.cgrp[new])
            self.onset_corrections(new, s, split)
            in_acc = np.concatenate([in_acc, np.zeros(new.size, dtype=bool)])
            self.after_kick(new, s, split)
            # a contact that opened and closed in this step (a graze)
            graze = new[self.z[new] < -self.eps[new]]
            if graze.size:
                t_g = self.release_corrections(
                    graze,
                    self.t - s[graze - n_old],
                    np.zeros(graze.size),
                    -rate[graze - n_old],
                    np.zeros(graze.size),
                )
                gone, t_off = np.concatenate([gone, graze]), np.concatenate([t_off, t_g])
        if gone.size:
            held = gone[in_acc[gone]]
            if held.size:  # their forces leave the accelerations
                self.add_forces(held, -self.P[held, None] * self.nv[held])
            in_acc = in_acc[self.close_contacts(gone, t_off)]
        if ks.size or gone.size:  # the kicked bodies moved: their contacts and gaps afresh
            self._groups()
            self.refresh_kicked(in_acc)

    def after_kick(self, new: np.ndarray, s: np.ndarray, split=None) -> None:
        """After the onset corrections: the new contacts' state now (overlap, rate, memory
        ``c(t)`` with ``zdot`` linear from the onset to its rate now, force), for their
        release test; the other contacts are evaluated afresh once all events are done."""
        z, zd, nv = self.geometry_of(new, self.x, self.v)
        self.c_B[new] = np.where(s > 0, (zd - self.c_A[new]) / np.where(s > 0, s, 1.0), 0.0)
        b = self.border[new]
        if (b > 0).any():
            w = np.where(b > 0, partial_interval_memory(self.c_A[new], self.c_B[new], b, s, 0.0 * s), 0.0)
        else:  # (no new contact has a memory)
            w = np.zeros(new.size)
        self.z[new], self.zd[new], self.nv[new], self.wtot[new] = z, zd, nv, w
        self.P[new] = self._force_of(new, z, zd, w, split)

    # ------------------------------------------------------------ the step loop
    def needs_rebuild(self) -> bool:
        """A body may have moved half the skin since the list was built, by the end of the next
        step (a bound from the largest coordinate displacement, speed and acceleration)."""
        root_d = math.sqrt(self.d)
        disp = root_d * float(np.abs(self.x - self.x_build).max())
        vmax = root_d * float(np.abs(self.v).max())
        amax = root_d * float(np.abs(self.acc).max())
        return disp + self.h * vmax + 0.5 * self.h * self.h * amax >= 0.5 * self.skin

    @property
    def now(self) -> float:  # type: ignore[override]
        """The time reached."""
        return self.t

    def run(self, t_end: float, progress: bool = False, interrupt=None) -> tuple[int, str]:
        """Step until ``t_end`` (or a stop); returns ``(status, message)``
        (:meth:`fode.scenes.simulate._EngineBase.run`)."""
        self.failure = None
        return super().run(t_end, progress, interrupt)

    def advance(self, t_end: float) -> tuple[int, str] | None:
        """One step of the run towards ``t_end`` (compiled or on floats where it is quiet);
        returns ``(status, message)`` when the run must stop, else None."""
        if self.nsteps >= self.max_steps:
            return STATUS_FAILED, f"max_steps = {self.max_steps} reached at t = {self.t}"
        if self.needs_rebuild():
            self.build_list()
        h_full = self.h
        self.h = min(h_full, t_end - self.t)  # (the last step lands on t_end)
        if self.quiet is None or not self.quiet.advance(t_end):
            self.step()  # (a step that may have events, or the numpy path)
        self.h = h_full
        if not (np.isfinite(self.v).all() and np.isfinite(self.x).all()):
            return STATUS_FAILED, f"the solution became non-finite at t = {self.t:.10g}"
        if self.failure:
            return STATUS_FAILED, self.failure
        return self.end_step(self.t, t_end, self.x, self.v, self.nc, self.nsteps, self.record_state)

    def record_state(self) -> None:
        """Keep the state now (:class:`fode.scenes.recording.Recorder`)."""
        self.recorder.record(self.t, self.x, self.v, self.W, self.z, self.ledger)

    def result(self, status: int, message: str, wall_time: float) -> SceneResult:
        """Record the final state, close the active contacts' records, build the result."""
        if self.recorder.last_t != self.t:
            self.record_state()
        for k in range(self.nc):
            rec = self.records[self.crec[k]]
            law = self.glaws[self.cgrp[k]]
            rec.work = float(self.W[k])
            rec.elastic = float(elastic_energy(law, self.z[k : k + 1], self.zmax[k : k + 1])[0])
            rec.max_overlap = max(rec.max_overlap, float(self.zmax[k]), float(self.z[k]))
        return scene_result(self, status, message, wall_time, self.r, self.nsteps, self.nfev, 0)
