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
the onset events come from a neighbour search with a margin (twice the distance the fastest
pair can close in one step). Walton-Braun contacts also get a turning-point event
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
                "dissipated": self.dissipated}


@dataclass
class SceneEvent:
    """``kind``: "start" (touching at t0), "onset", "release", or "late-release" (an overlap
    found below -eps after a step whose event missed it; the release is recorded then)."""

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

    @property
    def success(self) -> bool:
        return self.status >= 0

    @property
    def energy_error(self) -> float:
        """max |E_total(t) - E_total(0)| relative to the largest of the initial energies."""
        e = self.energies
        scale = max(abs(e["kinetic"][0]), abs(e["gravity"][0]), abs(e["total"][0]), 1e-300)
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
                "dissipated_total": float(e["dissipated"][-1])}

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
class _Contacts:
    """The active contacts and their component slots in the stepper's state."""

    def __init__(self) -> None:
        self.items: list[dict] = []  # per active contact: i, j, plate, law, w, W, zmax, record
        self.rebuild()

    def rebuild(self) -> None:
        it = self.items
        self.n = len(it)
        self.i = np.array([c["i"] for c in it], dtype=int)
        self.j = np.array([c["j"] for c in it], dtype=int)
        self.plate = np.array([c["plate"] for c in it], dtype=bool)
        self.W = np.array([c["W"] for c in it], dtype=int)
        self.pp = np.nonzero(~self.plate)[0]
        self.pw = np.nonzero(self.plate)[0]
        groups: dict[Any, list[int]] = {}
        for k, c in enumerate(it):
            groups.setdefault(c["law"], []).append(k)
        self.groups = []
        for law, idx in groups.items():
            idx = np.array(idx, dtype=int)
            mem = law.memory_order is not None
            w = np.array([it[k]["w"] for k in idx], dtype=int) if mem else None
            self.groups.append((law, idx, w, law.tracks_max_overlap))
        self.wb = np.array([k for k, c in enumerate(it) if c["law"].tracks_max_overlap], dtype=int)
        self.mem_slots = np.array([c["w"] for c in it if c["w"] >= 0], dtype=int)
        self.mem_of = np.array([k for k, c in enumerate(it) if c["w"] >= 0], dtype=int)

    def zmax(self) -> np.ndarray:
        return np.array([c["zmax"] for c in self.items], dtype=float)

    def pair_set(self) -> set:
        return {(c["i"], c["j"], c["plate"]) for c in self.items}


