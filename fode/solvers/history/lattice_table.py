r"""One table of the absorb factors of every lattice step: the step lattice meets the SOE lattice.

An interval of length ``h`` absorbed into the exponential moments of an SOE kernel
(:mod:`.soe`) needs, per node ``lam``, functions of ``z = lam h`` only
(:func:`.soe.absorb_factors`):

    E = e^(-z),   A1 = h phi2(z),   A0 = h phi1(z) - A1,
    phi1(z) = (1 - e^(-z)) / z,   phi2(z) = (z - 1 + e^(-z)) / z^2

(Taylor series in Horner's form below ``z = 1e-3``). The kernel's nodes lie on the lattice
``lam_k = e^(k du)`` and the adaptive loop's steps on the finer lattice ``h_j = e^(j q)``,
``q = du / s`` (``s`` the split, 8), so

    lam_k h_j = e^((s k + j) q) = z_K,   K = s k + j:

the factors of every lattice step are read from one table of ``e^(-z_K)``, ``phi1(z_K)``,
``phi2(z_K)`` over the integers ``K``, with ``A0``, ``A1`` times ``h_j``. Stored as
``phi[:, r, c - c0]`` for ``K = s c + r`` (``0 <= r < s``), the nodes ``k_lo .. k_hi`` of step
``j`` are the contiguous columns ``k + j // s`` of row ``j mod s``. The tail node ``lam = 0``
(:class:`.soe.SOEKernel`) has ``E = 1``, ``phi1 = 1``, ``phi2 = 1/2`` for every step.

The table grows by whole blocks of :data:`BLOCK` columns aligned at multiples of ``BLOCK``, each
computed by the same numpy expressions on an array of the same shape: an entry's value depends on
``K`` and ``q`` only, not on the order in which a run needed the blocks. Compiled loops read the
table (numba's ``exp`` is not numpy's), so they and the numpy path use the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["BLOCK", "LatticeTable"]

#: columns per block of the table (a block holds ``split * BLOCK`` products ``z_K``)
BLOCK = 64


def _block(q: float, split: int, first: int) -> np.ndarray:
    """``(e^(-z), phi1(z), phi2(z))`` of ``z = e^(K q)``, ``K = split c + r``, for the columns
    ``c`` in ``[first, first + BLOCK)``, shape ``(3, split, BLOCK)``: the expressions of
    :func:`.soe.absorb_factors`."""
    K = split * np.arange(first, first + BLOCK)[None, :] + np.arange(split)[:, None]
    with np.errstate(over="ignore"):
        z = np.exp(K * q)
    out = np.empty((3, split, BLOCK))
    out[0] = np.exp(-z)
    small = z < 1e-3
    zs = z[small]
    em = -np.expm1(-z)  # 1 - e^-z
    with np.errstate(divide="ignore", invalid="ignore"):  # (z = 0 or inf: the series, or as absorb_factors)
        out[1] = em / z
        out[2] = (z - em) / (z * z)
    out[1][small] = 1.0 - zs * (0.5 - zs * (1.0 / 6.0 - zs * (1.0 / 24.0)))
    out[2][small] = 0.5 - zs * (1.0 / 6.0 - zs * (1.0 / 24.0 - zs * (1.0 / 120.0)))
    return out


class LatticeTable:
    r"""The factors ``e^(-z_K)``, ``phi1(z_K)``, ``phi2(z_K)`` of ``z_K = e^(K q)`` (module
    docstring), filled by whole blocks as steps need them.

    Parameters
    ----------
    q : float
        The step lattice's spacing in ``log h``, ``du / split``.
    split : int
        Step lattice points per SOE lattice spacing ``du``.

    Attributes
    ----------
    phi : ndarray, shape (3, split, columns)
        ``phi[:, r, c - c0]`` holds the three values of ``K = split c + r``.
    c0 : int
        The first column held.

    Examples
    --------
    The factors of a lattice step against :func:`.soe.absorb_factors` of the same kernel, which
    rounds ``lam`` and ``h`` before their product: they agree to rounding (of 1, and of ``h``):

    >>> import math
    >>> import numpy as np
    >>> from fode.solvers.history.soe import absorb_factors, soe_nodes
    >>> from fode.solvers.history.lattice_table import LatticeTable
    >>> kernel = soe_nodes(1e-6, 1.0, 1e-12)
    >>> table = LatticeTable(kernel.du / 8, 8)
    >>> h = math.exp(-37 * kernel.du / 8)
    >>> E, A0, A1 = table.factors(kernel.k_lo, kernel.size, -37, h)
    >>> F, B0, B1 = absorb_factors(kernel.lam, h)
    >>> [bool(np.allclose(x, y, rtol=1e-12, atol=1e-15 * s)) for x, y, s in ((E, F, 1), (A0, B0, h), (A1, B1, h))]
    [True, True, True]
    """

    def __init__(self, q: float, split: int) -> None:
        if not (q > 0.0 and math.isfinite(q)):
            raise ValueError(f"q must be a positive finite lattice spacing, got {q!r}")
        if split < 1:
            raise ValueError(f"split must be a positive integer, got {split!r}")
        self.q = float(q)
        self.split = int(split)
        self.c0 = 0
        self.phi = np.empty((3, self.split, 0))

    def cover(self, c_lo: int, c_hi: int) -> bool:
        """Hold the columns ``c_lo .. c_hi`` (adding whole blocks); whether :attr:`phi` grew (a
        new array: views and offsets taken before are stale)."""
        held = self.phi.shape[2]
        if held and self.c0 <= c_lo and c_hi < self.c0 + held:
            return False
        first = (c_lo // BLOCK) * BLOCK
        last = (c_hi // BLOCK + 1) * BLOCK  # (exclusive)
        if held:
            first, last = min(first, self.c0), max(last, self.c0 + held)
        phi = np.empty((3, self.split, last - first))
        for b in range(first, last, BLOCK):
            if held and self.c0 <= b < self.c0 + held:
                phi[:, :, b - first : b - first + BLOCK] = self.phi[:, :, b - self.c0 : b - self.c0 + BLOCK]
            else:
                phi[:, :, b - first : b - first + BLOCK] = _block(self.q, self.split, b)
        self.phi, self.c0 = phi, first
        return True

    def column(self, k_lo: int, j: int) -> tuple[int, int]:
        """``(r, c)``: the row ``j mod split`` and the column ``k_lo + j // split`` (absolute)
        of the first explicit node ``k_lo`` of lattice step ``j``."""
        return j % self.split, k_lo + j // self.split

    def cover_step(self, k_lo: int, size: int, j: int) -> bool:
        """:meth:`cover` the columns of the ``size - 1`` explicit nodes from ``k_lo`` of lattice
        step ``j``; whether :attr:`phi` grew."""
        c = k_lo + j // self.split
        return self.cover(c, c + size - 2)

    def factors(self, k_lo: int, size: int, j: int, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(E, A0, A1)`` of lattice step ``j`` of length ``h = e^(j q)`` for a kernel of
        ``size`` nodes (the tail first, then ``k_lo ..``), as :func:`.soe.absorb_factors` with
        ``z = z_K`` read from the table (``A1 = h phi2``, ``A0 = h phi1 - A1``)."""
        self.cover_step(k_lo, size, j)
        r, c = self.column(k_lo, j)
        i = c - self.c0
        tab = self.phi[:, r, i : i + size - 1]
        E = np.empty(size)
        E[0] = 1.0
        E[1:] = tab[0]
        A1 = np.empty(size)
        A1[0] = 0.5
        A1[1:] = tab[2]
        A1 *= h
        A0 = np.empty(size)
        A0[0] = 1.0
        A0[1:] = tab[1]
        A0 *= h
        A0 -= A1
        return E, A0, A1
