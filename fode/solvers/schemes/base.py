"""The uniform-grid machinery shared by the product-integration schemes, and the scheme protocol.

Every scheme of fode discretises the Volterra form ``y(t) = T(t) + I^a f(t)`` (see
:mod:`..weights`) and offers the same three operations, on a uniform grid
(:class:`UniformScheme`, driven by :mod:`..drive`) as on the stepper's non-uniform one
(:class:`fode.CaputoStepper`):

* **attempt** a step to ``T`` (``UniformScheme.step``; ``CaputoStepper.attempt``): the trial
  value ``y(T)``, ``f(T, y)`` and, where it is controlled, an error estimate;
* **accept** it (``UniformScheme.commit``; ``CaputoStepper.accept``): push ``f`` into the history;
* **re-take** it shorter (``UniformScheme.retake``; the stepper's attempts from the same state):
  the value at ``t_old + s`` with the weights of that exact step, which is how events are
  located (:mod:`..events`).

The formula of each scheme (predictor, corrector, implicit stage) lives once, in its own module
(:mod:`.pi_rect`, :mod:`.pece`, :mod:`.pi_trap`, :mod:`.flmm`), and is called by both faces.

History sums use :class:`..history.fft.OnlineConvolution` (``O(N log^2 N)``); a scheme runs its
steps in :meth:`UniformScheme.advance` (PECE on one component has a Python-float fast path).
Each scheme also re-takes its last step with a shortened length (``retake``), with the weights
of that exact non-uniform step; the history far from the re-taken step enters through an
interpolant in the step length (:meth:`UniformScheme._retake_sums`), so one root-finder
evaluation costs ``O(1)`` in the length of the history.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np
from scipy.special import gamma

from ..history.fft import OnlineConvolution
from ..newton import NewtonStats
from ..problem import CaputoProblem
from ..weights import pi_weights_at, rectangle_weights, trapezoid_first_correction, trapezoid_weights

__all__ = ["Scheme", "UniformScheme", "GROWTH_FACTOR", "GROWTH_STEPS"]


def _per_component(func: Callable[[float, int], np.ndarray], alpha: np.ndarray, n_total: int) -> np.ndarray:
    """Stack ``func(a, n_total)`` into columns, computing once per distinct order."""
    out = np.empty((n_total, alpha.size))
    for a in np.unique(alpha):
        out[:, alpha == a] = func(float(a), n_total)[:, None]
    return out


_DONE = "The solver successfully reached the end of the integration interval."


def _nonfinite_message(t: float, n: int) -> str:
    return (
        f"the solution became non-finite at t = {t:.10g} (diverging or finite-time blow-up); "
        f"the {n - 1} steps before it are kept"
    )


#: growth test of the explicit schemes (see :meth:`UniformScheme.advance`): a step is flagged
#: when |y| grows by more than GROWTH_FACTOR and the step's own amplification of a
#: perturbation, in a direction along which ``fun`` contracts, exceeds GROWTH_FACTOR; the run
#: stops after GROWTH_STEPS flagged steps in a row
GROWTH_FACTOR = 2.0
GROWTH_STEPS = 3


def _unstable_message(name: str, t: float, growth: float, A: float, h_max: float, last: int) -> str:
    return (
        f"explicit {name} is unstable with this step: |y| grew by a factor {growth:.3g} over the last "
        f"{GROWTH_STEPS} steps up to t = {t:.10g}, which fun does not explain (the step amplifies "
        f"perturbations by about {A:.3g} > {GROWTH_FACTOR:g}, beyond the method's stability limit); "
        f"use a step below about {h_max:.3g} or the implicit method 'pi-trap'; the {last} steps "
        f"before the growth are kept"
    )


class Scheme(Protocol):
    """The protocol of a uniform-grid scheme, as :mod:`..drive` and :mod:`..events` use it
    (:class:`UniformScheme` implements it; the stepper's ``attempt``/``accept`` are the same
    three operations on its non-uniform grid)."""

    name: str
    explicit: bool

    def start(self, f0: np.ndarray) -> None:
        """Push ``f(t0, y0)``: the history before the first step."""

    def step(self, n: int, t: float, y_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Attempt step ``n`` to ``t``: ``(y, f, ok)``, nothing committed."""
        ...

    def commit(self, n: int, f: np.ndarray) -> None:
        """Accept step ``n``: push its ``f`` into the history."""

    def retake(self, n: int, T: float, y_prev: np.ndarray) -> np.ndarray:
        """Re-take step ``n`` shorter, from ``t_(n-1)`` to ``T``: ``y(T)`` by the exact weights."""
        ...


