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


def particle_pairs(
    positions: np.ndarray, radii: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Pairs ``(i, j)`` (``i < j``) of particles with gap below ``margin``, and their gaps.

    The gap is :math:`\lVert x_j - x_i \rVert - r_i - r_j` (negative: an overlap). In 1-D the
    candidates come from the sorted left ends of the intervals :math:`[x - r, x + r]`, in 2-D
    and 3-D from a :class:`scipy.spatial.cKDTree` query within :math:`2 r_\max` plus the margin;
    both keep only the exact ``gap < margin``.

    Parameters
    ----------
    positions : array_like, shape (n, d)
        Particle centres, ``d`` in 1..3.
    radii : array_like, shape (n,)
        Particle radii.
    margin : float
        Pairs with a gap strictly below it are returned (0 gives the overlapping pairs).

    Returns
    -------
    i, j : ndarray of int
        The pairs, ``i < j``, sorted by ``(i, j)``.
    gap : ndarray of float
        Their gaps.

    Raises
    ------
    ValueError
        If ``positions`` is not 2-D or its row count differs from the length of ``radii``.

    Examples
    --------
    Three unit spheres on a line at 0, 1.9 and 5: only the first two overlap (gap -0.1),
    and with a margin of 1.2 the second and third (gap 1.1) count too:

    >>> from fode.scenes.neighbours import particle_pairs
    >>> x = [[0.0], [1.9], [5.0]]
    >>> i, j, gap = particle_pairs(x, [1.0, 1.0, 1.0], 0.0)
    >>> i.tolist(), j.tolist(), gap.round(12).tolist()
    ([0], [1], [-0.1])
    >>> i, j, gap = particle_pairs(x, [1.0, 1.0, 1.0], 1.2)
    >>> i.tolist(), j.tolist(), gap.round(12).tolist()
    ([0, 1], [1, 2], [-0.1, 1.1])

    In 2-D the gap is the distance of the centres (3-4-5 triangle) less the radii:

    >>> i, j, gap = particle_pairs([[0.0, 0.0], [3.0, 4.0]], [2.0, 2.5], 1.0)
    >>> i.tolist(), j.tolist(), gap.round(12).tolist()
    ([0], [1], [0.5])
    """
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    if x.ndim != 2 or x.shape[0] != r.shape[0]:
        raise ValueError(
            f"positions must have shape (n, d) and radii shape (n,), got {x.shape} and {r.shape}"
        )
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
        pairs = tree.query_pairs(2.0 * float(r.max()) + max(float(margin), 0.0), output_type="ndarray")
        if pairs.size == 0:
            return empty
        i, j = pairs[:, 0], pairs[:, 1]
    i, j = np.minimum(i, j), np.maximum(i, j)
    gap = _gaps(x, r, i, j)
    keep = gap < margin
    i, j, gap = i[keep], j[keep], gap[keep]
    order = np.lexsort((j, i))
    return i[order].astype(int), j[order].astype(int), gap[order]


def plate_pairs(
    positions: np.ndarray, radii: np.ndarray, points: np.ndarray, normals: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Pairs ``(i, p)`` of particle ``i`` and plate ``p`` with gap below ``margin``, and the gaps.

    A plate is the plane through ``point_p`` with unit normal ``normal_p`` (the side the
    particles are on); the gap is :math:`(x_i - \mathrm{point}_p) \cdot \mathrm{normal}_p - r_i`.
    Plates are few, so every particle is tested against every plate (a dense ``(n, plates)``
    array).

    Parameters
    ----------
    positions : array_like, shape (n, d)
        Particle centres.
    radii : array_like, shape (n,)
        Particle radii.
    points : array_like, shape (n_plates, d)
        A point on each plate.
    normals : array_like, shape (n_plates, d)
        Each plate's unit normal (not normalised here).
    margin : float
        Pairs with a gap strictly below it are returned.

    Returns
    -------
    i, p : ndarray of int
        Particle and plate indices, sorted by ``(i, p)``.
    gap : ndarray of float
        Their gaps.

    Raises
    ------
    ValueError
        If ``points`` or ``normals`` cannot be reshaped to rows of the particles' dimension.

    Examples
    --------
    A floor at height 0 (normal up) and two unit spheres at heights 0.9 and 3:

    >>> from fode.scenes.neighbours import plate_pairs
    >>> i, p, gap = plate_pairs([[0.0, 0.9], [2.0, 3.0]], [1.0, 1.0], [[0.0, 0.0]], [[0.0, 1.0]], 0.5)
    >>> i.tolist(), p.tolist(), gap.round(12).tolist()
    ([0], [0], [-0.1])
    """
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    pts = np.asarray(points, dtype=float).reshape(-1, x.shape[1])
    nrm = np.asarray(normals, dtype=float).reshape(-1, x.shape[1])
    if pts.shape[0] == 0:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros(0)
    dist = x @ nrm.T - np.sum(pts * nrm, axis=1)[None, :] - r[:, None]
    i, p = np.nonzero(dist < margin)
    return i.astype(int), p.astype(int), dist[i, p]
