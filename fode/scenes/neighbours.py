"""Neighbour search: the particle pairs (and particle-plate pairs) closer than a margin.

The gap of two particles is ``|x_j - x_i| - r_i - r_j`` (minus the overlap, paper Eq. 2).
In 1-D the particles are intervals ``[x - r, x + r]``: sort the left ends, and the partners
of ``i`` are the particles whose left end lies below ``x_i + r_i + margin``
(``numpy.searchsorted``; O(n log n + pairs)). In 2-D and 3-D :class:`scipy.spatial.cKDTree`
finds the centre pairs within ``2 r_max + margin``; both then keep the exact ``gap < margin``.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["particle_pairs", "plate_pairs"]


def _gaps(x: np.ndarray, r: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    return np.linalg.norm(x[j] - x[i], axis=1) - r[i] - r[j]


def particle_pairs(positions: np.ndarray, radii: np.ndarray, margin: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs ``(i, j)`` (``i < j``) of particles with gap ``< margin``, and their gaps.

    ``positions`` has shape (n, d) with d in 1..3, ``radii`` shape (n,). Returns three arrays
    (int, int, float), sorted by ``(i, j)``.
    """
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    if x.ndim != 2 or x.shape[0] != r.shape[0]:
        raise ValueError(f"positions must have shape (n, d) and radii shape (n,), got "
                         f"{x.shape} and {r.shape}")
    n = x.shape[0]
    empty = (np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros(0))
    if n < 2:
        return empty
    if x.shape[1] == 1:
        left = x[:, 0] - r
        order = np.argsort(left, kind="stable")
        left_sorted = left[order]
        right = (x[:, 0] + r)[order]
        stop = np.searchsorted(left_sorted, right + margin, side="left")
        start = np.arange(1, n)
        counts = np.maximum(stop[:-1] - start, 0)
        if counts.sum() == 0:
            return empty
        a = np.repeat(np.arange(n - 1), counts)
        # b runs over start[a] .. stop[a]-1 for each a
        offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        b = a + 1 + offsets
        i, j = order[a], order[b]
    else:
        tree = cKDTree(x)
        pairs = tree.query_pairs(2.0 * float(r.max()) + max(float(margin), 0.0),
                                 output_type="ndarray")
        if pairs.size == 0:
            return empty
        i, j = pairs[:, 0], pairs[:, 1]
    i, j = np.minimum(i, j), np.maximum(i, j)
    gap = _gaps(x, r, i, j)
    keep = gap < margin
    i, j, gap = i[keep], j[keep], gap[keep]
    order = np.lexsort((j, i))
    return i[order].astype(int), j[order].astype(int), gap[order]


def plate_pairs(positions: np.ndarray, radii: np.ndarray, points: np.ndarray,
                normals: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs ``(i, p)`` of particle ``i`` and plate ``p`` with gap
    ``(x_i - point_p) . normal_p - r_i < margin`` (plates are few: a dense (n, plates) test)."""
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    pts = np.asarray(points, dtype=float).reshape(-1, x.shape[1])
    nrm = np.asarray(normals, dtype=float).reshape(-1, x.shape[1])
    if pts.shape[0] == 0:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros(0)
    dist = x @ nrm.T - np.sum(pts * nrm, axis=1)[None, :] - r[:, None]
    i, p = np.nonzero(dist < margin)
    return i.astype(int), p.astype(int), dist[i, p]
