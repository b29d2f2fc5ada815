"""The geometry of a scene and its set of active contacts, as index arrays for the engine.

:class:`Geometry` holds what does not change during a run (radii, masses, plates) and gives
gaps of candidate pairs; :class:`ActiveContacts` holds the contacts open at the moment: for
each its bodies ``(i, j)`` (``j`` a plate index when ``plate``), its law, the slots of its
state components in the stepper (``w``: the fractional memory variable, ``W``: the absorbed
work), the overlap it started from (``z0``) and the running maximum of its overlap. Overlaps
follow paper Eq. 2: ``z = r_i + r_j - |x_j - x_i|`` (particles) and
``z = r_i - (x_i - point) . normal`` (plates); a law acts on ``z - z0``.

Stored elastic energy of a contact (:func:`elastic_energy`, on the overlap ``z - z0``):
``k z^2/2`` (linear, fractional with alpha = 0), ``2/5 k z^(5/2)`` (Kuwabara-Kono),
``k_u (z - z_p)^2 / 2`` with ``z_p`` from the running maximum (Walton-Braun: the energy an
unloading would return). For a fractional contact with 0 < alpha <= 1 the split of the
absorbed work into stored and dissipated energy is not unique: 0 is reported, so its
``dissipated`` is the whole absorbed work (exact once it has released).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fode.contact.laws import ContactLaw, Fractional, KuwabaraKono, LinearSpringDashpot, WaltonBraun
from fode.scenes.model import Scene

__all__ = ["Geometry", "ActiveContacts", "elastic_energy", "RELEASE_EPS"]

#: relative release tolerance (of the sum of the radii): a contact releases when its overlap
#: falls to ``-RELEASE_EPS (r_i + r_j)``, so touching contacts at rest do not flicker
RELEASE_EPS = 1e-12


def elastic_energy(law: ContactLaw, z: np.ndarray, max_overlap: np.ndarray | None = None) -> np.ndarray:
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


class Geometry:
    """Fixed data of a scene and the gaps of candidate pairs given as index arrays."""

    def __init__(self, scene: Scene) -> None:
        self.n, self.d = scene.n_particles, scene.dim
        self.r = scene.radii
        self.m = scene.masses
        self.pts, self.nrm = scene.plate_points, scene.plate_normals
        self.offset = np.einsum("pk,pk->p", self.pts, self.nrm) if len(scene.plates) else np.zeros(0)

    def pair_gap(self, x: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """``|x_j - x_i| - r_i - r_j`` for the pairs ``(i[c], j[c])``."""
        if self.d == 1:
            return np.abs(x[j, 0] - x[i, 0]) - self.r[i] - self.r[j]
        dx = x[j] - x[i]
        return np.sqrt(np.einsum("ck,ck->c", dx, dx)) - self.r[i] - self.r[j]

    def plate_gap(self, x: np.ndarray, i: np.ndarray, p: np.ndarray) -> np.ndarray:
        """``(x_i - point_p) . normal_p - r_i`` for the particle-plate pairs ``(i[c], p[c])``."""
        return np.einsum("ck,ck->c", x[i], self.nrm[p]) - self.offset[p] - self.r[i]

    def pair_rate(
        self, x: np.ndarray, v: np.ndarray, i: np.ndarray, j: np.ndarray, plate: np.ndarray
    ) -> np.ndarray:
        """Overlap rate ``zdot`` of pairs (a plate index in ``j`` where ``plate``)."""
        out = np.empty(len(i))
        pp, pw = ~plate, plate
        if pp.any():
            a, b = i[pp], j[pp]
            dx = x[b] - x[a]
            e = dx / np.linalg.norm(dx, axis=1)[:, None]
            out[pp] = -np.einsum("ck,ck->c", v[b] - v[a], e)
        if pw.any():
            out[pw] = -np.einsum("ck,ck->c", v[i[pw]], self.nrm[j[pw]])
        return out


class ActiveContacts:
    """The active contacts: index arrays, law groups and component slots in the state.

    ``items`` is the list of contacts (dicts with ``i, j, plate, law, w, W, rec, z0``: ``w``
    and ``W`` the stepper slots of the memory variable (-1: none) and of the absorbed work,
    ``rec`` the index of its :class:`~fode.scenes.results.ContactInterval`, ``z0`` the overlap
    it started from); :meth:`rebuild` turns them into the arrays the right-hand side uses.
    ``zmax`` is the running maximum of ``z - z0`` per contact (Walton-Braun).
    """

    def __init__(self, geo: Geometry) -> None:
        self.geo = geo
        self.items: list[dict] = []
        self.zmax = np.zeros(0)
        self.rebuild()

    def rebuild(self, zmax: np.ndarray | None = None) -> None:
        """Recompute the index arrays after contacts were added or removed."""
        it, geo = self.items, self.geo
        self.n = len(it)
        if zmax is not None:
            self.zmax = zmax
        self.i = np.array([c["i"] for c in it], dtype=int)
        self.j = np.array([c["j"] for c in it], dtype=int)
        self.plate = np.array([c["plate"] for c in it], dtype=bool)
        self.W = np.array([c["W"] for c in it], dtype=int)
        self.z0 = np.array([c.get("z0", 0.0) for c in it], dtype=float)
        self.has_z0 = bool(np.any(self.z0 != 0.0))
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

    def law_overlap(self, z: np.ndarray) -> np.ndarray:
        """The overlap each contact's law acts on, ``z - z0``."""
        return z - self.z0 if self.has_z0 else z

    def forces(self, y: np.ndarray, z: np.ndarray, zd: np.ndarray) -> np.ndarray:
        """Normal force of every contact (positive: repulsive) at overlap ``z``."""
        zl = self.law_overlap(z)
        P = np.empty(self.n)
        for law, idx, wslots, tracks in self.groups:
            P[idx] = law.force(
                zl[idx],
                zd[idx],
                w=None if wslots is None else y[wslots],
                max_overlap=self.zmax[idx] if tracks else None,
            )
        return P

    def plastic_release(self, z: np.ndarray) -> np.ndarray:
        """``z - z_p`` of the Walton-Braun contacts (the unloading line reaches zero there)."""
        zl = self.law_overlap(z)
        out = np.empty(self.wb.size)
        for pos, k in enumerate(self.wb):
            law = self.items[k]["law"]
            out[pos] = zl[k] - float(law.plastic_overlap(max(self.zmax[k], zl[k])))
        return out

    def elastic(self, z: np.ndarray) -> float:
        """Total stored elastic energy of the active contacts."""
        zl = self.law_overlap(z)
        return sum(
            float(np.sum(elastic_energy(law, zl[idx], self.zmax[idx]))) for law, idx, _, _ in self.groups
        )