class UniformScheme:
    r"""Common machinery of the uniform-grid schemes: grid, kernels, history, step and re-take.

    On the grid :math:`t_n = t_0 + n h` each scheme discretises the Volterra form
    :math:`y(t) = T(t) + I^\alpha f(t)`, :math:`T` the initial-condition polynomial, with the
    convolution weights of :mod:`.weights` times :math:`h^\alpha`; the history sums
    :math:`\sum_j K_{n-j} f_j` come from one :class:`.history.fft.OnlineConvolution` holding the
    kernels ``kernels_needed`` (with :math:`T(t_n)` folded into every row).

    Parameters
    ----------
    prob : CaputoProblem
        The validated problem (:func:`.problem.validate_problem`).
    h : float
        Step, > 0.
    n_steps : int
        Number of steps ``N`` (the grid has ``N + 1`` nodes).
    block : int, optional
        Block size of the online convolution (a power of two), default 64.
    **options
        Kept in ``self.options`` (scheme-specific options are keyword arguments of the
        subclasses).
    """

    name = ""
    kernels_needed: tuple[str, ...] = ()
    #: the product-integration sums a re-taken step needs
    retake_kinds: tuple[str, ...] = ("rect", "trap")

    def __init__(self, prob: CaputoProblem, h: float, n_steps: int, *, block: int = 64, **options):
        self.prob = prob
        self.h = h
        self.N = n_steps
        self.alpha = prob.alpha
        self.stats = NewtonStats()
        self.options = options
        self.hpow = h**prob.alpha
        rows = np.empty((n_steps + 1, len(self.kernels_needed), prob.alpha.size))  # the history's layout
        for i, name in enumerate(self.kernels_needed):  # filled in place: no stacked copy
            rows[:, i] = self._kernel(name)
        self.conv = OnlineConvolution(rows.transpose(1, 0, 2), block=block)
        self.y00 = prob.y0[0].copy()
        self.slope = prob.slope
        self.c0 = self.hpow * _per_component(trapezoid_weights, self.alpha, 1)[0]

    # -- kernels -----------------------------------------------------------------------
    def _kernel(self, name: str) -> np.ndarray:
        N1 = self.N + 1
        if name == "rect":  # K_m = h^a b_{m-1}, K_0 unused
            K = np.zeros((N1, self.alpha.size))
            K[1:] = _per_component(rectangle_weights, self.alpha, self.N)
        elif name == "trap":
            K = _per_component(trapezoid_weights, self.alpha, N1)
        else:  # pragma: no cover - programming error
            raise KeyError(name)
        K *= self.hpow
        return K

    def taylor(self, t: float) -> np.ndarray:
        """The initial-condition polynomial :math:`T(t) = y(t_0) + (t - t_0) y'(t_0)` (the slope
        term only for orders above 1)."""
        if self.slope is None:
            return self.y00
        return self.y00 + (t - self.prob.t0) * self.slope

    # -- stepping ----------------------------------------------------------------------
    def start(self, f0: np.ndarray) -> None:
        """Push ``f(t0, y0)``; fold the initial-condition polynomial into every history row,
        and give the trapezoid kernel its first-node correction."""
        self.conv.push(0, f0)
        self._fold_taylor()
        if "trap" in self.kernels_needed:
            k = self.kernels_needed.index("trap")
            corr = _per_component(trapezoid_first_correction, self.alpha, self.N + 1)
            corr *= self.hpow * f0
            self.conv.H[k] += corr

    def _fold_taylor(self) -> None:
        """``H[k, n] += T(t_n)`` so that a step reads ``T(t_n) + history`` in one value."""
        H = self.conv.H
        H += self.y00
        if self.slope is not None:
            H += (self.h * np.arange(self.N + 1))[:, None] * self.slope

    def step(self, n: int, t: float, y_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Compute ``y_n``, ``f_n`` (not pushed). Returns ``(y, f, ok)``."""
        raise NotImplementedError

    def commit(self, n: int, f: np.ndarray) -> None:
        """Accept step ``n``: push its ``f`` value into the history."""
        self.conv.push(n, f)

    def sync(self) -> None:
        """Make the history complete for every step taken (a fast path may defer folds)."""

    def advance(
        self,
        k: int,
        stop: int,
        Y: np.ndarray,
        times: np.ndarray,
        monitor: Callable[[int], bool] | None = None,
    ) -> tuple[int, int, str]:
        """Take steps ``k .. stop-1`` into ``Y`` (rows ``< k`` hold the values so far).

        After each accepted step ``monitor(n, t_n)`` (if given) may return ``True`` to stop. Returns
        ``(last, status, message)``: the last row computed, and ``status`` 0 (done), 1 (stopped
        by ``monitor`` after row ``last``) or -1 (failed: ``last`` is the last good row).

        **Growth test** (explicit schemes, ``explicit = True``): a run past the method's
        stability limit grows geometrically long before it overflows, so it is stopped with
        status -1 when ``GROWTH_STEPS`` (3) steps in a row are each flagged by all of

        1. ``|y_n| > 2 |y_{n-1}|`` (Euclidean norm): the solution doubles in one step;
        2. ``fun`` does not explain the doubling: with ``df, dy`` the differences between two
           evaluations of the step (:meth:`_step_amplification`) and ``mu = <df, dy> / |dy|^2``
           the rate of ``fun`` along the change, one explicit step grows ``|y|`` by at most
           ``1 + b_0 mu`` along it (``b_0 = h^a / Gamma(a+1)``, the weight of the last
           interval), and ``b_0 mu < 1``;
        3. the step amplifies perturbations by more than 2: with the secant norm
           ``L = |df| / |dy|``, ``A = b_0 L`` for ``pi-rect`` and ``A = b_0 L (c_0 L)^m`` for
           ``pece`` with ``m`` corrections (``c_0 = h^a / Gamma(a+2)``), the leading term of
           the amplification of ``D^a y = J y`` for large ``h^a |J|``. For ``a = 1`` and real
           ``J < 0``, ``A = 2`` is exactly the stability limit of explicit Euler (``h J = -2``)
           and of Heun's method (``m = 1``); for ``a < 1`` the limit lies below it, so every
           flagged step is an unstable one.

        Genuinely growing solutions that the grid resolves fail (1) or (3) (``D^a y = y``), and
        a finite-time blow-up fails (2) (``mu = 2 y`` for ``y' = y^2``: its non-finite stop and
        message are unchanged). The rows before the flagged steps are kept.
        """
        t0, h, N, t_end = float(times[0]), self.h, len(times) - 1, float(times[-1])
        explicit = self.explicit
        s_prev = float(Y[k - 1] @ Y[k - 1]) if explicit else 0.0
        flagged = 0
        for n in range(k, stop):
            t = t0 + h * n if n != N else t_end  # = times[n] (no list of the grid: memory)
            y, f, ok = self.step(n, t, Y[n - 1])
            if not ok:
                return (
                    n - 1,
                    -1,
                    f"Newton iteration did not converge at t = {t:.10g}; steps before it are kept",
                )
            # one reduction: a NaN or infinity anywhere in y makes the sum non-finite (a
            # non-finite f_n shows in y_{n+1}, whose step then stops)
            s = float(y @ y) if explicit else y.sum()
            if not math.isfinite(s) and not np.all(np.isfinite(y)):  # (huge finite values can overflow)
                return n - 1, -1, _nonfinite_message(t, n)
            if explicit:
                if s > 4.0 * s_prev:  # |y_n| > 2 |y_{n-1}|: test (1); (2) and (3) only then
                    b0mu, A = self._step_amplification(n, y, f, Y[n - 1])
                    flagged = flagged + 1 if (b0mu < 1.0 and A > GROWTH_FACTOR) else 0
                    if flagged == GROWTH_STEPS:
                        return self._unstable_stop(n, t, y, Y, A)
                else:
                    flagged = 0
                s_prev = s
            Y[n] = y
            self.commit(n, f)
            if monitor is not None and monitor(n, t):
                return n, 1, ""
        return stop - 1, 0, _DONE

    #: explicit schemes run the growth test of :meth:`advance`
    explicit = False
    #: ``(mu, L)`` of the first step (:meth:`_secant`), where the scheme records it (``pece``)
    first_secant: tuple[float, float] | None = None

    def _step_amplification(
        self, n: int, y: np.ndarray, f: np.ndarray, y_prev: np.ndarray
    ) -> tuple[float, float]:
        """``(b_0 mu, A)`` of step ``n`` for the growth test of :meth:`advance` (explicit schemes)."""
        raise NotImplementedError

    def _b0(self) -> float:
        """The largest weight ``h^a / Gamma(a + 1)`` of a last interval (over the orders)."""
        return float(np.max(self.hpow / gamma(self.alpha + 1.0)))

    @staticmethod
    def _secant(dy: np.ndarray, df: np.ndarray) -> tuple[float, float]:
        """``(mu, L)``: the rate ``<df, dy> / |dy|^2`` of ``fun`` along ``dy`` and the secant norm
        ``|df| / |dy|`` (0 and 0 where ``dy = 0``)."""
        d2 = float(dy @ dy)
        if not d2 > 0.0:
            return 0.0, 0.0
        return float(df @ dy) / d2, math.sqrt(float(df @ df) / d2)

    def _unstable_stop(
        self, n: int, t: float, y: np.ndarray, Y: np.ndarray, A: float
    ) -> tuple[int, int, str]:
        """``(last, -1, message)`` of the growth test: the rows before the flagged steps are kept.
        The suggested step is the one at which ``A`` falls to 1 (``A`` grows like ``h^(a (m+1))``)."""
        last = n - GROWTH_STEPS
        base = float(np.linalg.norm(Y[last]))
        growth = float(np.linalg.norm(y)) / base if base > 0 else math.inf
        a = float(np.max(self.alpha))
        h_max = self.h * A ** (-1.0 / (a * self.amplification_power))
        return last, -1, _unstable_message(self.name, t, growth, A, h_max, last)

    #: ``A`` of the growth test is proportional to ``(h^a)^amplification_power``
    amplification_power = 1

    # -- re-taking the last step with another length -------------------------------------
    #: intervals next to a re-taken step whose weights are recomputed exactly at each ``T``
    NEAR = 64
    #: grid nodes ``t_{n-FAR_POINTS+1} .. t_n`` at which the far part is sampled
    FAR_POINTS = 10

    def _nonuniform_weights(self, n: int, T: float, first: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Weights at ``T`` for nodes ``t_first .. t_{n-1}`` (``t_first`` taken as a first node:
        only the intervals after it count). rect: ``(n - first, ncomp)``, trap: ``(n - first + 1, ncomp)``."""
        nodes = self.prob.t0 + self.h * np.arange(first, n)
        T = max(T, nodes[-1])  # rounding must not make the last interval negative
        rect = np.empty((n - first, self.alpha.size))
        trap = np.empty((n - first + 1, self.alpha.size))
        for a in np.unique(self.alpha):
            r, tr = pi_weights_at(nodes, T, float(a))
            rect[:, self.alpha == a] = r[:, None]
            trap[:, self.alpha == a] = tr[:, None]
        return rect, trap

    def _retake_sums(self, n: int, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """History sums of a last step from ``t_{n-1}`` to ``T``: ``(S_rect, S_trap, w_T)`` with
        ``S_rect = sum_{j<n} rect_j(T) f_j``, ``S_trap = sum_{j<n} trap_j(T) f_j`` and ``w_T`` the
        trapezoid weight of ``f(T)`` (product-integration weights of the non-uniform grid
        ``t_0 .. t_{n-1}, T``). Only the sums named in ``retake_kinds`` are meaningful.

        Near/far split. Intervals ``[t_j, t_{j+1}]`` with ``j >= m = n - 1 - W`` (``W = NEAR``)
        and the last one ``[t_{n-1}, T]`` get their exact weights at ``T`` (``O(W)`` work). The
        far part ``G(theta) = 1/Gamma(a) int_{t_0}^{t_m} (T - u)^(a-1) p(u) du`` (``p`` the
        piecewise constant or linear interpolant of ``f``; ``T = t_{n-1} + theta h``) is smooth
        in ``theta``: it is the polynomial of degree ``P + 1`` (``P + 2 = FAR_POINTS``) through
        its values at the grid nodes ``theta = 1, 0, -1, .., -P``, each read from the uniform
        history (:meth:`_far_samples`, once per re-taken step), so a root-finder evaluation
        costs ``O(W + P)`` whatever the length of the history.

        Accuracy: with ``|k^(q)(x)| <= q! x^(a-1-q) / Gamma(a)`` for ``k(x) = x^(a-1)/Gamma(a)``,
        ``0 < a <= 2``, and the far intervals at least ``(W - P) h`` away from every sample,
        ``|G^(q)| <= |f|_inf h^a q! (W - P)^(a-q) / (Gamma(a) (q - a))``; with
        ``|prod_i (theta - theta_i)| <= (P + 1)!/4`` on ``[0, 1]`` the interpolation error is

            |G - p| <= (P + 1)! |f|_inf h^a (W - P)^(a - P - 2) / (4 Gamma(a) (P + 2 - a)),

        for ``W = 64, P = 8``: ``1.4e-13 |f|_inf h^a`` at ``a = 0.5``, ``5e-15`` at ``a = 0.1``
        and ``0`` at ``a = 1`` or ``2`` (``G`` is then linear in ``T``), below the scheme's own
        local error ``O(h^(1+a))`` for every step ``h > 1e-12``. Rounding: the samples are
        differences of history values (absolute error ``~ eps max|y|``), amplified by the
        Lebesgue constant of the ten equispaced nodes on ``[0, 1]`` (below 10).
        """
        W, Q = self.NEAR, self.FAR_POINTS
        m = n - 1 - W
        if m < Q:  # a short history: every weight exactly
            rect, trap = self._nonuniform_weights(n, T)
            Fp = self.F[:n]
            return (np.einsum("jc,jc->c", rect, Fp), np.einsum("jc,jc->c", trap[:-1], Fp), trap[-1])
        theta = min(max((T - (self.prob.t0 + self.h * (n - 1))) / self.h, 0.0), 1.0)
        rect, trap, w_T = self._near_weights(theta)
        Fn = self.F[m:n]
        far = self._far_at(n, theta)
        return far[0] + np.einsum("jc,jc->c", rect, Fn), far[1] + np.einsum("jc,jc->c", trap, Fn), w_T

    def _near_weights(self, theta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact PI weights at ``T = t_{n-1} + theta h`` of the nodes ``t_m .. t_{n-1}``
        (``m = n - 1 - NEAR``, ``t_m`` a first node) and of ``f(T)``: ``(rect, trap, w_T)``,
        nodes in increasing order.

        Node ``t_{n-1-k}`` is ``x_k = k + theta`` steps from ``T``. Interval ``k >= 1`` (from
        ``x_k`` to ``x_{k-1}``, one step long) has ``M0 = h^a D_a / Gamma(a+1)`` and
        ``M1 = h^a (x_k D_a / Gamma(a+1) - a D_{a+1} / Gamma(a+2))`` with
        ``D_p = x_k^p - x_{k-1}^p = -x_k^p expm1(p log1p(-1/x_k))`` for ``k >= 2`` and by direct
        powers for ``k = 1`` (no cancellation in ``D``;
        the difference in ``M1`` loses a factor ``x_k <= NEAR + 1`` at most, i.e. relative
        error ``< 1e-13``); the last interval ``[t_{n-1}, T]`` has ``M0 = h^a theta^a/Gamma(a+1)``
        and ``M1 = h^a theta^a / Gamma(a+2)``. These are the moments of
        :func:`.weights.interval_moments` on this uniform window.
        """
        W = self.NEAR
        nc = self.alpha.size
        rect = np.empty((W + 1, nc))
        trap = np.empty((W + 1, nc))
        w_T = np.empty(nc)
        x = np.arange(W + 1) + theta  # x_k, k = 0..W
        with np.errstate(divide="ignore"):
            lg = np.log1p(-1.0 / x[1:])  # -inf where x_{k-1} = 0
        for a, mask, g1, g2, hpow in self._order_groups():
            xa = x[1:] ** a
            Da = -xa * np.expm1(a * lg)
            Da1 = -(xa * x[1:]) * np.expm1((a + 1.0) * lg)
            # interval 1 ends theta from T: 1 - 1/x_1 would cancel for small theta; direct powers
            # do not (x_1^p is near 1, theta^p below it)
            Da[0] = xa[0] - theta**a
            Da1[0] = xa[0] * x[1] - theta ** (a + 1.0)
            m0 = np.empty(W + 1)
            m1 = np.empty(W + 1)
            ta = theta**a
            m0[0], m1[0] = ta / g1, ta / g2
            m0[1:] = Da / g1
            m1[1:] = x[1:] * Da / g1 - a * Da1 / g2
            tr = m0 - m1
            tr[:-1] += m1[1:]
            rect[:, mask] = (hpow * m0[::-1])[:, None]
            trap[:, mask] = (hpow * tr[::-1])[:, None]
            w_T[mask] = hpow * m1[0]
        return rect, trap, w_T

    def _order_groups(self) -> list:
        """``(a, mask, Gamma(a+1), Gamma(a+2), h^a)`` for each distinct order (cached)."""
        groups = getattr(self, "_groups", None)
        if groups is None:
            groups = [
                (float(a), self.alpha == a, float(gamma(a + 1.0)), float(gamma(a + 2.0)), float(self.h**a))
                for a in np.unique(self.alpha)
            ]
            self._groups = groups
        return groups

    def _far_at(self, n: int, theta: float) -> np.ndarray:
        """The far part ``(rect, trap)`` at ``T = t_{n-1} + theta h`` (barycentric interpolation
        through the samples of :meth:`_far_samples`, cached for the current ``n``)."""
        cache = getattr(self, "_far_cache", None)
        if cache is None or cache[0] != n:
            samples = self._far_samples(n)
            cache = (n, samples.reshape(samples.shape[0], -1))
            self._far_cache = cache
        G = cache[1]  # (Q, 2 * ncomp) at theta_i = 1 - i
        if theta == 1.0 or theta == 0.0:
            return G[int(1.0 - theta)].reshape(2, -1)
        nodes, bw = self._bary
        c = bw / (theta - nodes)
        return ((c @ G) / c.sum()).reshape(2, -1)

    @property
    def _bary(self) -> tuple[np.ndarray, np.ndarray]:
        """Nodes ``theta_i = 1 - i`` and barycentric weights ``(-1)^i binom(Q-1, i)`` (equispaced)."""
        Q = self.FAR_POINTS
        nodes = 1.0 - np.arange(Q)
        return nodes, np.array([(-1.0) ** i * math.comb(Q - 1, i) for i in range(Q)])

    def _far_samples(self, n: int) -> np.ndarray:
        """Far part ``(rect, trap)`` of the uniform sums at ``t_q``, ``q = n, n-1, .., n-Q+1``:
        the sums over the intervals before ``t_m`` (``m = n - 1 - NEAR``). Where the scheme keeps
        that kernel's uniform history it is the complete sum (one row of the history) minus the
        initial-condition polynomial minus the near nodes' uniform weights (``O(NEAR)``);
        otherwise (the FLMMs keep a convolution-quadrature history) the far trapezoid sum is
        taken directly (``O(n)`` multiply-adds, once per re-taken step)."""
        W, Q, h = self.NEAR, self.FAR_POINTS, self.h
        m = n - 1 - W
        nc = self.alpha.size
        qs = n - np.arange(Q)
        out = np.zeros((Q, 2, nc))
        Fn = self.F[m:n]  # nodes m .. n-1
        lag = qs[:, None] - np.arange(m, n)[None, :]  # (Q, W + 1), q - j
        valid = lag >= 1
        lagc = np.where(valid, lag, 0)
        tay = self.y00 + (h * qs)[:, None] * (self.slope if self.slope is not None else 0.0)
        corr = self._first_corrections(W + 2)  # (W + 2, nc): h^a (A_{k,0} - c_k)
        for kind, col in (("rect", 0), ("trap", 1)):
            if kind not in self.retake_kinds:
                continue
            if kind in self.kernels_needed:
                kidx = self.kernels_needed.index(kind)
                K = self.conv.K[kidx]  # (N + 1, nc), K[lag]
                Kw = K[lagc] * valid[:, :, None]  # (Q, W + 1, nc)
                if kind == "trap":  # node m is a first node of the near part: right half-hat only
                    Kw[:, 0] += corr[qs - m]
                hist = np.stack([self.conv.total(int(q))[kidx] for q in qs])
                out[:, col] = hist - tay - np.einsum("qjc,jc->qc", Kw, Fn)
            elif kind == "trap":
                out[:, col] = self._far_trap_direct(qs, m)
        return out

    def _first_corrections(self, length: int) -> np.ndarray:
        """``h^a (A_{k,0} - c_k)`` for lags ``k < length`` (cached)."""
        cache = getattr(self, "_corr_cache", None)
        if cache is None or cache.shape[0] < length:
            cache = self.hpow * _per_component(trapezoid_first_correction, self.alpha, length)
            self._corr_cache = cache
        return cache[:length]

    def _far_trap_direct(self, qs: np.ndarray, m: int) -> np.ndarray:
        """``sum_{j<=m}`` of the uniform trapezoid weights at ``t_q`` over the intervals before
        ``t_m``: ``A_{q,0}`` for node 0, full hats ``c_{q-j}`` inside, the left half-hat
        ``-(A_{q-m,0} - c_{q-m})`` for node m (all times ``h^a``)."""
        cache = getattr(self, "_trap_cache", None)
        if cache is None:
            c = self.hpow * _per_component(trapezoid_weights, self.alpha, self.N + 1)
            cache = (c, self._first_corrections(self.N + 1))
            self._trap_cache = cache
        c, corr = cache
        F = self.F
        out = np.empty((qs.size, self.alpha.size))
        for i, q in enumerate(qs):
            w = c[q - m : q + 1][::-1].copy()  # lags q-j for j = 0..m
            w[0] += corr[q]
            w[m] = -corr[q - m]
            out[i] = np.einsum("jc,jc->c", w, F[: m + 1])
        return out

    def retake(self, n: int, T: float, y_prev: np.ndarray) -> np.ndarray:
        """``y(T)`` by the scheme for a last step from ``t_{n-1}`` to ``T`` (exact weights)."""
        raise NotImplementedError

    @property
    def F(self) -> np.ndarray:
        return self.conv.F
