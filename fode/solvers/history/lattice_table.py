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
``K`` and ``q`` only, not on the order in which runs needed the blocks. So the runs of a process
share one table per ``q`` (:func:`shared_table`), and a run's results do not depend on the runs
before it. Compiled loops read the table (numba's ``exp`` is not numpy's), so they and the numpy
path use the same numbers.
"""

from __future__ import annotations

import math
import threading

import numpy as np

__all__ = ["BLOCK", "LatticeTable", "shared_rows", "shared_table"]

#: columns per block of the table (a block holds ``split * BLOCK`` products ``z_K``)
BLOCK = 64
#: most tables :func:`shared_table` keeps (one per lattice spacing; the oldest goes first)
SHARED_TABLES = 8
#: most sets of rows :func:`shared_rows` keeps (one per kernel, orders and rule; the oldest goes first)
SHARED_ROW_SETS = 8
#: ``(phi1, phi2)`` of the tail node ``lam = 0`` (module docstring)
_TAIL = (1.0, 0.5)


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


def _holds(held: tuple[int, np.ndarray], c_lo: int, c_hi: int) -> bool:
    c0, phi = held
    return c0 <= c_lo and c_hi < c0 + phi.shape[2]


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
    held : tuple of (int, ndarray)
        ``(c0, phi)``: the first column held and ``phi``, shape ``(3, split, columns)``, whose
        ``phi[:, r, c - c0]`` holds the three values of ``K = split c + r``. Growth replaces the
        pair (the arrays are never written after): read it once and use both.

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
    >>> E, A = table.factors(kernel.k_lo, kernel.size, -37)
    >>> A0, A1 = A.T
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
        self.held: tuple[int, np.ndarray] = (0, np.empty((3, self.split, 0)))
        self._lock = threading.Lock()

    @property
    def c0(self) -> int:
        """The first column held."""
        return self.held[0]

    @property
    def phi(self) -> np.ndarray:
        """The table, ``(3, split, columns)`` (see :attr:`held`)."""
        return self.held[1]

    def cover(self, c_lo: int, c_hi: int) -> bool:
        """Hold the columns ``c_lo .. c_hi`` (adding whole blocks); whether :attr:`held` grew (a
        new pair: arrays and offsets taken before stay valid for what they held)."""
        if _holds(self.held, c_lo, c_hi):
            return False
        with self._lock:  # (runs in threads share the table: one grows it at a time)
            if _holds(self.held, c_lo, c_hi):
                return False
            c0, phi = self.held
            held = phi.shape[2]
            first = (c_lo // BLOCK) * BLOCK
            last = (c_hi // BLOCK + 1) * BLOCK  # (exclusive)
            if held:
                first, last = min(first, c0), max(last, c0 + held)
            new = np.empty((3, self.split, last - first))
            for b in range(first, last, BLOCK):
                if held and c0 <= b < c0 + held:
                    new[:, :, b - first : b - first + BLOCK] = phi[:, :, b - c0 : b - c0 + BLOCK]
                else:
                    new[:, :, b - first : b - first + BLOCK] = _block(self.q, self.split, b)
            self.held = (first, new)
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

    def factors(self, k_lo: int, size: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        """``(E, A)`` of lattice step ``j`` (of length ``h = e^(j q)``, ``math.exp(j * q)`` as the
        adaptive loops compute it) for a kernel of ``size`` nodes (the tail first, then
        ``k_lo ..``): ``E = e^(-z)`` and the columns ``A0``, ``A1`` of ``A``, shape ``(size, 2)``,
        as :func:`.soe.absorb_factors` with ``z = z_K`` read from the table (``A1 = h phi2``,
        ``A0 = h phi1 - A1``)."""
        h = math.exp(j * self.q)
        split = self.split
        r, c = j % split, k_lo + j // split  # (:meth:`column`)
        c0, phi = self.held
        lo = c - c0
        if lo < 0 or lo + size - 1 > phi.shape[2]:  # (:meth:`cover_step`, inline)
            self.cover(c, c + size - 2)
            c0, phi = self.held
            lo = c - c0
        E = np.empty(size)
        E[0] = 1.0
        E[1:] = phi[0, r, lo : lo + size - 1]
        # [phi1, phi2] (the tail's [1, 1/2] first) times h, then A0 = h phi1 - A1: four numpy calls
        A = np.empty((size, 2))
        A[0] = _TAIL
        A[1:] = phi[1:, r, lo : lo + size - 1].T
        A *= h
        A[:, 0] -= A[:, 1]
        return E, A


_SHARED: dict[tuple[float, int], LatticeTable] = {}
_SHARED_LOCK = threading.Lock()


def shared_table(q: float, split: int) -> LatticeTable:
    """The process's table of lattice spacing ``q`` and ``split`` (made on first use; the runs of a
    process share it, module docstring), at most :data:`SHARED_TABLES` of them.

    >>> from fode.solvers.history.lattice_table import shared_table
    >>> shared_table(0.04, 8) is shared_table(0.04, 8), shared_table(0.04, 8) is shared_table(0.05, 8)
    (True, False)
    """
    key = (float(q), int(split))
    table = _SHARED.get(key)
    if table is None:
        with _SHARED_LOCK:  # (runs in threads: one adds a table at a time, so two never race to evict)
            table = _SHARED.get(key)
            if table is None:
                table = LatticeTable(q, split)
                while len(_SHARED) >= SHARED_TABLES:
                    _SHARED.pop(next(iter(_SHARED)))
                _SHARED[key] = table
    return table


_ROWS: dict[tuple, tuple[dict, dict, dict]] = {}
_ROWS_LOCK = threading.Lock()


def shared_rows(key: tuple) -> tuple[dict, dict, dict]:
    """Three dicts shared by the runs of a process whose lattice rows are the same numbers: ``key``
    names everything a row is derived from (the table's ``q`` and ``split``, the kernel's first
    node and size, the weights of each order, the rule), and the dicts map a lattice index to
    the rows its user derived from :meth:`LatticeTable.factors` (the adaptive engine's
    ``_Engine._factors``: ``E``, ``A``, ``w E`` per order; the scalar path's 1-D pair; the
    halves' ``w (A0 + A1)``, ``_Engine._half_factors``). A run then derives the rows of each
    lattice index once per process, not once per run. At most :data:`SHARED_ROW_SETS` keys are
    kept (the oldest goes first; a run holding its dicts keeps them).

    >>> from fode.solvers.history.lattice_table import shared_rows
    >>> shared_rows(("k", 1)) is shared_rows(("k", 1)), shared_rows(("k", 1)) is shared_rows(("k", 2))
    (True, False)
    """
    rows = _ROWS.get(key)
    if rows is None:
        with _ROWS_LOCK:  # (runs in threads: one adds a key at a time)
            rows = _ROWS.get(key)
            if rows is None:
                rows = ({}, {}, {})
                while len(_ROWS) >= SHARED_ROW_SETS:
                    _ROWS.pop(next(iter(_ROWS)))
                _ROWS[key] = rows
    return rows
