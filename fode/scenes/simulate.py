"""Multiparticle simulation of a :class:`~fode.scenes.model.Scene` (paper Eq. 1, no rotation).

The state integrated by :class:`fode.CaputoStepper` is the multi-order Caputo system of the
design notes::

    x_i' = v_i,   m_i v_i' = m_i g + sum_c P_c e_c          (order 1)
    D^(1-a_c) w_c = zdot_c,  w_c(t*_c) = 0                  (one per active fractional contact,
                                                             lower terminal = its onset t*_c)
    W_c' = P_c zdot_c,  W_c(t*_c) = 0                      (order 1: work absorbed by contact c)

Contacts come and go: the onset of a contact (a gap reaching 0) and its release (the overlap
returning to 0, or the force to 0 with ``release="force"``) are event components of every
step, located by the stepper (the step is re-taken with the exact shortened length); the
contact's components are added at its onset and removed at its release. Candidate pairs for
the onset events come from a neighbour search (:mod:`fode.scenes.neighbours`) with a margin
of twice the distance the fastest pair can close in 8 steps, reused (Verlet-list style) until
the particles may have used up that margin; a free pair found overlapping is an error. Walton-Braun contacts also get a turning-point event
(``zdot = 0``) so that the running maximum overlap is exact.

Energy bookkeeping (checked by the tests): ``E_kin + E_grav + sum_c W_c = E(0)`` up to the
solver error. Per contact, ``dissipated = W_c - U_c`` with the stored elastic energy
``U_c`` of the law: ``k z^2/2`` (linear, fractional with alpha = 0), ``2/5 k z^(5/2)``
(Kuwabara-Kono), ``k_u (z - z_p)^2 / 2`` with ``z_p`` from the running maximum
(Walton-Braun: the energy an unloading would return). For a fractional contact with
0 < alpha <= 1 the split of W_c into stored and dissipated energy is not unique: ``U_c = 0``
is reported, so its ``dissipated`` is the whole absorbed work (exact once it has released).

Release tolerance: a contact releases when its overlap falls to ``-eps`` with
``eps = 1e-12 (r_i + r_j)``, so touching contacts at rest (round-off overlaps) do not flicker.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from fode.contact.laws import ContactLaw, Fractional, KuwabaraKono, LinearSpringDashpot, WaltonBraun
from fode.scenes.model import TOUCH_TOL, Scene
from fode.scenes.neighbours import particle_pairs, plate_pairs

__all__ = ["simulate", "SceneResult", "ContactInterval", "SceneEvent", "default_step",
           "binary_contact_time", "elastic_energy"]

#: relative release tolerance (of the sum of the radii)
RELEASE_EPS = 1e-12


# --------------------------------------------------------------------------- results
@dataclass
class ContactInterval:
    """One contact from onset ``t_on`` to release ``t_off`` (None: still active at the end).

    ``j`` is a particle index, or a plate index when ``plate`` is True. ``order`` is the
    fractional order alpha of the contact (None for the other laws); ``work`` the energy the
    contact absorbed (at release, or at the end), ``dissipated = work - elastic``."""

    i: int
    j: int
    plate: bool
    t_on: float
    t_off: float | None
    impact_velocity: float
    cluster_size: int
    law: str
    order: float | None
    max_overlap: float = 0.0
    work: float = 0.0
    elastic: float = 0.0
    #: ``(t, order)`` for every change of order after the onset (``order_scope="cluster"``)
    order_changes: list = field(default_factory=list)

    @property
    def dissipated(self) -> float:
        return self.work - self.elastic

    @property
    def label(self) -> str:
        return f"{self.i}-plate{self.j}" if self.plate else f"{self.i}-{self.j}"

    @property
    def pair(self) -> tuple[int, int | str]:
        return (self.i, f"plate{self.j}") if self.plate else (self.i, self.j)

    def duration(self, t_end: float) -> float:
        return (self.t_off if self.t_off is not None else t_end) - self.t_on

    def as_dict(self) -> dict:
        return {"pair": self.label, "i": self.i, "j": self.j, "plate": self.plate,
                "t_on": self.t_on, "t_off": self.t_off, "impact_velocity": self.impact_velocity,
                "cluster_size": self.cluster_size, "law": self.law, "order": self.order,
                "max_overlap": self.max_overlap, "work": self.work, "elastic": self.elastic,
                "dissipated": self.dissipated, "order_changes": [list(c) for c in self.order_changes]}


@dataclass
class SceneEvent:
    """``kind``: "start" (touching at t0), "onset", "release", "late-release" (an overlap
    found below -eps after a step whose event missed it; the release is recorded then), or
    "order-change" (``order_scope="cluster"``: a new onset changed this contact's order)."""

    t: float
    kind: str
    contact: int  # index into SceneResult.contacts

    def as_dict(self) -> dict:
        return {"t": self.t, "kind": self.kind, "contact": self.contact}


@dataclass
class SceneResult:
    """Trajectories ``x``, ``v`` (shape (len(t), n, dim)), ``energies`` (arrays over ``t``:
    kinetic, gravity, elastic, work, dissipated, total), the contact intervals and the
    located events. ``status``: 0 reached t_end, 1 stopped because all particles separate for
    good (``stop_when_separated``), -1 failed (``message`` says why)."""

    scene: Scene
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    energies: dict[str, np.ndarray]
    contacts: list[ContactInterval]
    events: list[SceneEvent]
    status: int
    message: str
    h: float
    n_steps: int
    nfev: int
    contact_steps: int
    wall_time: float
    extra: dict[str, Any] = field(default_factory=dict)
    #: conditions under which the result leaves the contact models' range of validity, e.g.
    #: overlaps comparable to the radii (a creeping fractional contact under a steady load)
    warnings: list[str] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return self.status >= 0

    @property
    def energy_error(self) -> float:
        """max |E_total(t) - E_total(0)| relative to the largest kinetic energy of the run
        (the gravitational potential has an arbitrary zero, so it does not set the scale)."""
        e = self.energies
        scale = max(float(np.max(e["kinetic"])), float(np.max(np.abs(e["work"]))), 1e-300)
        return float(np.max(np.abs(e["total"] - e["total"][0])) / scale)

    @property
    def energy_ratio(self) -> float:
        """Final over initial kinetic energy (paper Fig. 7)."""
        k = self.energies["kinetic"]
        return float(k[-1] / k[0]) if k[0] > 0 else math.inf

    def active_at(self, t: float) -> list[ContactInterval]:
        return [c for c in self.contacts
                if c.t_on <= t and (c.t_off is None or c.t_off > t)]

    def summary(self) -> dict:
        e = self.energies
        return {"scene": self.scene.name, "status": self.status, "message": self.message,
                "t_end": float(self.t[-1]), "h": self.h, "n_steps": self.n_steps,
                "nfev": self.nfev, "contact_steps": self.contact_steps,
                "wall_time_s": self.wall_time, "n_contacts": len(self.contacts),
                "energy_initial": float(e["total"][0]), "kinetic_final": float(e["kinetic"][-1]),
                "energy_ratio": self.energy_ratio, "energy_error": self.energy_error,
                "dissipated_total": float(e["dissipated"][-1]), "warnings": list(self.warnings)}

    def as_dict(self, trajectories: bool = False) -> dict:
        out = {"summary": self.summary(),
               "contacts": [c.as_dict() for c in self.contacts],
               "events": [ev.as_dict() for ev in self.events],
               "final_positions": self.x[-1].tolist(), "final_velocities": self.v[-1].tolist()}
        if trajectories:
            out["t"] = self.t.tolist()
            out["x"] = self.x.tolist()
            out["v"] = self.v.tolist()
            out["energies"] = {k: v.tolist() for k, v in self.energies.items()}
        return out


# --------------------------------------------------------------------------- law helpers
def elastic_energy(law: ContactLaw, z: np.ndarray, max_overlap: np.ndarray | None = None
                   ) -> np.ndarray:
    """Stored elastic energy of contacts of ``law`` at overlap ``z`` (see the module doc)."""
    z = np.asarray(z, dtype=float)
    if isinstance(law, LinearSpringDashpot):
        return 0.5 * law.k * z * z
    if isinstance(law, KuwabaraKono):
        return 0.4 * law.k * np.abs(z) ** 2.5
    if isinstance(law, WaltonBraun):
        zm = z if max_overlap is None else np.maximum(np.asarray(max_overlap, float), z)
        d = np.maximum(z - law.plastic_overlap(zm), 0.0)
        return 0.5 * law.k_unload * d * d
    if isinstance(law, Fractional) and not callable(law.alpha) and law.alpha == 0.0:
        return 0.5 * law.k * z * z
    return np.zeros_like(z)


def binary_contact_time(law: ContactLaw, mass: float, speed: float) -> float:
    """Estimate of one binary contact's duration (sets the default step size).

    Linear: ``pi / omega``; Walton-Braun: ``pi/2 (sqrt(m/k) + sqrt(m/k_u))``; fractional:
    ``pi T`` with ``T = (K/m)^(-1/(2-a))`` (the exact time is 3.14..3.9 T for a < 0.4);
    Kuwabara-Kono: ``3.2 Z / v`` with the Hertz length ``Z = (m v^2 / k)^(2/5)``."""
    if isinstance(law, Fractional):
        a = law.alpha(impact_velocity=speed, cluster_size=1) if callable(law.alpha) else law.alpha
        law = Fractional(law.k, law.c, a)
        K = law.c ** a * law.k ** (1.0 - a)
        return math.pi * (K / mass) ** (-1.0 / (2.0 - a))
    if isinstance(law, LinearSpringDashpot):
        gamma = law.c / (2 * mass)
        w2 = law.k / mass - gamma ** 2
        return math.pi / math.sqrt(w2) if w2 > 0 else math.pi * math.sqrt(mass / law.k)
    if isinstance(law, WaltonBraun):
        return 0.5 * math.pi * (math.sqrt(mass / law.k) + math.sqrt(mass / law.k_unload))
    if isinstance(law, KuwabaraKono):
        v = max(speed, 1e-6)
        return 3.2 * (mass * v * v / law.k) ** 0.4 / v
    raise ValueError(f"no contact-time estimate for law {law!r}; pass h explicitly")


def default_step(scene: Scene, steps_per_contact: int = 50) -> float:
    """``h = t_c / steps_per_contact`` for the shortest binary contact of the scene."""
    m = scene.masses
    v = scene.velocities
    g = float(np.linalg.norm(scene.gravity))
    speed = 2.0 * float(np.max(np.linalg.norm(v, axis=1))) + math.sqrt(2 * g * 0.1)
    speed = max(speed, 1e-3)
    times = []
    if scene.n_particles > 1:
        m_red = float(np.min(m)) / 2.0
        times.append(binary_contact_time(scene.particle_law, m_red, speed))
    if scene.plates:
        times.append(binary_contact_time(scene.plate_law, float(np.min(m)), speed))
    if not times:
        return math.inf
    return min(times) / steps_per_contact


# --------------------------------------------------------------------------- simulation
class _Geometry:
    """Fixed data of a scene and the overlap/normal of contacts given as index arrays."""

    def __init__(self, scene: Scene) -> None:
        self.n, self.d = scene.n_particles, scene.dim
        self.r = scene.radii
        self.m = scene.masses
        self.pts, self.nrm = scene.plate_points, scene.plate_normals
        self.offset = np.einsum("pk,pk->p", self.pts, self.nrm) if len(scene.plates) else np.zeros(0)

    def pair_gap(self, x: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        if self.d == 1:
            return np.abs(x[j, 0] - x[i, 0]) - self.r[i] - self.r[j]
        dx = x[j] - x[i]
        return np.sqrt(np.einsum("ck,ck->c", dx, dx)) - self.r[i] - self.r[j]

    def plate_gap(self, x: np.ndarray, i: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.einsum("ck,ck->c", x[i], self.nrm[p]) - self.offset[p] - self.r[i]


class _Contacts:
    """The active contacts: index arrays, law groups and component slots in the state."""

    def __init__(self, geo: _Geometry) -> None:
        self.geo = geo
        self.items: list[dict] = []  # i, j, plate, law, w, W, rec; zmax lives in self.zmax
        self.zmax = np.zeros(0)
        self.rebuild()

    def rebuild(self, zmax: np.ndarray | None = None) -> None:
        it, geo = self.items, self.geo
        self.n = len(it)
        if zmax is not None:
            self.zmax = zmax
        self.i = np.array([c["i"] for c in it], dtype=int)
        self.j = np.array([c["j"] for c in it], dtype=int)
        self.plate = np.array([c["plate"] for c in it], dtype=bool)
        self.W = np.array([c["W"] for c in it], dtype=int)
        self.pp = np.flatnonzero(~self.plate)
        self.pw = np.flatnonzero(self.plate)
        self.pp_i, self.pp_j = self.i[self.pp], self.j[self.pp]
        self.pw_i, self.pw_p = self.i[self.pw], self.j[self.pw]
        self.pw_n = geo.nrm[self.pw_p] if self.pw.size else np.zeros((0, geo.d))
        rj = np.zeros(self.n)
        rj[self.pp] = geo.r[self.pp_j]
        self.eps = RELEASE_EPS * (geo.r[self.i] + rj)
        self.rsum = geo.r[self.pp_i] + geo.r[self.pp_j]
        groups: dict[Any, list[int]] = {}
        for k, c in enumerate(it):
            groups.setdefault(c["law"], []).append(k)
        self.groups = []
        for law, idx in groups.items():
            idx = np.array(idx, dtype=int)
            w = np.array([it[k]["w"] for k in idx], dtype=int) if law.memory_order is not None else None
            self.groups.append((law, idx, w, law.tracks_max_overlap))
        self.wb = np.array([k for k, c in enumerate(it) if c["law"].tracks_max_overlap], dtype=int)
        self.mem_slots = np.array([c["w"] for c in it if c["w"] >= 0], dtype=int)
        self.mem_of = np.array([k for k, c in enumerate(it) if c["w"] >= 0], dtype=int)
        n = geo.n
        self.keys_pp = self.pp_i * n + self.pp_j
        self.keys_pw = self.pw_i * max(len(geo.offset), 1) + self.pw_p

    def geometry(self, x: np.ndarray, v: np.ndarray):
        """Overlap z, rate zdot and unit normal (from i towards j; the plate normal)."""
        geo = self.geo
        z = np.empty(self.n)
        zd = np.empty(self.n)
        nv = np.empty((self.n, geo.d))
        if self.pp.size:
            i, j = self.pp_i, self.pp_j
            if geo.d == 1:
                dx = x[j, 0] - x[i, 0]
                e = np.sign(dx)
                z[self.pp] = self.rsum - np.abs(dx)
                zd[self.pp] = -(v[j, 0] - v[i, 0]) * e
                nv[self.pp, 0] = e
            else:
                dx = x[j] - x[i]
                dist = np.sqrt(np.einsum("ck,ck->c", dx, dx))
                e = dx / dist[:, None]
                z[self.pp] = self.rsum - dist
                zd[self.pp] = -np.einsum("ck,ck->c", v[j] - v[i], e)
                nv[self.pp] = e
        if self.pw.size:
            i, p = self.pw_i, self.pw_p
            z[self.pw] = geo.r[i] - (np.einsum("ck,ck->c", x[i], self.pw_n) - geo.offset[p])
            zd[self.pw] = -np.einsum("ck,ck->c", v[i], self.pw_n)
            nv[self.pw] = self.pw_n
        return z, zd, nv

    def forces(self, y: np.ndarray, z: np.ndarray, zd: np.ndarray) -> np.ndarray:
        P = np.empty(self.n)
        for law, idx, wslots, tracks in self.groups:
            P[idx] = law.force(z[idx], zd[idx], w=None if wslots is None else y[wslots],
                               max_overlap=self.zmax[idx] if tracks else None)
        return P

    def plastic_release(self, z: np.ndarray) -> np.ndarray:
        """``z - z_p`` of the Walton-Braun contacts (the unloading line reaches zero there)."""
        out = np.empty(self.wb.size)
        for pos, k in enumerate(self.wb):
            law = self.items[k]["law"]
            out[pos] = z[k] - float(law.plastic_overlap(max(self.zmax[k], z[k])))
        return out


def simulate(scene: Scene, t_end: float, *, h: float | None = None, steps_per_contact: int = 50,
             method: str = "pece", record_every: int = 1, stop_when_separated: bool = False,
             max_steps: int = 10_000_000, soe_tol: float = 1e-10, history: str = "auto",
             progress: bool = False) -> SceneResult:
    """Integrate ``scene`` from t = 0 to ``t_end`` with step ``h`` (default
    :func:`default_step`), every contact onset and release a located event.

    ``record_every``: keep every k-th step (and every step with an event, and the last).
    ``stop_when_separated``: stop (status 1) once no contact is active, gravity is zero and
    every pair of particles (and every particle and plate) moves apart, so that no contact
    can ever happen again (free motion on straight lines). ``history``/``soe_tol`` go to the
    stepper. Returns a :class:`SceneResult`.
    """
    from fode.solvers.stepper import CaputoStepper

    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a fode.scenes.Scene, got {type(scene).__name__}")
    t_end = float(t_end)
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be finite and in (0, inf), got {t_end!r}")
    if h is None:
        h = default_step(scene, steps_per_contact)
        if not math.isfinite(h):
            h = t_end / 100.0
    h = float(h)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"h must be finite and in (0, inf), got {h!r}")
    if int(record_every) < 1:
        raise ValueError(f"record_every must be an integer >= 1, got {record_every!r}")
    start_clock = time.perf_counter()

    geo = _Geometry(scene)
    n, d = geo.n, geo.d
    nd = n * d
    r, m = geo.r, geo.m
    grav = np.asarray(scene.gravity, dtype=float)
    g_norm = float(np.linalg.norm(grav))
    n_plates = len(scene.plates)
    pts, nrm = geo.pts, geo.nrm
    release_force = scene.release == "force"
    C = _Contacts(geo)
    records: list[ContactInterval] = []
    events: list[SceneEvent] = []
    released_work = [0.0]

    def rhs(t, y):
        x = y[:nd].reshape(n, d)
        v = y[nd:2 * nd].reshape(n, d)
        dy = np.empty_like(y)
        dy[:nd] = y[nd:2 * nd]
        acc = np.broadcast_to(grav, (n, d)).copy()
        if C.n:
            z, zd, nv = C.geometry(x, v)
            P = C.forces(y, z, zd)
            Fv = P[:, None] * nv
            for k in range(d):
                fk = np.zeros(n)
                if C.pp.size:  # -P e on i, +P e on j (e points from i to j)
                    fk -= np.bincount(C.pp_i, weights=Fv[C.pp, k], minlength=n)
                    fk += np.bincount(C.pp_j, weights=Fv[C.pp, k], minlength=n)
                if C.pw.size:  # a plate pushes along its normal
                    fk += np.bincount(C.pw_i, weights=Fv[C.pw, k], minlength=n)
                acc[:, k] += fk / m
            if C.mem_slots.size:
                dy[C.mem_slots] = zd[C.mem_of]
            dy[C.W] = P * zd
        dy[nd:2 * nd] = acc.ravel()
        return dy

    x0, v0 = scene.positions, scene.velocities
    y0 = np.concatenate([x0.ravel(), v0.ravel()])
    if history == "auto" and not any(_may_have_memory(law) for law in
                                     (scene.particle_law, scene.plate_law) if law is not None):
        history = "direct"  # only order-1 components: no memory to compress
    st = CaputoStepper(rhs, 0.0, y0, np.ones(2 * nd), method=method, history=history,
                       soe_tol=soe_tol)

    def cluster_sizes(new_pairs: list[tuple[int, int, bool, float]]) -> np.ndarray:
        """Number of particles in the touching cluster (active contacts) of every particle."""
        ii = list(C.pp_i) + [p[0] for p in new_pairs if not p[2]]
        jj = list(C.pp_j) + [p[1] for p in new_pairs if not p[2]]
        if not ii:
            return np.ones(n, dtype=int)
        graph = coo_matrix((np.ones(len(ii)), (ii, jj)), shape=(n, n))
        _, labels = connected_components(graph, directed=False)
        return np.bincount(labels)[labels]

    def start_contacts(new: list[tuple[int, int, bool, float]], kind: str) -> None:
        """Open contacts (i, j, plate, impact_velocity) at st.t and add their components."""
        if not new:
            return
        sizes = cluster_sizes(new)
        y0s, orders, owners = [], [], []
        for a, b, p, vimp in new:
            base = scene.plate_law if p else scene.particle_law
            law = base.at_onset(float(vimp), int(sizes[a]))
            order = float(law.alpha) if isinstance(law, Fractional) else None
            records.append(ContactInterval(a, b, p, float(st.t), None, float(vimp), int(sizes[a]),
                                           law.name or type(law).__name__, order))
            events.append(SceneEvent(float(st.t), kind, len(records) - 1))
            item = {"i": a, "j": b, "plate": p, "law": law, "w": -1, "W": -1,
                    "rec": len(records) - 1}
            C.items.append(item)
            if law.memory_order is not None:
                y0s.append(0.0)
                orders.append(law.memory_order)
                owners.append((item, "w"))
            y0s.append(0.0)
            orders.append(1.0)
            owners.append((item, "W"))
        n_old = C.n
        idx = st.add_components(np.array(y0s), np.array(orders))
        for (item, key), k in zip(owners, np.atleast_1d(idx)):
            item[key] = int(k)
        if scene.order_scope == "cluster":
            _apply_order_to_clusters(C.items[:n_old], C.items[n_old:], new, sizes)
        C.rebuild(np.concatenate([C.zmax, np.zeros(len(new))]))

    def _apply_order_to_clusters(old_items, new_items, new, sizes) -> None:
        """The newest onset's fractional order replaces the order of every active contact of
        its touching cluster (memory kept, reinterpreted at the new order from each onset)."""
        ii = [c["i"] for c in old_items + new_items if not c["plate"]]
        jj = [c["j"] for c in old_items + new_items if not c["plate"]]
        if ii:
            graph = coo_matrix((np.ones(len(ii)), (ii, jj)), shape=(n, n))
            labels = connected_components(graph, directed=False)[1]
        else:
            labels = np.arange(n)
        for item in new_items:
            law = item["law"]
            if not (isinstance(law, Fractional) and law.memory_order is not None):
                continue
            cluster = labels[item["i"]]
            for c in old_items:
                old = c["law"]
                if (labels[c["i"]] != cluster or not isinstance(old, Fractional)
                        or old.memory_order is None or old == law or c["w"] < 0):
                    continue
                st.set_orders([c["w"]], [law.memory_order])
                c["law"] = law
                rec = records[c["rec"]]
                rec.order_changes.append((float(st.t), float(law.alpha)))
                events.append(SceneEvent(float(st.t), "order-change", c["rec"]))

    def close_record(k: int, z: np.ndarray, y: np.ndarray, t_off: float | None) -> None:
        c = C.items[k]
        rec = records[c["rec"]]
        rec.t_off = t_off
        rec.work = float(y[c["W"]])
        rec.elastic = float(elastic_energy(c["law"], z[k:k + 1], C.zmax[k:k + 1])[0])
        rec.max_overlap = max(rec.max_overlap, float(C.zmax[k]), float(z[k]))

    def stop_contacts(ks, z: np.ndarray, kind: str) -> None:
        ks = sorted(set(int(k) for k in ks))
        if not ks:
            return
        y = st.y
        drop = []
        for k in ks:
            close_record(k, z, y, float(st.t))
            c = C.items[k]
            released_work[0] += records[c["rec"]].work
            events.append(SceneEvent(float(st.t), kind, c["rec"]))
            drop += [c["W"]] + ([c["w"]] if c["w"] >= 0 else [])
        drop_arr = np.array(sorted(drop), dtype=int)
        st.remove_components(drop_arr)
        gone = set(ks)
        keep = [k for k in range(C.n) if k not in gone]
        for k in keep:
            c = C.items[k]
            for key in ("w", "W"):
                if c[key] >= 0:
                    c[key] -= int(np.searchsorted(drop_arr, c[key]))
        C.items = [C.items[k] for k in keep]
        C.rebuild(C.zmax[keep])

    # touching pairs at t = 0 start their contacts unless they are separating
    touch = 2.0 * TOUCH_TOL * float(np.max(r))
    start: list[tuple[int, int, bool, float]] = []
    for a, b, gap in zip(*particle_pairs(x0, r, margin=touch)):
        if gap <= TOUCH_TOL * (r[a] + r[b]):
            dx = x0[b] - x0[a]
            vrel = 0.0 - float(np.dot(v0[b] - v0[a], dx / np.linalg.norm(dx)))
            if vrel >= 0.0:
                start.append((int(a), int(b), False, vrel))
    if n_plates:
        for a, p, gap in zip(*plate_pairs(x0, r, pts, nrm, margin=touch)):
            if gap <= TOUCH_TOL * r[a]:
                vrel = 0.0 - float(np.dot(v0[a], nrm[p]))
                if vrel >= 0.0:
                    start.append((int(a), int(p), True, vrel))
    start_contacts(start, "start")

    # ------------------------------------------------------------ recording
    ts, xs, vs = [], [], []
    en: dict[str, list[float]] = {k: [] for k in ("kinetic", "gravity", "elastic", "work")}

    def record(x, v, y, z) -> None:
        ts.append(float(st.t))
        xs.append(x.copy())
        vs.append(v.copy())
        en["kinetic"].append(float(0.5 * np.sum(m * np.einsum("ik,ik->i", v, v))))
        en["gravity"].append(float(-np.sum(m * (x @ grav))))
        el = 0.0
        work = released_work[0]
        if C.n:
            for law, idx, _, _ in C.groups:
                el += float(np.sum(elastic_energy(law, z[idx], C.zmax[idx])))
            work += float(np.sum(y[C.W]))
        en["elastic"].append(el)
        en["work"].append(work)

    def state():
        y = st.y
        x = y[:nd].reshape(n, d)
        v = y[nd:2 * nd].reshape(n, d)
        z = C.geometry(x, v)[0] if C.n else np.zeros(0)
        return y, x, v, z

    y, x, v, z = state()
    record(x, v, y, z)

    # ------------------------------------------------------------ time loop
    status, message = 0, f"reached t_end = {t_end}"
    v_prev = v.copy()
    acc_est = g_norm
    contact_steps = 0
    step_no = 0
    budget = -1.0  # distance the near-pair lists stay valid for (Verlet-list style)
    near_pp = (np.zeros(0, int), np.zeros(0, int))
    near_pw = (np.zeros(0, int), np.zeros(0, int))
    changed = True
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=t_end, desc=scene.name or "scene", unit="s", leave=False)
    while st.t < t_end * (1 - 1e-14):
        if step_no >= max_steps:
            status, message = -1, f"max_steps = {max_steps} reached at t = {st.t}"
            break
        step = min(h, t_end - st.t)
        vmax = float(np.sqrt(np.max(np.einsum("ik,ik->i", v, v))))
        if budget <= 0.0:
            # pairs that can close within the next ~8 steps (relative speed <= 2 vmax)
            span = 8.0 * h
            margin = 2.0 * (2.0 * vmax * span + acc_est * span * span) + touch
            ci, cj, _ = particle_pairs(x, r, margin)
            near_pp = (ci, cj)
            if n_plates:
                qi, qp, _ = plate_pairs(x, r, pts, nrm, margin)
                near_pw = (qi, qp)
            budget = margin - touch
            changed = True
        if changed:
            keys = near_pp[0] * n + near_pp[1]
            free = ~np.isin(keys, C.keys_pp)
            ca, cb = near_pp[0][free], near_pp[1][free]
            if n_plates:
                keys = near_pw[0] * max(n_plates, 1) + near_pw[1]
                free = ~np.isin(keys, C.keys_pw)
                wa, wp = near_pw[0][free], near_pw[1][free]
            else:
                wa = wp = np.zeros(0, int)
            changed = False
            # a free pair that already overlaps means an onset was missed
            if ca.size:
                bad = geo.pair_gap(x, ca, cb) < -1e-6 * (r[ca] + r[cb])
                if bad.any():
                    k = int(np.argmax(bad))
                    status, message = -1, (f"missed the onset of contact {ca[k]}-{cb[k]} "
                                           f"before t = {st.t}; reduce h")
                    break
        n_on = ca.size + wa.size
        n_rel = C.n
        n_wb = C.wb.size

        def g(t, yy, ca=ca, cb=cb, wa=wa, wp=wp):
            xx = yy[:nd].reshape(n, d)
            out = np.empty(n_on + n_rel + n_wb)
            if ca.size:
                out[:ca.size] = geo.pair_gap(xx, ca, cb)
            if wa.size:
                out[ca.size:n_on] = geo.plate_gap(xx, wa, wp)
            if n_rel:
                vv = yy[nd:2 * nd].reshape(n, d)
                zz, zd, _ = C.geometry(xx, vv)
                if release_force:
                    rel = C.forces(yy, zz, zd) + C.eps
                    if n_wb:  # clipped law: release where the unloading line reaches zero
                        rel[C.wb] = C.plastic_release(zz) + C.eps[C.wb]
                else:
                    rel = zz + C.eps
                out[n_on:n_on + n_rel] = rel
                if n_wb:
                    out[n_on + n_rel:] = zd[C.wb]
            return out

        n_ev = n_on + n_rel + n_wb
        rep = st.step(step, events=g, direction=-1.0) if n_ev else st.step(step)
        step_no += 1
        contact_steps += C.n
        if rep.status != 0 or st.status != 0:
            status, message = -1, f"stepper failed at t = {st.t}: {st.message}"
            break
        y, x, v, z = state()
        taken = float(rep.h)
        if taken > 0:
            dv = v - v_prev
            acc_est = max(float(np.sqrt(np.max(np.einsum("ik,ik->i", dv, dv)))) / taken, g_norm)
        v_prev = v.copy()
        budget -= 2.0 * (vmax * taken + acc_est * taken * taken)
        if C.n:
            np.maximum(C.zmax, z, out=C.zmax)
        fired = np.atleast_1d(np.asarray(rep.fired, dtype=int)) if n_ev else np.zeros(0, int)
        had_event = fired.size > 0
        releases = [int(k - n_on) for k in fired if n_on <= k < n_on + n_rel]
        if releases:
            stop_contacts(releases, z, "release")
            changed = True
            y, x, v, z = state()
        if C.n:  # an overlap below -eps that no event caught: release it now
            late = np.flatnonzero(z < -100.0 * C.eps)
            if late.size:
                had_event = changed = True
                stop_contacts(late, z, "late-release")
                y, x, v, z = state()
        new = []
        for k in fired:
            if k < ca.size:
                a, b = int(ca[k]), int(cb[k])
                e = (x[b] - x[a]) / np.linalg.norm(x[b] - x[a])
                new.append((a, b, False, 0.0 - float(np.dot(v[b] - v[a], e))))
            elif k < n_on:
                a, p = int(wa[k - ca.size]), int(wp[k - ca.size])
                new.append((a, p, True, 0.0 - float(np.dot(v[a], nrm[p]))))
        if new:
            start_contacts(new, "onset")
            changed = True
            y, x, v, z = state()
        if bar is not None:
            bar.update(taken)
        last = st.t >= t_end * (1 - 1e-14)
        separated = (stop_when_separated and C.n == 0 and g_norm == 0.0
                     and _separating(x, v, nrm))
        if had_event or last or separated or step_no % int(record_every) == 0:
            record(x, v, y, z)
        if separated:
            status, message = 1, f"all particles separate for good at t = {st.t:.6g}"
            break
    if bar is not None:
        bar.close()
    y, x, v, z = state()
    if ts[-1] != st.t:
        record(x, v, y, z)
    for k in range(C.n):  # contacts still active at the end
        close_record(k, z, y, None)
    E = {k: np.array(vals) for k, vals in en.items()}
    E["potential"] = E["gravity"] + E["elastic"]
    E["dissipated"] = E["work"] - E["elastic"]
    E["total"] = E["kinetic"] + E["gravity"] + E["work"]
    return SceneResult(scene, np.array(ts), np.array(xs), np.array(vs), E, records, events,
                       status, message, h, int(st.n_steps), int(st.nfev), contact_steps,
                       time.perf_counter() - start_clock, warnings=_validity_warnings(records, r))


#: overlaps beyond this fraction of the smaller radius are outside the contact models' range
LARGE_OVERLAP = 0.5


def _validity_warnings(records: list[ContactInterval], r: np.ndarray) -> list[str]:
    """Contacts whose overlap grew comparable to the radii (the laws assume z << r)."""
    out = []
    for c in records:
        r_min = float(r[c.i]) if c.plate else float(min(r[c.i], r[c.j]))
        ratio = c.max_overlap / r_min
        if ratio > LARGE_OVERLAP:
            why = (" (a fractional contact under a steady load creeps, z ~ t^alpha, without "
                   "bound)" if c.order is not None and c.order > 0 else "")
            out.append(f"contact {c.label}: overlap reached {ratio:.3g} x the radius; the contact "
                       f"laws assume overlaps much smaller than the radii{why}")
    return out


def _may_have_memory(law: ContactLaw) -> bool:
    """True for a fractional law whose contacts may carry a memory variable (0 < alpha < 1)."""
    if not isinstance(law, Fractional):
        return False
    return callable(law.alpha) or 0.0 < law.alpha < 1.0


def _separating(x: np.ndarray, v: np.ndarray, normals: np.ndarray) -> bool:
    """True when no distance between particles (or to a plate) can decrease ever again:
    free straight-line motion makes every squared distance a convex quadratic in t, so a
    non-negative derivative now means non-decreasing forever."""
    n = x.shape[0]
    if normals.size and np.any(v @ normals.T < 0.0):
        return False
    if n < 2:
        return True
    if x.shape[1] == 1:
        order = np.argsort(x[:, 0])
        return bool(np.all(np.diff(v[order, 0]) >= 0.0))
    dx = x[None, :, :] - x[:, None, :]
    dv = v[None, :, :] - v[:, None, :]
    return bool(np.all(np.sum(dx * dv, axis=2) >= 0.0))