def simulate(scene: Scene, t_end: float, *, h: float | None = None, steps_per_contact: int = 50,
             method: str = "pece", record_every: int = 1, stop_when_separated: bool = False,
             max_steps: int = 10_000_000, soe_tol: float = 1e-10, history: str = "auto",
             progress: bool = False) -> SceneResult:
    """Integrate ``scene`` from t = 0 to ``t_end`` with step ``h`` (default
    :func:`default_step`), every contact onset and release a located event.

    ``record_every``: keep every k-th step (and every step with an event, and the last).
    ``stop_when_separated``: stop (status 1) once no contact is active, gravity is zero and
    every pair of particles (and every particle and plate) moves apart, so that no contact
    can ever happen again (free motion on straight lines). Returns a :class:`SceneResult`.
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

    n, d = scene.n_particles, scene.dim
    nd = n * d
    r = scene.radii
    m = scene.masses
    grav = np.asarray(scene.gravity, dtype=float)
    pts, nrm = scene.plate_points, scene.plate_normals
    plate_offset = np.sum(pts * nrm, axis=1) if len(scene.plates) else np.zeros(0)
    release_force = scene.release == "force"
    contacts = _Contacts()
    records: list[ContactInterval] = []
    events: list[SceneEvent] = []
    released_work = [0.0]

    def geometry(x, v, C: _Contacts):
        """Overlap z, rate zdot and unit normal (from i towards j; the plate's normal) per contact."""
        z = np.empty(C.n)
        zd = np.empty(C.n)
        nv = np.empty((C.n, d))
        if C.pp.size:
            i, j = C.i[C.pp], C.j[C.pp]
            dx = x[j] - x[i]
            dist = np.sqrt(np.sum(dx * dx, axis=1))
            e = dx / dist[:, None]
            z[C.pp] = r[i] + r[j] - dist
            zd[C.pp] = -np.sum((v[j] - v[i]) * e, axis=1)
            nv[C.pp] = e
        if C.pw.size:
            i, p = C.i[C.pw], C.j[C.pw]
            z[C.pw] = r[i] - (np.sum(x[i] * nrm[p], axis=1) - plate_offset[p])
            zd[C.pw] = -np.sum(v[i] * nrm[p], axis=1)
            nv[C.pw] = nrm[p]
        return z, zd, nv

    def forces(y, z, zd, C: _Contacts) -> np.ndarray:
        P = np.empty(C.n)
        zmax = C.zmax() if C.wb.size else None
        for law, idx, wslots, tracks in C.groups:
            P[idx] = law.force(z[idx], zd[idx], w=None if wslots is None else y[wslots],
                               max_overlap=zmax[idx] if tracks else None)
        return P

    def rhs(t, y):
        C = contacts
        x = y[:nd].reshape(n, d)
        v = y[nd:2 * nd].reshape(n, d)
        dy = np.empty_like(y)
        dy[:nd] = y[nd:2 * nd]
        acc = np.broadcast_to(grav, (n, d)).copy()
        if C.n:
            z, zd, nv = geometry(x, v, C)
            P = forces(y, z, zd, C)
            Fv = P[:, None] * nv
            for k in range(d):
                fk = np.zeros(n)
                if C.pp.size:  # -P e on i, +P e on j (e points from i to j)
                    fk -= np.bincount(C.i[C.pp], weights=Fv[C.pp, k], minlength=n)
                    fk += np.bincount(C.j[C.pp], weights=Fv[C.pp, k], minlength=n)
                if C.pw.size:  # a plate pushes along its normal
                    fk += np.bincount(C.i[C.pw], weights=Fv[C.pw, k], minlength=n)
                acc[:, k] += fk / m
            if C.mem_slots.size:
                dy[C.mem_slots] = zd[C.mem_of]
            dy[C.W] = P * zd
        dy[nd:2 * nd] = acc.ravel()
        return dy

    # ------------------------------------------------------------ contacts at t = 0
    x0, v0 = scene.positions, scene.velocities
    y0 = np.concatenate([x0.ravel(), v0.ravel()])
    st = CaputoStepper(rhs, 0.0, y0, np.ones(2 * nd), method=method, history=history,
                       soe_tol=soe_tol)

    def clusters_with(new_pairs: list[tuple[int, int, bool]]) -> np.ndarray:
        """Cluster size (particles touching through active contacts) of every particle."""
        ii = [c["i"] for c in contacts.items if not c["plate"]] + [p[0] for p in new_pairs if not p[2]]
        jj = [c["j"] for c in contacts.items if not c["plate"]] + [p[1] for p in new_pairs if not p[2]]
        if not ii:
            return np.ones(n, dtype=int)
        g = coo_matrix((np.ones(len(ii)), (ii, jj)), shape=(n, n))
        _, labels = connected_components(g, directed=False)
        return np.bincount(labels)[labels]

    def start_contacts(new: list[tuple[int, int, bool, float]], kind: str) -> None:
        """Open contacts (i, j, plate, impact_velocity) at st.t: add their components."""
        if not new:
            return
        sizes = clusters_with([(a, b, p) for a, b, p, _ in new])
        y0s, orders, owners = [], [], []
        for a, b, p, vimp in new:
            base = scene.plate_law if p else scene.particle_law
            law = base.at_onset(float(vimp), int(sizes[a]))
            order = law.alpha if isinstance(law, Fractional) else None
            rec = ContactInterval(a, b, p, float(st.t), None, float(vimp), int(sizes[a]),
                                  law.name or type(law).__name__, order)
            records.append(rec)
            events.append(SceneEvent(float(st.t), kind, len(records) - 1))
            item = {"i": a, "j": b, "plate": p, "law": law, "w": -1, "W": -1, "zmax": 0.0,
                    "rec": len(records) - 1}
            contacts.items.append(item)
            if law.memory_order is not None:
                y0s.append(0.0)
                orders.append(law.memory_order)
                owners.append((item, "w"))
            y0s.append(0.0)
            orders.append(1.0)
            owners.append((item, "W"))
        idx = st.add_components(np.array(y0s), np.array(orders))
        for (item, key), k in zip(owners, np.atleast_1d(idx)):
            item[key] = int(k)
        contacts.rebuild()

    def stop_contacts(ks: list[int], kind: str) -> None:
        if not ks:
            return
        y = st.y
        x = y[:nd].reshape(n, d)
        v = y[nd:2 * nd].reshape(n, d)
        z, _, _ = geometry(x, v, contacts)
        zmax = contacts.zmax()
        drop = []
        for k in sorted(set(ks)):
            c = contacts.items[k]
            rec = records[c["rec"]]
            rec.t_off = float(st.t)
            rec.work = float(y[c["W"]])
            rec.elastic = float(elastic_energy(c["law"], z[k:k + 1], zmax[k:k + 1])[0])
            rec.max_overlap = max(rec.max_overlap, c["zmax"], float(z[k]))
            released_work[0] += rec.work
            events.append(SceneEvent(float(st.t), kind, c["rec"]))
            drop += [c["W"]] + ([c["w"]] if c["w"] >= 0 else [])
        drop_arr = np.array(sorted(drop), dtype=int)
        st.remove_components(drop_arr)
        keep = [c for k, c in enumerate(contacts.items) if k not in set(ks)]
        for c in keep:
            for key in ("w", "W"):
                if c[key] >= 0:
                    c[key] -= int(np.searchsorted(drop_arr, c[key]))
        contacts.items = keep
        contacts.rebuild()

    # touching pairs at t = 0 start their contacts unless they separate
    tol_pairs = particle_pairs(x0, r, margin=0.0)
    start: list[tuple[int, int, bool, float]] = []
    for a, b, gap in zip(*tol_pairs):
        if gap <= TOUCH_TOL * (r[a] + r[b]):
            dx = x0[b] - x0[a]
            vrel = -float(np.dot(v0[b] - v0[a], dx / np.linalg.norm(dx)))
            if vrel >= 0.0:
                start.append((int(a), int(b), False, vrel))
    if scene.plates:
        for a, p, gap in zip(*plate_pairs(x0, r, pts, nrm, margin=0.0)):
            if gap <= TOUCH_TOL * r[a]:
                vrel = -float(np.dot(v0[a], nrm[p]))
                if vrel >= 0.0:
                    start.append((int(a), int(p), True, vrel))
    start_contacts(start, "start")

    # ------------------------------------------------------------ recording
    ts, xs, vs = [0.0], [x0.copy()], [v0.copy()]
    en: dict[str, list[float]] = {k: [] for k in ("kinetic", "gravity", "elastic", "work")}

    def energies_now():
        y = st.y
        x = y[:nd].reshape(n, d)
        v = y[nd:2 * nd].reshape(n, d)
        en["kinetic"].append(float(0.5 * np.sum(m * np.sum(v * v, axis=1))))
        en["gravity"].append(float(-np.sum(m * (x @ grav))))
        el = 0.0
        work = released_work[0]
        if contacts.n:
            z, _, _ = geometry(x, v, contacts)
            zmax = contacts.zmax()
            for law, idx, _, _ in contacts.groups:
                el += float(np.sum(elastic_energy(law, z[idx], zmax[idx])))
            work += float(np.sum(y[contacts.W]))
        en["elastic"].append(el)
        en["work"].append(work)

    energies_now()

    # ------------------------------------------------------------ time loop
    status, message = 0, f"reached t_end = {t_end}"
    eps_pp = RELEASE_EPS * 2.0 * float(np.max(r))
    v_prev = v0.copy()
    acc_est = float(np.linalg.norm(grav))
    contact_steps = 0
    step_no = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=t_end, desc=scene.name or "scene", unit="s", leave=False)
    while st.t < t_end * (1 - 1e-14):
        if step_no >= max_steps:
            status, message = -1, f"max_steps = {max_steps} reached at t = {st.t}"
            break
        step = min(h, t_end - st.t)
        y = st.y
        x = y[:nd].reshape(n, d)
        v = y[nd:2 * nd].reshape(n, d)
        vmax = float(np.max(np.sqrt(np.sum(v * v, axis=1))))
        margin = 4.0 * (vmax * step + acc_est * step * step) + eps_pp
        active = contacts.pair_set()
        ci, cj, cgap = particle_pairs(x, r, margin)
        cand = [(int(a), int(b)) for a, b in zip(ci, cj) if (a, b, False) not in active]
        if scene.plates:
            qi, qp, qgap = plate_pairs(x, r, pts, nrm, margin)
            cand_w = [(int(a), int(p)) for a, p in zip(qi, qp) if (a, p, True) not in active]
        else:
            qgap = np.zeros(0)
            cand_w = []
        ca = np.array([c[0] for c in cand], dtype=int)
        cb = np.array([c[1] for c in cand], dtype=int)
        wa = np.array([c[0] for c in cand_w], dtype=int)
        wp = np.array([c[1] for c in cand_w], dtype=int)
        # a non-active pair already overlapping means an onset was missed
        if ca.size:
            g_now = np.sqrt(np.sum((x[cb] - x[ca]) ** 2, axis=1)) - r[ca] - r[cb]
            bad = g_now < -1e-6 * (r[ca] + r[cb])
            if bad.any():
                k = int(np.argmax(bad))
                status, message = -1, (f"missed the onset of contact {ca[k]}-{cb[k]} before "
                                       f"t = {st.t}; reduce h")
                break
        C = contacts
        eps_c = _release_eps(C, r)
        n_on = ca.size + wa.size
        n_rel = C.n
        n_wb = C.wb.size

        def g(t, yy, C=C, ca=ca, cb=cb, wa=wa, wp=wp, eps_c=eps_c):
            xx = yy[:nd].reshape(n, d)
            out = np.empty(n_on + n_rel + n_wb)
            if ca.size:
                out[:ca.size] = np.sqrt(np.sum((xx[cb] - xx[ca]) ** 2, axis=1)) - r[ca] - r[cb]
            if wa.size:
                out[ca.size:n_on] = (np.sum(xx[wa] * nrm[wp], axis=1) - plate_offset[wp]) - r[wa]
            if C.n:
                vv = yy[nd:2 * nd].reshape(n, d)
                z, zd, _ = geometry(xx, vv, C)
                if release_force:
                    rel = forces(yy, z, zd, C) + eps_c
                    if C.wb.size:  # clipped law: release where the unloading line reaches 0
                        zmax = C.zmax()[C.wb]
                        lw = [C.items[k]["law"] for k in C.wb]
                        zp = np.array([law.plastic_overlap(max(zm, zz)) for law, zm, zz in
                                       zip(lw, zmax, z[C.wb])])
                        rel[C.wb] = z[C.wb] - zp + eps_c[C.wb]
                else:
                    rel = z + eps_c
                out[n_on:n_on + n_rel] = rel
                if n_wb:
                    out[n_on + n_rel:] = zd[C.wb]
            return out

        n_ev = n_on + n_rel + n_wb
        if n_ev:
            rep = st.step(step, events=g, direction=-1.0)
        else:
            rep = st.step(step)
        step_no += 1
        contact_steps += C.n
        if getattr(rep, "status", 0) != 0 or st.status != 0:
            status, message = -1, f"stepper failed at t = {st.t}: {st.message}"
            break
        y = st.y
        x = y[:nd].reshape(n, d)
        v = y[nd:2 * nd].reshape(n, d)
        taken = float(rep.h)
        if taken > 0:
            acc_est = max(float(np.max(np.sqrt(np.sum((v - v_prev) ** 2, axis=1)))) / taken,
                          float(np.linalg.norm(grav)))
        v_prev = v.copy()
        # running maximum overlap (Walton-Braun) and per-contact peak overlap
        if C.n:
            z, _, _ = geometry(x, v, C)
            for k, c in enumerate(C.items):
                if z[k] > c["zmax"]:
                    c["zmax"] = float(z[k])
        fired = np.atleast_1d(np.asarray(rep.fired, dtype=int)) if n_ev else np.zeros(0, int)
        had_event = fired.size > 0
        releases = [int(k - n_on) for k in fired if n_on <= k < n_on + n_rel]
        stop_contacts(releases, "release")
        if contacts.n:  # an overlap below -eps that no event caught: release it now
            z, _, _ = geometry(x, v, contacts)
            late = np.nonzero(z < -100.0 * _release_eps(contacts, r))[0]
            if late.size:
                had_event = True
                stop_contacts([int(k) for k in late], "late-release")
        new = []
        for k in fired:
            if k < ca.size:
                a, b = int(ca[k]), int(cb[k])
                e = (x[b] - x[a]) / np.linalg.norm(x[b] - x[a])
                new.append((a, b, False, -float(np.dot(v[b] - v[a], e))))
            elif k < n_on:
                a, p = int(wa[k - ca.size]), int(wp[k - ca.size])
                new.append((a, p, True, -float(np.dot(v[a], nrm[p]))))
        start_contacts(new, "onset")
        if bar is not None:
            bar.update(taken)
        last = st.t >= t_end * (1 - 1e-14)
        separated = False
        if stop_when_separated and contacts.n == 0 and not np.any(grav):
            separated = _separating(x, v, nrm)
        if had_event or last or separated or step_no % int(record_every) == 0:
            ts.append(float(st.t))
            xs.append(x.copy())
            vs.append(v.copy())
            energies_now()
        if separated:
            status, message = 1, f"all particles separate for good at t = {st.t:.6g}"
            break
    if bar is not None:
        bar.close()
    if ts[-1] != st.t:
        y = st.y
        ts.append(float(st.t))
        xs.append(y[:nd].reshape(n, d).copy())
        vs.append(y[nd:2 * nd].reshape(n, d).copy())
        energies_now()
    # contacts still active at the end
    if contacts.n:
        y = st.y
        x = y[:nd].reshape(n, d)
        v = y[nd:2 * nd].reshape(n, d)
        z, _, _ = geometry(x, v, contacts)
        zmax = contacts.zmax()
        for k, c in enumerate(contacts.items):
            rec = records[c["rec"]]
            rec.work = float(y[c["W"]])
            rec.elastic = float(elastic_energy(c["law"], z[k:k + 1], zmax[k:k + 1])[0])
            rec.max_overlap = max(rec.max_overlap, c["zmax"])
    E = {k: np.array(vals) for k, vals in en.items()}
    E["potential"] = E["gravity"] + E["elastic"]
    E["dissipated"] = E["work"] - E["elastic"]
    E["total"] = E["kinetic"] + E["gravity"] + E["work"]
    return SceneResult(scene, np.array(ts), np.array(xs), np.array(vs), E, records, events,
                       status, message, h, int(st.n_steps), int(st.nfev), contact_steps,
                       time.perf_counter() - start_clock)


def _release_eps(C: _Contacts, r: np.ndarray) -> np.ndarray:
    """Release tolerance per active contact: RELEASE_EPS times the sum of the radii."""
    rj = np.where(C.plate, 0.0, r[np.where(C.plate, 0, C.j)]) if C.n else np.zeros(0)
    return RELEASE_EPS * (r[C.i] + rj)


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
