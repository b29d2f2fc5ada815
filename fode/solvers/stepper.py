"""``CaputoStepper``: a multi-order Caputo system stepped on a non-uniform grid.

Each component ``i`` has its own order ``a_i`` in ``(0, 1]`` and its own lower terminal
``tau_i`` (the time it was added):

    y_i(t) = y_i(tau_i) + 1/Gamma(a_i) int_{tau_i}^t (t-s)^(a_i-1) f_i(s, y(s)) ds.

This is what contact mechanics needs: a fractional contact's memory starts at its own
onset, not at ``t0`` (see DESIGN.md), and contacts come and go while the others keep their
memory. Components are added and removed between steps; a step may be any length, and a
step that crosses a root of an event function is re-taken with the exact shortened length
(the product-integration weights of that step are recomputed, nothing is interpolated).

Scheme (a predictor-corrector of fractional Adams-Bashforth-Moulton type, one correction):
``f`` is piecewise linear through the grid values; the predictor takes ``f`` constant
(``f_n``) on the new interval, the corrector linear through ``f_n`` and ``f(T, y^P)``. Order-1
components reduce to Heun's method. Intervals near ``T`` are integrated exactly
(:func:`.weights.interval_moments`); older history is either summed directly
(``history="direct"``, ``O(n)`` per step) or compressed by a sum of exponentials
(``history="soe"``, :mod:`.soe`, cost per step independent of the memory length; relative
kernel error ``soe_tol``). The split point keeps at least ``min_lag`` of exact history
behind ``T`` so the SOE is only used where it is accurate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import brentq

from .problem import validate_orders
from .soe import phi_moments, soe_nodes, soe_weights
from .weights import interval_moments

__all__ = ["CaputoStepper", "StepReport"]


@dataclass
class StepReport:
    """What one call of :meth:`CaputoStepper.step` did."""

    t: float
    h: float
    fired: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=int))
    status: int = 0
    message: str = ""


class _Buffer:
    """Growable 2-D array (rows appended, columns inserted/deleted)."""

    def __init__(self, ncols: int, capacity: int = 64):
        self.data = np.zeros((capacity, ncols))
        self.n = 0

    @property
    def view(self) -> np.ndarray:
        return self.data[: self.n]

    def append(self, row: np.ndarray) -> None:
        if self.n == self.data.shape[0]:
            new = np.zeros((2 * self.data.shape[0], self.data.shape[1]))
            new[: self.n] = self.data[: self.n]
            self.data = new
        self.data[self.n] = row
        self.n += 1

    def drop_first(self, k: int) -> None:
        if k:
            self.data[: self.n - k] = self.data[k: self.n]
            self.n -= k

    def add_columns(self, k: int) -> None:
        self.data = np.hstack([self.data, np.zeros((self.data.shape[0], k))])

    def delete_columns(self, idx) -> None:
        self.data = np.delete(self.data, idx, axis=1)


class CaputoStepper:
    """Step ``D^{a_i} y_i = f_i(t, y)`` with per-component orders and lower terminals.

    Parameters
    ----------
    fun : ``fun(t, y) -> array`` of the current length of ``y``.
    t0 : start time (the lower terminal of the initial components).
    y0 : initial values, shape ``(n,)`` (``n`` may be 0: components can be added later).
    alpha : orders in ``(0, 1]``, scalar or one per component.
    history : ``"soe"`` (compressed, default for long runs), ``"direct"`` (exact sums), or
        ``"auto"`` (= ``"soe"``).
    soe_tol : relative accuracy of the exponential-sum kernel (default 1e-10).
    min_lag : history closer than this to the evaluation time is integrated exactly
        (default: half of the first step).
    max_lag : longest memory the SOE must represent to ``soe_tol`` (default 1e3 time units;
        longer memories stay accurate to about ``soe_tol * (lag / max_lag)``).
    """

    def __init__(self, fun: Callable, t0: float, y0, alpha, *, history: str = "auto",
                 soe_tol: float = 1e-10, min_lag: float | None = None, max_lag: float = 1e3,
                 method: str = "pece"):
        if not callable(fun):
            raise ValueError("fun must be a callable fun(t, y)")
        if method != "pece":
            raise ValueError(f"method must be 'pece' (the stepper's scheme), got {method!r}")
        if history not in ("auto", "soe", "direct"):
            raise ValueError(f"history must be 'auto', 'soe' or 'direct', got {history!r}")
        t0 = float(t0)
        if not math.isfinite(t0):
            raise ValueError(f"t0 must be finite, got {t0!r}")
        y = np.atleast_1d(np.asarray(y0, dtype=float)).copy()
        if y.ndim != 1:
            raise ValueError(f"y0 must be 1-D, got shape {y.shape}")
        if not np.all(np.isfinite(y)):
            raise ValueError("y0 must be finite")
        a = validate_orders(alpha, y.size, high=1.0) if y.size else np.empty(0)
        if not (math.isfinite(max_lag) and max_lag > 0):
            raise ValueError(f"max_lag must be a positive finite number, got {max_lag!r}")
        if min_lag is not None and not (math.isfinite(min_lag) and 0 < min_lag < max_lag):
            raise ValueError(f"min_lag must be in (0, max_lag), got {min_lag!r}")
        self.fun = fun
        self.history = "soe" if history == "auto" else history
        self.soe_tol = float(soe_tol)
        self.max_lag = float(max_lag)
        self.min_lag = None if min_lag is None else float(min_lag)
        self._kernel = None
        self.t = t0
        self.y = y
        self.alpha = a
        self.lower_terminal = np.full(y.size, t0)
        self.n_steps = 0
        self.nfev = 0
        self.status = 0
        self.message = ""
        # window of recent grid nodes (global indices p..n) and their f values
        self._times: list[float] = [t0]
        self._p = 0  # global index of the first window node
        self._node = 0  # global index of the current node
        self._start_node = np.zeros(y.size, dtype=np.int64)
        # f at the window nodes, as the left end of the next interval (FL) and as the right end
        # of the previous one (FR): they differ only where f jumps at an event
        self._FL = _Buffer(y.size)
        self._FR = _Buffer(y.size)
        self._f = None  # f at the current node (computed lazily)
        self._f_stale = False  # True after the components changed: f must be re-evaluated
        self._WU = None  # cached W * U (fractional columns)
        self._lengths: tuple[float, ...] = ()  # lengths of the window's intervals
        self._wcache: dict = {}
        self._acache: dict = {}
        self._y_init = y.copy()  # value at each component's lower terminal
        self._U = None  # SOE moments (L, n)
        self._W = None  # SOE weights (L, n) (zero columns for order-1 components)
        if self.history == "soe":
            self._U = np.zeros((0, y.size))
        self._layout_changed()

    # ----------------------------------------------------------------- components ---
    @property
    def n_components(self) -> int:
        return self.y.size

    def add_component(self, y0: float, alpha: float) -> int:
        """Append a component whose lower terminal is the current time; returns its index."""
        return int(self.add_components([y0], [alpha])[0])

    def add_components(self, y0, alpha) -> np.ndarray:
        """Append components (lower terminal: now, zero history before it); returns indices."""
        y0 = np.atleast_1d(np.asarray(y0, dtype=float))
        if y0.ndim != 1 or not np.all(np.isfinite(y0)):
            raise ValueError("y0 of new components must be a finite 1-D array")
        a = validate_orders(alpha, y0.size, high=1.0)
        if self._f is None:  # before the first step: f is first evaluated on the full layout
            self._f = np.zeros(self.y.size)
            self._f_stale = True
        k = y0.size
        first = self.y.size
        self.y = np.concatenate([self.y, y0])
        self.alpha = np.concatenate([self.alpha, a])
        self.lower_terminal = np.concatenate([self.lower_terminal, np.full(k, self.t)])
        self._start_node = np.concatenate([self._start_node, np.full(k, self._node, dtype=np.int64)])
        self._y_init = np.concatenate([self._y_init, y0])
        self._FL.add_columns(k)
        self._FR.add_columns(k)
        self._f = np.concatenate([self._f, np.zeros(k)])
        self._WU = None
        self._f_stale = True
        if self._U is not None:
            self._U = np.hstack([self._U, np.zeros((self._U.shape[0], k))])
            if self._W is not None:
                self._W = np.hstack([self._W, self._soe_weight_columns(a)])
        self._layout_changed()
        return np.arange(first, first + k)

    def remove_components(self, indices) -> None:
        """Remove components; the others keep their memory (indices shift as ``np.delete``)."""
        idx = np.atleast_1d(np.asarray(indices, dtype=int))
        if idx.size == 0:
            return
        if np.any(idx < 0) or np.any(idx >= self.y.size):
            raise ValueError(f"component indices must be in [0, {self.y.size}), got {idx.tolist()}")
        self.y = np.delete(self.y, idx)
        self.alpha = np.delete(self.alpha, idx)
        self.lower_terminal = np.delete(self.lower_terminal, idx)
        self._start_node = np.delete(self._start_node, idx)
        self._y_init = np.delete(self._y_init, idx)
        self._FL.delete_columns(idx)
        self._FR.delete_columns(idx)
        self._WU = None
        if self._f is not None:
            self._f = np.delete(self._f, idx)
            self._f_stale = True
        if self._U is not None:
            self._U = np.delete(self._U, idx, axis=1)
            if self._W is not None:
                self._W = np.delete(self._W, idx, axis=1)
        self._layout_changed()

    def set_orders(self, indices, alpha) -> None:
        """Change the order of fractional components, keeping their lower terminals and history.

        Component ``i`` becomes ``y_i(t) = y_i(tau_i) + I^{a_new} f_i (t)`` over its *whole*
        history from ``tau_i`` (the stored values of ``f_i`` and the exponential moments do not
        depend on the order), and its current value is recomputed at the new order. Both the
        old and the new orders must lie in (0, 1): order-1 components carry no history.
        """
        idx = np.atleast_1d(np.asarray(indices, dtype=int))
        if idx.size == 0:
            return
        if np.any(idx < 0) or np.any(idx >= self.y.size):
            raise ValueError(f"component indices must be in [0, {self.y.size}), got {idx.tolist()}")
        a = validate_orders(alpha, idx.size, high=1.0)
        if np.any(a >= 1.0) or np.any(self.alpha[idx] >= 1.0):
            raise ValueError("set_orders changes fractional orders only: old and new alpha must be in (0, 1)")
        self.alpha = self.alpha.copy()
        self.alpha[idx] = a
        if self._W is not None:
            self._W[:, idx] = self._soe_weight_columns(a)
        self._layout_changed()
        self.y = self.y.copy()
        self.y[idx] = self._fractional_values_now()[np.searchsorted(self._frac_idx, idx)]
        self._f_stale = True

    def _fractional_values_now(self) -> np.ndarray:
        """``y_init + I^a f`` at the current node for the fractional components (in ``_frac_idx`` order)."""
        if not self._lengths:
            return self._y_init[self._frac_idx].copy()
        base, _, _ = self._fractional_known(0.0)  # a zero-length new interval weighs nothing
        return base

    def _fractional_known(self, h: float):
        """For a step of length ``h``: the known part of the fractional components' Volterra sum
        (initial value, exact window intervals, SOE history) and the weights ``(left, right)``
        of the new interval's two ends, masked by each component's lower terminal."""
        fi = self._frac_idx
        moments, decay = self._window_weights(h)
        n_int = len(self._lengths) + 1
        if len(self._frac_orders) == 1:
            m0, m1 = moments[self._frac_orders[0]]
            left = np.repeat((m0 - m1)[:, None], fi.size, axis=1)
            right = np.repeat(m1[:, None], fi.size, axis=1)
        else:
            left = np.empty((n_int, fi.size))
            right = np.empty((n_int, fi.size))
            a = self.alpha[fi]
            for order, (m0, m1) in moments.items():
                cols = a == order
                left[:, cols] = (m0 - m1)[:, None]
                right[:, cols] = m1[:, None]
        start = self._start_node[fi]
        if np.any(start > self._p):  # a lower terminal inside the window
            mask = (self._p + np.arange(n_int))[:, None] >= start[None, :]
            left *= mask
            right *= mask
        FL, FR = self._FL.view, self._FR.view  # window values, rows p..n
        known = (left[:-1] * FL[:-1, fi]).sum(axis=0) + (right[:-1] * FR[1:, fi]).sum(axis=0)
        base = self._y_init[fi] + known
        if decay is not None:
            if self._WU is None:
                self._WU = self._W[:, fi] * self._U[:, fi]
            base = base + decay @ self._WU
        return base, left[-1], right[-1]

    # -------------------------------------------------------------------- helpers ---
    def _soe_weight_columns(self, a: np.ndarray) -> np.ndarray:
        L = self._kernel.lam.size
        cols = np.zeros((L, a.size))
        for order in np.unique(a):
            if order < 1:
                cols[:, a == order] = soe_weights(self._kernel, float(order))[:, None]
        return cols

    def _ensure_f(self) -> None:
        """``f`` at the current node, re-evaluated after the components changed."""
        if self._f is None or self._f_stale:
            f = np.asarray(self.fun(self.t, self.y), dtype=float)
            self.nfev += 1
            if f.shape != self.y.shape:
                raise ValueError(f"fun(t, y) must return an array of shape {self.y.shape}, got {f.shape} at t = {self.t:g}")
            self._f = f
            self._f_stale = False
            if self._FL.n == 0:
                self._FL.append(f)
                self._FR.append(f)
            else:  # the value going forward; the previous interval keeps its right value
                self._FL.data[self._FL.n - 1] = f

    def _init_soe(self, h: float) -> None:
        if self.min_lag is None:
            self.min_lag = 0.5 * h
        self._kernel = soe_nodes(self.min_lag, self.max_lag, self.soe_tol)
        L = self._kernel.lam.size
        self._U = np.zeros((L, self.y.size))
        self._W = self._soe_weight_columns(self.alpha)
        self._layout_changed()

    # ------------------------------------------------------------------ the scheme ---
    def _window_weights(self, h: float):
        """Kernel moments of the window's intervals and the new one, per fractional order,
        and the SOE decay factors; cached by the interval lengths (uniform steps repeat them
        bit for bit, so a steady run computes them once)."""
        key = (self._lengths, h)
        hit = self._wcache.get(key)
        if hit is None:
            L = np.append(self._lengths, h)
            near = np.append(np.cumsum(L[::-1])[::-1][1:], 0.0)  # T - right end of each interval
            far = near + L
            moments = {order: interval_moments(far, near, order) for order in self._frac_orders}
            decay = np.exp(-self._kernel.lam * far[0]) if self._kernel is not None else None
            hit = (moments, decay)
            if len(self._wcache) > 256:
                self._wcache.clear()
            self._wcache[key] = hit
        return hit

    def _attempt(self, h: float):
        """Predictor-corrector step of length ``h`` from the current node (not committed)."""
        T = self.t + h
        y, f = self.y, self._f
        yP = y + h * f  # order-1 components: Heun
        yC_known = y + 0.5 * h * f
        c_new = np.full(y.size, 0.5 * h)
        fi = self._frac_idx
        if fi.size:
            base, left_new, right_new = self._fractional_known(h)
            ff = f[fi]
            yP[fi] = base + (left_new + right_new) * ff
            yC_known[fi] = base + left_new * ff
            c_new[fi] = right_new
        fP = np.asarray(self.fun(T, yP), dtype=float)
        yC = yC_known + c_new * fP
        fC = np.asarray(self.fun(T, yC), dtype=float)
        self.nfev += 2
        return T, yC, fC

    def _layout_changed(self) -> None:
        """Refresh the index of fractional components and the caches after add/remove."""
        self._frac_idx = np.flatnonzero(self.alpha < 1.0)
        self._frac_orders = tuple(float(v) for v in np.unique(self.alpha[self._frac_idx]))
        self._wcache = {}
        self._WU = None

    def _commit(self, T: float, yC: np.ndarray, fC: np.ndarray) -> None:
        self._lengths = self._lengths + (T - self.t,)
        self.t = T
        self.y = yC
        self._f = fC
        self._f_stale = False
        self._times.append(T)
        self._FL.append(fC)
        self._FR.append(fC)
        self._node += 1
        self.n_steps += 1
        if self._U is not None:
            self._advance_history()

    def _advance_history(self) -> None:
        """Move window nodes older than ``min_lag`` into the exponential moments."""
        times = self._times
        drop = 0
        FL, FR = self._FL.view, self._FR.view
        fi = self._frac_idx
        # keep t_now - t_p >= min_lag and at least one interval in the window
        while len(times) - drop >= 3 and times[-1] - times[drop + 1] >= self.min_lag:
            if fi.size == 0:  # no memory to keep: just forget the node
                drop += 1
                continue
            hj = self._lengths[drop]
            A0, A1, E = self._absorb_factors(hj)
            contrib = A0[:, None] * FL[drop][None, fi] + A1[:, None] * FR[drop + 1][None, fi]
            g = self._p + drop  # global index of the interval's left node
            late = self._start_node[fi] > g
            if np.any(late):
                contrib[:, late] = 0.0
            self._U[:, fi] = E[:, None] * self._U[:, fi] + contrib
            drop += 1
        if drop:
            del times[:drop]
            self._lengths = self._lengths[drop:]
            self._FL.drop_first(drop)
            self._FR.drop_first(drop)
            self._p += drop
            self._WU = None

    def _absorb_factors(self, hj: float):
        hit = self._acache.get(hj)
        if hit is None:
            A0, A1 = phi_moments(self._kernel.lam, hj)
            hit = (A0, A1, np.exp(-self._kernel.lam * hj))
            if len(self._acache) > 256:
                self._acache.clear()
            self._acache[hj] = hit
        return hit

    # ------------------------------------------------------------------- stepping ---
    def step(self, h: float, events: Callable | None = None, direction=0) -> StepReport:
        """Advance by ``h``, or to the earliest root of ``events(t, y)`` inside the step.

        ``events`` returns a 1-D array (any length, fixed during the step); ``direction``
        (scalar or per event) keeps only upward (> 0) or downward (< 0) crossings. A root is
        located with Brent's method on re-taken steps and the step ends just past it (the
        event function has changed sign, or is zero, at the new time). Events whose value is
        exactly zero at the start of the step do not fire.
        """
        h = float(h)
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"h must be a positive finite number, got {h!r}")
        if self.status < 0:
            return StepReport(self.t, 0.0, status=self.status, message=self.message)
        if self.history == "soe" and self._kernel is None:
            self._init_soe(h)
        self._ensure_f()
        with np.errstate(over="ignore", invalid="ignore"):
            T, yC, fC = self._attempt(h)
        if not (np.all(np.isfinite(yC)) and np.all(np.isfinite(fC))):
            self.status = -1
            self.message = f"the solution became non-finite in the step from t = {self.t:.10g} to {T:.10g}; state before it kept"
            return StepReport(self.t, 0.0, status=-1, message=self.message)
        fired = np.empty(0, dtype=int)
        if events is not None:
            g0 = np.atleast_1d(np.asarray(events(self.t, self.y), dtype=float))
            g1 = np.atleast_1d(np.asarray(events(T, yC), dtype=float))
            if g0.shape != g1.shape:
                raise ValueError("events(t, y) must return an array of one fixed length during a step")
            d = np.broadcast_to(np.sign(np.asarray(direction, dtype=float)), g0.shape)
            cand = self._crossed(g0, g1, d)
            if cand.size:
                T, yC, fC, fired = self._locate(h, events, g0, g1, d, cand, T, yC, fC)
        t_old = self.t
        self._commit(T, yC, fC)
        return StepReport(T, T - t_old, fired=fired)

    @staticmethod
    def _crossed(g0, g1, d) -> np.ndarray:
        up = (g0 < 0) & (g1 >= 0)
        down = (g0 > 0) & (g1 <= 0)
        ok = (up & (d >= 0)) | (down & (d <= 0))
        return np.flatnonzero(ok)

    def _locate(self, h, events, g0, g1, d, cand, T, yC, fC):
        """Earliest root among the candidates; the step ends just past it."""
        cache = {h: (T, yC, fC)}

        def state(s):
            if s not in cache:
                cache[s] = self._attempt(s)
            return cache[s]

        def g_at(s, i):
            Ts, ys, _ = state(s)
            return float(np.atleast_1d(events(Ts, ys))[i])

        s_hi = h  # the earliest known point where some candidate has crossed
        # order the candidates by the linear-interpolation estimate, earliest first
        est = g0[cand] / (g0[cand] - g1[cand]) * h
        for i in cand[np.argsort(est)]:
            gi_hi = g_at(s_hi, i) if s_hi < h else g1[i]
            crossed = (g0[i] < 0 and gi_hi >= 0) or (g0[i] > 0 and gi_hi <= 0)
            if not crossed:
                continue  # its root lies after s_hi
            if gi_hi == 0.0:
                s_root = s_hi
            else:
                tol = 4 * np.finfo(float).eps * max(h, abs(self.t))
                s_root = brentq(lambda s: g_at(s, i) if s > 0 else g0[i], 0.0, s_hi, xtol=tol,
                                rtol=4 * np.finfo(float).eps, maxiter=200)
                # end just past the root: move right until the sign has changed
                step_right = tol
                while s_root < s_hi:
                    v = g_at(s_root, i)
                    if (g0[i] < 0 and v >= 0) or (g0[i] > 0 and v <= 0):
                        break
                    s_root = min(s_hi, s_root + step_right)
                    step_right *= 2
            s_hi = s_root
        Ts, ys, fs = state(s_hi) if s_hi < h else (T, yC, fC)
        g_end = np.atleast_1d(np.asarray(events(Ts, ys), dtype=float))
        fired = cand[self._crossed(g0[cand], g_end[cand], d[cand]).astype(int)]
        return Ts, ys, fs, fired
