"""The stored memory of fractional components on a non-uniform grid, for :class:`.CaputoStepper`.

Component ``j`` (order ``a_j`` in ``(0, 1)``, lower terminal ``tau_j``) needs, at each new time
``T = t_n + h``,

    y_j(tau_j) + 1/Gamma(a_j) int_{tau_j}^{t_n} (T - s)^(a_j - 1) f_j(s) ds,

with ``f`` piecewise linear through the grid values (its value just right of a node, ``FL``,
and just left of it, ``FR``, differ only where ``f`` jumps). The grid is split at a window
start ``t_p``:

* the *window* ``[t_p, t_n]`` (a few recent intervals) is integrated exactly against the kernel
  (:func:`.weights.interval_moments`);
* the older past ``[tau, t_p]`` is compressed by the sum of exponentials of :mod:`.soe`:
  ``sum_k w_k(a) e^{-lam_k (T - t_p)} U_k`` with the exponential moments
  ``U_k = int e^{-lam_k (t_p - s)} f(s) ds``. Moving the interval ``[t_p, t_{p+1}]`` from the
  window into the moments is the rank-2 update ``U <- E U + A0 FL_p^T + A1 FR_{p+1}^T`` with
  ``E = e^{-lam h_p}`` and ``(A0, A1)`` from :func:`.soe.phi_moments` (several intervals at
  once: one product with the window rows).

Everything is stored in one array ``H`` (one column per component): row 0 the initial values,
then the moments (the SOE tail first), then the window nodes (``FL_j``, ``FR_j`` interleaved).
The whole known part of the Volterra sum at ``T`` is then a single product ``C @ H`` with a
weight vector ``C`` per order that depends only on the window's interval lengths and ``h``, so
it is cached: uniform steps (which repeat bit for bit) compute it once. A retried step with a
new ``h`` recomputes only ``C`` (a few interval moments and one exponential per node) and the
product; the moments are not touched.

A component added at ``t_n`` gets a zero column: its ``f`` values before its lower terminal
are zero, so every interval before ``tau_j`` weighs nothing without any mask.

Range of the exponential sum. The SOE is accurate for lags in ``[min_lag, max_lag]``. The
invariant kept is: all compressed history lies at least ``kernel.min_lag`` behind the current
node (``t_n - t_p >= min_lag``), and the kernel reaches the longest lag of the next evaluation.
Both ends follow the run (unless ``min_lag`` is fixed by the caller):

* intervals are compressed ``BATCH`` at a time (one rank-``2 BATCH`` product, so each step
  makes about one pass over the moments: the evaluation), once the window holds
  ``K_MIN + BATCH`` intervals and those lie ``min_lag`` behind ``t_n``; ``K_MIN`` stay exact.
  If the steps shrink so that the window reaches ``K_MAX`` intervals, ``min_lag`` is lowered
  and nodes are added above the lattice with *zero* moments: those nodes have ``lam >= (log(1/tol) + 8) / min_lag_old`` and all compressed history lies at least
  ``min_lag_old`` behind every future evaluation time, so their true contribution is below
  ``tol e^-8`` for good. If the steps grow (the window span exceeds ``SHRINK * min_lag``) the
  top nodes are dropped by the same argument.
* when an evaluation lag would exceed ``max_lag``, nodes are added below the lattice; their
  moments equal the tail's (to a relative ``tol e^-2``: ``lam x`` is that small for them).

So the number of terms is ``(log(max lag / min lag) + log(1/tol) + O(1)) / du`` for the lags of
the run itself, whatever the first step was.

``history="direct"`` keeps every interval in the window (exact ``O(n)`` sums per step); its
weights are cached only for the current node (a retried step), so the cache holds at most
``_DIRECT_CACHE`` history-length vectors.
"""

from __future__ import annotations

import numpy as np

from ..weights import interval_moments
from .soe import SOEKernel, phi_moments, soe_nodes, soe_weights

__all__ = ["CaputoMemory"]

K_MIN = 1  # window intervals kept exact after compression
BATCH = 16  # intervals compressed together (one rank-2*BATCH product every BATCH steps)
K_MAX = K_MIN + 2 * BATCH  # window intervals allowed before min_lag is lowered
SHRINK = 16.0  # window span (in units of min_lag) above which min_lag is raised
_CACHE = 64  # cached weight vectors (SOE)
_DIRECT_CACHE = 4  # cached weight vectors (direct history, current node only)
_GEMM_SIZE = 1 << 18  # rows * inner * columns of one product in the update: OpenBLAS runs
# products up to this size on one thread; larger ones start threads, which on busy cores made the
# update 10-40x slower than single-threaded (measured on 2 loaded cores)


def _aligned(kernel: SOEKernel) -> SOEKernel:
    """The lower end moved down to a multiple of 4 lattice points (a factor ``e^(4 du)`` in
    ``max_lag``), so that runs whose memories grow alike get the same nodes."""
    k_lo = 4 * (kernel.k_lo // 4)
    return kernel if k_lo == kernel.k_lo else SOEKernel(kernel.tol, kernel.du, k_lo, kernel.k_hi)


def _exp_neg(x: np.ndarray) -> np.ndarray:
    """``e^-x`` with values below 1e-290 set to zero (no subnormal numbers in the products)."""
    with np.errstate(under="ignore"):
        e = np.exp(-x)
    e[e < 1e-290] = 0.0
    return e


class _Weights:
    """Weights of one evaluation ``T = t_n + h``: ``known = C @ H[:R]`` and the new interval's
    coefficients (per order, or per column when several orders are present)."""

    __slots__ = ("C", "R", "cP", "cL", "cR", "ext")

    def __init__(self, C, R, cP, cL, cR):
        self.C, self.R, self.cP, self.cL, self.cR = C, R, cP, cL, cR
        self.ext = None  # the caller's own data derived from these weights


class CaputoMemory:
    r"""Memory of ``ncols`` fractional components (see the module docstring).

    For column ``j`` (order :math:`a_j \in (0, 1)`, lower terminal :math:`\tau_j` the node
    where it was added) it evaluates
    :math:`y_j(\tau_j) + \frac{1}{\Gamma(a_j)} \int_{\tau_j}^{t_n} (T - s)^{a_j - 1} f_j(s)\, ds`
    at :math:`T = t_n + h` (:meth:`known`), ``f`` piecewise linear through the pushed values.

    Parameters
    ----------
    history : {"soe", "direct"}
        ``"soe"``: the older past compressed by a sum of exponentials; ``"direct"``: every
        interval kept (exact ``O(n)`` sums per step).
    tol : float
        Relative accuracy of the exponential sum (see :func:`.soe.soe_nodes`).
    min_lag : float or None
        Fixed shortest compressed lag, or ``None`` to follow the steps.
    max_lag : float
        Longest lag the exponential sum needs to represent to ``tol`` (the run's length).

    Examples
    --------
    Two columns, :math:`y_0 = 2` with :math:`f = 1` (order 0.5) and :math:`y_0 = 0` with
    :math:`f = 1 + t` (order 0.8), 200 steps of 0.01; ``f`` is linear, so the only error is
    the exponential sum's, against
    :math:`I^{a} 1 = t^{a}/\Gamma(a+1)` and :math:`I^{a} t = t^{a+1}/\Gamma(a+2)`:

    >>> import math
    >>> import numpy as np
    >>> from fode.solvers.history.memory import CaputoMemory
    >>> mem = CaputoMemory("soe", 1e-10, None, 100.0)
    >>> mem.add_columns(np.array([2.0, 0.0]), np.array([0.5, 0.8]))
    >>> mem.start(np.array([1.0, 1.0]))
    >>> for n in range(1, 201):
    ...     mem.push(0.01, np.array([1.0, 1.0 + 0.01 * n]))
    >>> t = 2.0
    >>> exact = [2 + t ** 0.5 / math.gamma(1.5), t ** 0.8 / math.gamma(1.8) + t ** 1.8 / math.gamma(2.8)]
    >>> bool(np.max(np.abs(mem.values_now() - exact)) < 1e-11), mem.n_terms < 200
    (True, True)
    """

    def __init__(self, history: str, tol: float, min_lag: float | None, max_lag: float):
        self.soe = history == "soe"
        self.tol = tol
        self.fixed_min_lag = min_lag
        self.max_lag = max_lag
        self.kernel: SOEKernel | None = None
        self.H = np.zeros((8, 0))
        self.L = 0  # rows 1..L: exponential moments (row 1 the tail)
        self.nw = -1  # window intervals (-1: no node yet)
        self.wlen: tuple[float, ...] = ()  # window interval lengths (SOE)
        self._wspan = 0.0  # their sum
        self._dlen = np.zeros(64)  # interval lengths (direct)
        self.absorbed_span = 0.0  # t_p - (first compressed node)
        self.node = 0  # global index of the current node
        self.col_start = np.zeros(0, dtype=np.int64)
        self.orders: tuple[float, ...] = ()
        self.oi = np.zeros(0, dtype=np.intp)
        self._ar = np.zeros(0, dtype=np.intp)
        self._Wo = None  # (L, k) SOE weights per order
        self._cache: dict = {}
        self._acache: dict = {}
        self._jumps: set[int] = set()  # global indices of window nodes where f jumps (FL != FR)

    # ------------------------------------------------------------------ layout ---
    @property
    def ncols(self) -> int:
        """Number of components (columns)."""
        return self.H.shape[1]

    @property
    def n_terms(self) -> int:
        """Exponential terms plus window intervals: the per-step work per component."""
        return self.L + max(self.nw, 0)

    @property
    def _w0(self) -> int:
        return 1 + self.L

    def _rows_used(self) -> int:
        return 1 + self.L + 2 * (self.nw + 1)

    def add_columns(self, y0: np.ndarray, alpha: np.ndarray) -> None:
        """New components with value ``y0`` at the current node and no history.

        Parameters
        ----------
        y0 : ndarray, shape (k,)
            Their values now (the Caputo initial values at their lower terminal).
        alpha : ndarray, shape (k,)
            Their orders, in ``(0, 1)``.
        """
        k = y0.size
        n = self.ncols
        alpha = np.asarray(alpha, dtype=float)
        buf = self.H.base if self.H.base is not None and self.H.base.shape[0] == self.H.shape[0] else None
        if buf is None or buf.shape[1] < n + k:  # grow the storage geometrically
            buf = np.zeros((self.H.shape[0], max(2 * n, n + k, 8)))
            used = min(self._used_rows(), self.H.shape[0])
            buf[:used, :n] = self.H[:used]
        buf[:, n : n + k] = 0.0
        buf[0, n : n + k] = y0
        self.H = buf[:, : n + k]
        self.col_start = np.concatenate([self.col_start, np.full(k, self.node, dtype=np.int64)])
        known = np.asarray(self.orders, dtype=float)
        pos = np.minimum(np.searchsorted(known, alpha), max(known.size - 1, 0))
        if known.size and np.array_equal(known[pos], alpha):  # no new order
            self._set_oi(np.concatenate([self.oi, pos.astype(np.intp)]))
        else:
            self._set_orders(np.concatenate([self._column_orders()[:n], alpha]))

    def delete_columns(self, idx: np.ndarray) -> None:
        """Remove components (their history goes with them).

        The later columns move down in place (the storage is kept for new columns), so the
        column order is that of :func:`numpy.delete`.

        Parameters
        ----------
        idx : array_like of int
            Column indices, as for :func:`numpy.delete`.
        """
        n = self.ncols
        gone = np.zeros(n, dtype=bool)
        gone[idx] = True
        keep = np.flatnonzero(~gone)
        if keep.size < n:
            first = int(np.argmax(gone))
            used = min(self._used_rows(), self.H.shape[0])
            moved = keep[first:]
            if moved.size:
                self.H[:used, first : keep.size] = self.H[:used, moved]
            self.H = self.H[:, : keep.size]
        self.col_start = self.col_start[keep]
        self._after_removal(self.oi[keep])

    def remove_columns(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Remove components, filling their places with the last columns (their history goes
        with them): the data moved is that of ``len(idx)`` columns at most, where
        :meth:`delete_columns` moves every column after the first removed one.

        Parameters
        ----------
        idx : array_like of int
            Column indices (distinct).

        Returns
        -------
        src, dst : ndarray of int
            Column ``src[k]`` is now column ``dst[k]``; the other kept columns keep their index.
        """
        n = self.ncols
        gone = np.zeros(n, dtype=bool)
        gone[idx] = True
        n_new = n - int(np.count_nonzero(gone))
        dst = np.flatnonzero(gone[:n_new])  # freed places below the new end
        src = n_new + np.flatnonzero(~gone[n_new:])  # the kept columns beyond it
        if src.size:
            used = min(self._used_rows(), self.H.shape[0])
            self.H[:used, dst] = self.H[:used, src]
        self.H = self.H[:, :n_new]
        col_start, oi = self.col_start.copy(), self.oi.copy()
        col_start[dst], oi[dst] = col_start[src], oi[src]
        self.col_start, oi = col_start[:n_new], oi[:n_new]
        self._after_removal(oi)
        return src, dst

    def _after_removal(self, oi: np.ndarray) -> None:
        """The compression and orders after columns left (``oi``: the kept columns' order indices)."""
        if self.ncols == 0:
            self._reset_compression()
        elif not self.soe:
            self._trim_direct()
        if (
            self.orders
            and oi.size
            and (len(self.orders) == 1 or np.all(np.bincount(oi, minlength=len(self.orders)) > 0))
        ):
            self._set_oi(oi)  # every order still present
        else:
            self._set_orders(np.asarray(self.orders, dtype=float)[oi] if self.orders else np.zeros(oi.size))

    def _used_rows(self) -> int:
        """Rows of ``H`` that hold data (the rest is scratch space)."""
        return self._rows_used() if self.nw >= 0 else 1 + self.L

    def set_column_orders(self, idx: np.ndarray, alpha: np.ndarray) -> None:
        """Change the orders of some components (their stored history is kept).

        Parameters
        ----------
        idx : array_like of int
            Column indices.
        alpha : array_like
            The new orders, in ``(0, 1)``.
        """
        a = self._column_orders()
        a[idx] = alpha
        self._set_orders(a)

    def _column_orders(self) -> np.ndarray:
        return np.asarray(self.orders, dtype=float)[self.oi] if self.orders else np.zeros(self.ncols)

    def _set_oi(self, oi: np.ndarray) -> None:
        """New per-column order indices with the same set of orders (weights per order kept)."""
        self.oi = oi
        self._ar = np.arange(oi.size) if len(self.orders) > 1 else self._ar[:0]  # (read with several)
        if len(self.orders) > 1:  # the cached per-column coefficients follow the columns
            self._cache.clear()

    def _set_orders(self, a: np.ndarray) -> None:
        orders, oi = np.unique(a, return_inverse=True)
        self.orders = tuple(float(o) for o in orders)
        self.oi = oi.astype(np.intp).reshape(-1)
        self._ar = np.arange(self.oi.size)
        self._refresh_weights()

    def _refresh_weights(self) -> None:
        self._cache.clear()
        if self.kernel is not None and self.orders:
            self._Wo = np.column_stack([soe_weights(self.kernel, o) for o in self.orders])
        else:
            self._Wo = None

    def _reset_compression(self) -> None:
        """No column left: forget the compressed past (its moments are gone with the columns)."""
        if self.L:
            w0 = self._w0
            rows = 2 * (self.nw + 1)
            self.H[1 : 1 + rows] = self.H[w0 : w0 + rows]
        self.L = 0
        self.kernel = None
        self.absorbed_span = 0.0
        self._acache.clear()
        if not self.soe:
            self._trim_direct()

    # ------------------------------------------------------------------- nodes ---
    def _reserve(self, rows: int) -> None:
        if rows > self.H.shape[0]:
            new = np.zeros((max(rows, 2 * self.H.shape[0]), self.H.shape[1]))
            used = self._rows_used() if self.nw >= 0 else 1 + self.L
            new[:used] = self.H[:used]
            self.H = new

    def start(self, f: np.ndarray) -> None:
        """The first node (the initial time).

        Parameters
        ----------
        f : ndarray, shape (ncols,)
            The ``f`` values there.
        """
        self.nw = 0
        self._reserve(self._w0 + 2)
        self.H[self._w0 : self._w0 + 2] = f

    def set_current_left(self, f: np.ndarray) -> None:
        """``f`` jumped at the current node: set the value going forward.

        Parameters
        ----------
        f : ndarray, shape (ncols,)
            The value just right of the node (the one left of it is kept).
        """
        self.H[self._w0 + 2 * self.nw] = f
        self._jumps.add(self.node)

    def push(self, h: float, f: np.ndarray) -> None:
        """A new node ``h`` after the current one (no jump there).

        Parameters
        ----------
        h : float
            Its distance from the current node, > 0.
        f : ndarray, shape (ncols,)
            The ``f`` values at it.
        """
        r = self._w0 + 2 * (self.nw + 1)
        if r + 2 > self.H.shape[0]:
            self._reserve(r + 2)
        self.H[r : r + 2] = f
        self.nw += 1
        self.node += 1
        if self.soe:
            self.wlen = self.wlen + (h,)
            self._wspan = sum(self.wlen)
            if self.nw >= K_MIN + BATCH:
                self._compress()
        else:
            n = self.nw
            if n > self._dlen.size:
                self._dlen = np.concatenate([self._dlen, np.zeros(self._dlen.size)])
            self._dlen[n - 1] = h
            self._cache.clear()
            if self.ncols == 0:
                self._trim_direct()

    def _trim_direct(self) -> None:
        """Direct history: drop the nodes before every present component's lower terminal."""
        if self.nw <= 0:
            return
        first_node = self.node - self.nw
        start = int(self.col_start.min()) if self.ncols else self.node
        drop = min(max(start - first_node, 0), self.nw)
        if drop:
            w0 = self._w0
            rows = 2 * (self.nw + 1 - drop)
            self.H[w0 : w0 + rows] = self.H[w0 + 2 * drop : w0 + 2 * drop + rows]
            self._dlen[: self.nw - drop] = self._dlen[drop : self.nw]
            self.nw -= drop
            self._cache.clear()

    # ------------------------------------------------------------- compression ---
    def _compress(self) -> None:
        """Move the oldest window intervals into the exponential moments, ``BATCH`` at a time
        (see the module docstring)."""
        nw = self.nw
        if self.ncols == 0:  # nothing to remember: just forget the oldest intervals
            self._drop_window(nw - K_MIN)
            return
        # lag_j = t_n - t_{p+j}: how far behind t_n the right end of the j-th oldest interval is
        lags = np.cumsum(self.wlen[:0:-1])[::-1]  # lags[j - 1] = lag_j, j = 1 .. nw - 1
        n_max = nw - K_MIN  # at most this many intervals leave the window
        fixed = self.fixed_min_lag
        if self.kernel is None:
            if fixed is not None:
                if lags[n_max - 1] < fixed:
                    return
                self._init_kernel(fixed)
            else:
                self._init_kernel(0.5 * float(lags[min(BATCH, n_max) - 1]))
        m = int(np.count_nonzero(lags[:n_max] >= self.kernel.min_lag))
        if m < BATCH and fixed is None and nw >= K_MAX:  # the steps shrank: reach shorter lags
            self._set_kernel(self.kernel.covering(min_lag=0.5 * float(lags[n_max - 1])))
            m = n_max
        if m == 0:
            return
        self._absorb(m)
        if fixed is None and self._wspan > SHRINK * self.kernel.min_lag:  # the steps grew
            self._set_kernel(self.kernel.covering(min_lag=0.5 * self._wspan))

    def _drop_window(self, m: int) -> None:
        """Forget the ``m`` oldest window intervals (no column to remember them)."""
        if m <= 0:
            return
        w0 = self._w0
        rows = 2 * (self.nw - m + 1)
        self.H[w0 : w0 + rows] = self.H[w0 + 2 * m : w0 + 2 * m + rows]
        self.wlen = self.wlen[m:]
        self._wspan = sum(self.wlen)
        self.nw -= m
        if self._jumps:
            first = self.node - self.nw
            self._jumps = {g for g in self._jumps if g > first}

    def _init_kernel(self, min_lag: float) -> None:
        span = self._wspan  # from the first node to be compressed to t_n
        max_lag = max(min(self.max_lag, 8.0 * span), 4.0 * min_lag)
        self.absorbed_span = 0.0
        self._set_kernel(_aligned(soe_nodes(min_lag, max_lag, self.tol)))

    def _set_kernel(self, new: SOEKernel) -> None:
        """Change the node range; moments of the nodes kept are kept (same lattice)."""
        old = self.kernel
        L_new = new.size
        w0_old, w0_new = self._w0, 1 + L_new
        rows_w = 2 * (self.nw + 1)
        H = np.zeros((max(self.H.shape[0], w0_new + rows_w + 2), self.ncols))
        H[0] = self.H[0]
        if old is not None:
            U = self.H[1 : 1 + self.L]
            H[1] = U[0]  # tail
            lo = max(old.k_lo, new.k_lo)
            hi = min(old.k_hi, new.k_hi)
            if hi >= lo:
                H[2 + lo - new.k_lo : 2 + hi - new.k_lo + 1] = U[1 + lo - old.k_lo : 1 + hi - old.k_lo + 1]
            if new.k_lo < old.k_lo:  # nodes below the old range: lam x was negligible, like the tail
                H[2 : 2 + old.k_lo - new.k_lo] = U[0]
            # nodes above the old range start at zero (their contribution is below tol e^-8)
        H[w0_new : w0_new + rows_w] = self.H[w0_old : w0_old + rows_w]
        self.H = H
        self.kernel = new
        self.L = L_new
        self._acache.clear()
        self._refresh_weights()

    def _absorb(self, m: int) -> None:
        """Compress the ``m`` oldest window intervals: ``U <- E U + A F`` with ``F`` the window
        rows of nodes ``0 .. m`` (one product for the whole batch)."""
        lens = self.wlen[:m]
        first = self.node - self.nw  # global index of the window's first node
        jump = bool(self._jumps) and any(first < g <= first + m for g in self._jumps)
        E2, A = self._absorb_factors(lens, jump)
        w0 = self._w0
        U = self.H[1:w0]
        if jump:  # every FL_j and FR_j row
            F = self.H[w0 : w0 + 2 * m + 2]
        else:  # FL_j = FR_j for j >= 1: the FL rows of nodes 0 .. m carry everything
            F = self.H[w0 : w0 + 2 * m + 1 : 2]
        nf = self.ncols
        step = max(16, _GEMM_SIZE // (U.shape[0] * F.shape[0]))
        if step >= nf:
            U *= E2
            U += A @ F
        else:  # (block by block: each block of U is scaled and updated while in the cache)
            tmp = np.empty((U.shape[0], step))
            for c0 in range(0, nf, step):
                c1 = min(c0 + step, nf)
                out = tmp[:, : c1 - c0]
                np.matmul(A, F[:, c0:c1], out=out)
                block = U[:, c0:c1]
                block *= E2
                block += out
        self.absorbed_span += sum(lens)
        self._drop_window(m)

    def _absorb_factors(self, lens: tuple[float, ...], jump: bool):
        """``E = e^{-lam (t_{p+m} - t_p)}`` and the coefficients ``A`` of the window rows:
        interval ``j`` adds ``e^{-lam r_j} (A0(h_j) FL_j + A1(h_j) FR_{j+1})``, ``r_j`` the time
        from its right end to ``t_{p+m}``. Without a jump the two rows of a node are merged."""
        key = (lens, jump)
        hit = self._acache.get(key)
        if hit is None:
            lam = self.kernel.lam
            m = len(lens)
            hs = np.array(lens)
            r = np.append(np.cumsum(hs[:0:-1])[::-1], 0.0)  # r_j = sum(lens[j+1:])
            A0, A1 = phi_moments(lam[:, None] * np.ones(m), hs)  # (L, m)
            decay = _exp_neg(lam[:, None] * r)
            if jump:
                A = np.zeros((lam.size, 2 * m + 2))
                A[:, 0 : 2 * m : 2] = A0 * decay  # FL_j, j = 0 .. m-1
                A[:, 3 : 2 * m + 2 : 2] = A1 * decay  # FR_{j+1}
            else:
                A = np.zeros((lam.size, m + 1))
                A[:, :m] = A0 * decay
                A[:, 1:] += A1 * decay
            hit = (_exp_neg(lam * float(hs.sum()))[:, None], A)
            if len(self._acache) >= _CACHE:
                self._acache.clear()
            self._acache[key] = hit
        return hit

    # -------------------------------------------------------------- evaluation ---
    def known(self, h: float):
        """The known part of the Volterra sum at ``T = t_n + h``, per column.

        Parameters
        ----------
        h : float
            Length of the new interval, >= 0.

        Returns
        -------
        P : ndarray, shape (ncols,)
            :math:`y(\\tau) + I^a f(T)` over the stored past (the new interval excluded).
        weights : object
            The cached weights; ``weights.cL`` and ``weights.cR`` are the coefficients of
            ``f`` at the new interval's left and right ends (``cP = cL + cR`` its moment), per
            column (scalars when all orders are equal).
        """
        if self.soe:
            if (
                self.kernel is not None
                and self.absorbed_span + self._wspan + h > self.kernel.max_lag
                and self.kernel.max_lag < self.max_lag
            ):
                need = self.absorbed_span + self._wspan + h
                self._set_kernel(_aligned(self.kernel.covering(max_lag=min(self.max_lag, 4.0 * need))))
            key = (self.wlen, h)
        else:
            key = h
        w = self._cache.get(key)
        if w is None:
            w = self._build(h)
            if len(self._cache) >= (_CACHE if self.soe else _DIRECT_CACHE):
                self._cache.clear()
            self._cache[key] = w
        P = self._product(w.C, self.H[: w.R])
        if len(self.orders) > 1:
            P = P[self.oi, self._ar]
        return P, w

    @staticmethod
    def _product(C: np.ndarray, H: np.ndarray) -> np.ndarray:
        """``C @ H`` in column blocks of at most ``_GEMM_SIZE`` products each (one thread)."""
        nf = H.shape[1]
        step = max(16, _GEMM_SIZE // max(C.size, 1))  # C.size: products per column
        if step >= nf:
            return C @ H
        out = np.empty(C.shape[:-1] + (nf,))
        for c0 in range(0, nf, step):
            np.matmul(C, H[:, c0 : c0 + step], out=out[..., c0 : c0 + step])
        return out

    def values_now(self) -> np.ndarray:
        """:math:`y(\\tau) + I^a f` at the current node, per column (a new array)."""
        if self.nw < 0:
            return self.H[0].copy()
        return self.known(0.0)[0]

    def _build(self, h: float) -> _Weights:
        nw = self.nw
        if self.soe:
            lens = np.array(self.wlen + (h,))
        else:
            lens = np.append(self._dlen[:nw], h)
        far = np.cumsum(lens[::-1])[::-1]  # T - left end of each interval
        near = np.append(far[1:], 0.0)  # T - right end
        w0 = self._w0
        R = w0 + 2 * (nw + 1)
        k = len(self.orders)
        C = np.zeros((k, R))
        C[:, 0] = 1.0
        cP, cL, cR = np.empty(k), np.empty(k), np.empty(k)
        if self.L:
            C[:, 1:w0] = (self._Wo * _exp_neg(self.kernel.lam * far[0])[:, None]).T
        for q, order in enumerate(self.orders):
            m0, m1 = interval_moments(far, near, order)
            C[q, w0 : w0 + 2 * nw : 2] = (m0 - m1)[:nw]  # FL_j: left node of interval j
            C[q, w0 + 3 : w0 + 2 * nw + 2 : 2] = m1[:nw]  # FR_j: right node of interval j - 1
            cP[q], cL[q], cR[q] = m0[nw], m0[nw] - m1[nw], m1[nw]
        if k == 1:
            return _Weights(C[0], R, float(cP[0]), float(cL[0]), float(cR[0]))
        return _Weights(C, R, cP[self.oi], cL[self.oi], cR[self.oi])
