r"""Starting correction of the adaptive product trapezoid rule (issue 17; option
``starting_correction=True`` of an adaptive :func:`fode.solve` run).

Let ``Q_n[g]`` be the product trapezoid rule for ``I^a g (t_n)`` on the run's mesh. Its defect
for a power is known exactly,

    e_n(gamma) = I^a[s^gamma](t_n) - Q_n[s^gamma],   I^a[s^gamma](t) = Gamma(gamma+1) / Gamma(gamma+1+a) t^(gamma+a)

(``s = t - t0``; zero for ``gamma`` in {0, 1}, where the rule is exact). For any coefficients
``c``, ``y_n = y_0 + Q_n[f] + sum_k c_k e_n(gamma_k)`` has the error
``I^a[r](t_n) - Q_n[r](t_n)`` of the rule applied to ``r = f - sum_k c_k s^gamma_k``: the
scheme integrates ``r`` instead of ``f``, whatever ``c`` is, so ``c`` may change from step to
step with nothing retroactive. On a Caputo problem of order ``a`` with a smooth right-hand side,
``f(t, y(t)) - f_0`` is a sum of ``t^(k + l a)`` (:func:`.starting_weights.exponent_set`) plus
smoother terms; the powers below 1 make ``f''`` singular at ``t0`` and set the steps of the
plain rule everywhere. With ``c`` their coefficients, ``r`` starts like ``t^(1 + a)`` or
``t^(2 a)`` beyond the set, and the steps follow that (Lubich's starting weights, for the
convolution quadratures on a uniform grid, do the same: :mod:`.starting_weights`).

The exponents are those of the FLMMs' starting weights (:func:`.starting_weights.starting_exponents`,
``gamma <= 1``). ``c`` is refitted at every step: least squares (basis ``(s / tau)^gamma``,
``tau`` the newest fitted node) of ``f_j - f_0`` on the nodes with
``t_j - t0 <= REFIT (T - t0)``, at least the first ``K`` (``K`` the number of exponents, with
``gamma = 1``); while the run has fewer than ``K`` nodes the new one takes part (its weight joins
the stage's ``M1``). ``Q_n[s^gamma]`` comes from a second engine that takes the same steps on
``f = s^gamma`` (its own exact window and SOE moments). The error estimate is the engine's,
applied to ``r`` (``f`` less the fitted powers at the step's three nodes), so the controller sees
the corrected scheme's error; on the first K steps, whose fit passes through ``f`` at those nodes
(``r`` zero there), it is the estimate of ``f`` itself. Measured in ``benchmarks/bench_starting_correction.py`` (the
prototype of this rule) and ``tests/test_starting_correction.py``.

The refit has a price: the error that a later ``c`` leaves on the early steps (``c`` less the
earlier one, times ``t^gamma``, interpolated on steps that were sized for the earlier ``c``) is
not re-estimated, since those steps are taken. Where ``f(t, y(t)) - f_0`` has no such powers
(true ``c`` zero, e.g. ``dff-a0.5``) a fit whose nodes keep growing with ``T`` takes more and more
of ``f``'s smooth part into ``c``, and the error at tight tolerances rose well above the plain
run's (the README's starting-correction figures). The fit therefore stops growing at ``FIT_NODES K`` nodes (:func:`fit_count`); from there
on ``c`` stays as it is (``tests/test_starting_correction.py``).

Folding: once a step has fitted those last nodes (``t - t0 >= s_last / REFIT``), every later
step takes the same ``c``, and with ``p = sum_k c_k s^gamma_k`` over the corrected powers,
``Q_n[f] - sum_k c_k Q_n[s^gamma_k] = Q_n[f - p]``. The run then carries ``r = f - p`` itself:
its exponential moments become ``U - sum_k c_k U_k``, its stored ``f`` values ``f_j - p(s_j)``,
each step's ``f(T, y)`` enters as ``f - p(T)``, and ``y = y_0 + Q_n[r] + I^a p (T)`` with
``I^a p`` in closed form (:meth:`ScalarCorrection.fold`). From there a step costs a plain one
(no moments, values or fit of the powers) and the estimate is the plain one on ``r``. In exact
arithmetic nothing changes; in floats the results move at rounding level.

Which runs: ``pece`` and ``pi-trap`` with one fractional order in (0, 1) for every component
(the exponents are built from it; a forcing with its own powers ``t^b``, ``b`` outside the set,
is not corrected for them). A one-component ``pece`` run takes the float path
(:class:`ScalarCorrection`: ``Q_n[s^gamma]`` from the run's own weights and SOE factors, no
second engine); ``pi-trap`` and systems take the engine's array path with the power engine
(:class:`StartingCorrection`). The one-component compiled loop of the ``fast`` extra
(:mod:`.kernels.adaptive_scalar`) carries the float path's rule from the first step on (its
trials, the first K steps' square fit, windows of several intervals), bit for bit; the small-system loop (:mod:`.kernels.adaptive_small`)
does not. ``starting_correction="auto"`` turns it on wherever it applies, and on a one-component
``pece`` run stops it for good where the first fits show no power below 1 in ``f`` (the lowest
power's coefficient moves with the fitted span, :data:`STOP_REL`; from the next commit on the
run is the plain rule); the default is off (:data:`.adaptive.STARTING_CORRECTION`; the README
gives the catalogue's evidence).
"""

from __future__ import annotations

import bisect
import functools
import math
from bisect import bisect_right
from typing import Any

import numpy as np

from .starting_weights import starting_exponents

__all__ = [
    "FIT_NODES",
    "REFIT",
    "STOP_REL",
    "ScalarCorrection",
    "StartingCorrection",
    "correction_exponents",
    "solve_normal",
]

#: the fit's nodes: ``t_j - t0 <= REFIT (T - t0)`` (at least the first K) ...
REFIT = 0.2
#: ... and at most the first ``FIT_NODES K``: from there on ``c`` stays as it is. A fit whose
#: nodes kept growing with ``T`` would keep changing ``c``, and with it ``r`` on the early steps,
#: which were sized for the earlier ``c`` and are not estimated again (module docstring)
FIT_NODES = 16
#: ``starting_correction="auto"`` on a one-component ``pece`` run (:class:`ScalarCorrection`):
#: the correction stops for good where a fit of ``K < m <= 2 K`` nodes moves the lowest power's
#: coefficient away from the first fit's (``m = K``) by more than this fraction of it. A power
#: ``s^a`` that ``f(t, y(t)) - f_0`` has keeps its coefficient as the fit's nodes grow; where
#: ``f`` has none (``forced-poly-a0.4``, ``dff-a0.5``) the fitted one is the smooth part's,
#: which grows with the fitted span
STOP_REL = 0.25


def correction_exponents(a: float) -> np.ndarray:
    """The fitted exponents ``gamma > 0`` for order ``a`` (``gamma <= 1``, 1 included).

    Examples
    --------
    >>> from fode.solvers.starting_correction import correction_exponents
    >>> correction_exponents(0.3).tolist(), correction_exponents(0.5).tolist()
    ([0.3, 0.6, 0.9, 1.0], [0.5, 1.0])
    """
    return np.array(_exponents(float(a)))


@functools.lru_cache(maxsize=64)
def _exponents(a: float) -> tuple[float, ...]:
    """:func:`correction_exponents` per order, kept (the set's search is a run's fixed cost)."""
    return tuple(float(x) for x in starting_exponents([a]) if x > 0.0)


def _defects(a: float) -> tuple[np.ndarray, list[int], list[float]]:
    """``(gamma, keep, exact)``: the fitted exponents (:func:`correction_exponents`), the places
    of those whose defect is not zero (``gamma != 1``) and their constants
    ``Gamma(gamma + 1) / Gamma(gamma + 1 + a)`` of ``I^a[s^gamma] = exact s^(gamma + a)``."""
    fit = correction_exponents(a)
    keep = [k for k, g in enumerate(fit.tolist()) if g != 1.0]
    exact = [math.gamma(g + 1.0) / math.gamma(g + 1.0 + a) for g in fit[keep].tolist()]
    return fit, keep, exact


class _PowerSystem:
    """``D^a p_k = (t - t0)^gamma_k``, ``p_k(t0) = 0``: the reduced-system interface that
    :class:`.adaptive._Engine` reads, for the power engine."""

    def __init__(self, a: float, gammas: np.ndarray, t0: float):
        self.gammas = gammas
        self.t0 = t0
        self.n = self.m = gammas.size
        self.alpha = np.full(self.m, a)
        self.high = np.empty(0, dtype=np.intp)
        self.trap_half = self.trap_v = self.high  # (no orders in (1, 2]: no halves)
        self.z0 = np.zeros(self.m)
        self.user_jac = None
        self.jac = None
        self.user_fun = self.fun

    def fun(self, t: float, z: np.ndarray) -> np.ndarray:
        return np.maximum(t - self.t0, 0.0) ** self.gammas

    def lift(self, f: np.ndarray, z: np.ndarray) -> np.ndarray:
        return f


class StartingCorrection:
    """The correction of one engine (``eng``, one fractional order ``a``): :meth:`prepare`
    before a step's stage, :meth:`residual_shift` after it, :meth:`commit` with the engine's."""

    def __init__(self, eng: Any, engine_type: Any, span: float, rtol: float):
        a = float(eng.alpha[0])
        self.a = a
        self.t0 = float(eng.t0)
        self.fit_gammas, keep, exact = _defects(a)
        self.K = self.fit_gammas.size
        # the powers whose defect is not zero: the power engine's components
        self.defect_index = np.array(keep, dtype=np.intp)
        gammas = self.fit_gammas[self.defect_index]
        self.exact = np.array(exact)
        self.powers = engine_type(
            _PowerSystem(a, gammas, self.t0),
            "pece",
            np.zeros(gammas.size),
            corrector_iterations=1,
            span=span,
            soe_tol=eng.soe_tol,  # (the engine's lattice and kernel: the same steps)
            rtol=rtol,
            atol=np.full(gammas.size, np.inf),
        )
        self.powers.set_start(self.t0)
        self._pending: dict[tuple[float, int | None], Any] = {}
        self.F0 = np.array(eng.F[0], dtype=float)
        # running sums over the nodes 1..m of phi phi^T and phi (f - f_0), phi = s^gamma (unscaled)
        self._gram = [np.zeros((self.K, self.K))]
        self._rhs = [np.zeros((self.K, self.F0.size))]

    def _power_step(self, T: float, j: int | None) -> Any:
        key = (T, j)
        step = self._pending.get(key)
        if step is None:
            step = self._pending[key] = self.powers.attempt(T, j)
        return step

    def prepare(self, eng: Any, T: float, j: int | None) -> tuple[np.ndarray, np.ndarray, tuple]:
        """``(dbase, dc1, state)`` of the step to ``T``: the correction ``sum_k c_k e(gamma_k)``
        without the new node's part (added to the stage's known part), the weight of ``f(T) -
        f_0`` in it (added to ``M1``; nonzero only while the new node is fitted) and what
        :meth:`residual_shift` needs."""
        n, t0 = eng.n, self.t0
        s_T = T - t0
        e = np.zeros(self.K)  # the defects e(gamma) at T: exact minus the power engine's step
        q = self._power_step(T, j).y
        e[self.defect_index] = self.exact * s_T ** (self.fit_gammas[self.defect_index] + self.a) - q
        s_nodes = eng.t[1 : n + 1] - t0
        m = fit_count(s_nodes, n, s_T, self.K)
        implicit = m < self.K  # (fewer than K nodes: the new one is fitted too)
        g = self.fit_gammas[: min(self.K, m + 1)] if implicit else self.fit_gammas
        F0 = self.F0
        if not implicit:  # the normal equations of the nodes 1..m, from their running sums
            tau = float(s_nodes[m - 1])
            d = tau**-g
            c = np.linalg.solve(self._gram[m] * d[:, None] * d[None, :], self._rhs[m] * d[:, None])
            return (e * d) @ c, np.zeros_like(F0), (c, g, tau, None, False, n)
        s_fit = np.append(s_nodes[:m], s_T)
        tau = float(s_fit[-1])
        P = np.linalg.pinv((s_fit[:, None] / tau) ** g[None, :])
        G = (e[: g.size] / tau**g) @ P  # the weights of f_j - f_0 on the fitted nodes
        known = eng.F[1 : m + 1] - F0
        dbase = G[:m] @ known - G[-1] * F0
        return dbase, np.zeros_like(F0) + G[-1], (P, g, tau, known, True, n)

    def residual_shift(
        self, eng: Any, state: tuple, T: float, f: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(fit(T) - fit(t_n), fit(t_n) - fit(t_(n-1)))``, ``fit = sum_k c_k (s/tau)^gamma_k``
        with this step's ``c``: subtracted from ``f(T) - f_n`` and the previous slope, they make
        the estimate the one of ``r``."""
        P, g, tau, known, implicit, n = state
        c = P @ np.vstack([known, f - self.F0]) if implicit else P  # (explicit: P is c)
        s = np.array([eng.t[n - 1] if n > 0 else eng.t[0], eng.t[n], T]) - self.t0
        vals = ((s / tau)[:, None] ** g[None, :]) @ c
        return vals[2] - vals[1], vals[1] - vals[0]

    def shifted(
        self, eng: Any, state: tuple, T: float, f: np.ndarray, f_used: np.ndarray, prev: Any
    ) -> tuple:
        """``(f, f_used, prev)`` of the estimate shifted to ``r`` (:meth:`residual_shift`); the
        first step's (``prev`` None: the embedded rectangle rule of ``f`` itself) and those of the
        first K steps (the fit passes through ``f`` at the step's nodes: ``r`` zero there)
        unshifted, the estimate of ``f`` itself."""
        if prev is None or state[4]:  # (state[4]: the implicit fit)
            return f, f_used, prev
        d_new, d_prev = self.residual_shift(eng, state, T, f)
        return f - d_new, f_used - d_new, prev._replace(slope=prev.slope - d_prev)

    def commit(self, step: Any) -> None:
        self.powers.commit(self._power_step(step.T, step.j))
        self._pending.clear()
        phi = (step.T - self.t0) ** self.fit_gammas
        self._gram.append(self._gram[-1] + np.outer(phi, phi))
        self._rhs.append(self._rhs[-1] + np.outer(phi, np.asarray(step.f) - self.F0))


def fit_count(s_nodes: list[float], n: int, s_T: float, K: int) -> int:
    """How many of the nodes 1..n (``s_j = t_j - t0`` in ``s_nodes``, increasing) the fit of a
    step to ``s_T`` takes: those with ``s_j <= REFIT s_T``, at least ``min(K, n)``, at most
    ``FIT_NODES K``."""
    m = bisect.bisect_right(s_nodes, REFIT * s_T, 0, min(n, FIT_NODES * K))
    return max(min(K, n), m)


def stop_test(m: int, c0: float, K: int, state: Any, par: Any) -> None:
    """The stop test of ``starting_correction="auto"`` (:data:`STOP_REL`) on a fit of ``m <= 2 K``
    nodes whose lowest power's coefficient is ``c0``: the first fit's (``m = K``) is kept in
    ``par[4]``; a later one that moves away from it by more than ``STOP_REL |c0|`` sets
    ``state[6] = 1`` (the correction stops at the next commit). The compiled loop runs this
    source."""
    if m == K:
        par[4] = c0
    elif abs(c0 - par[4]) > STOP_REL * abs(c0) and state[6] == 0:
        state[6] = 1


def solve_normal(W: Any, size: int) -> None:
    """Solve the ``size x size`` system held in ``W[:size][:size]`` with right-hand side
    ``W[:size][size]`` by Gaussian elimination with partial pivoting, in place: the solution is
    left in ``W[i][size]``. ``W`` a list of lists (the float path) or a 2-D array (the compiled
    loop runs this source): the same float operations in the same order either way."""
    for col in range(size):
        piv = col
        big = abs(W[col][col])
        for r in range(col + 1, size):
            v = abs(W[r][col])
            if v > big:
                big, piv = v, r
        rc = W[col]
        if piv != col:
            rp = W[piv]
            for c in range(col, size + 1):
                rc[c], rp[c] = rp[c], rc[c]
        inv = 1.0 / rc[col]
        for r in range(col + 1, size):
            rr = W[r]
            fac = rr[col] * inv
            if fac != 0.0:
                for c in range(col + 1, size + 1):
                    rr[c] -= fac * rc[c]
    for r in range(size - 1, -1, -1):
        rr = W[r]
        acc = rr[size]
        for c in range(r + 1, size):
            acc -= rr[c] * W[c][size]
        rr[size] = acc / rr[r]


def _elimination(w: list[list[str]]) -> list[str]:
    """The source lines of :func:`solve_normal` on the ``size x (size + 1)`` system held in the
    local floats named ``w`` (``w[i][size]`` the right-hand side, left with the solution): the
    same float operations in the same order (partial pivoting on the first row of the largest
    ``|W_r,col|``, the swap of the entries ``col .. size``, the zero factors skipped, the back
    substitution), written out without loops or lists."""
    size = len(w)
    src = []
    for col in range(size - 1):  # (the last column's pivot only divides, in the back substitution)
        rows = range(col + 1, size)
        src += [f"    piv = {col}", f"    big = abs({w[col][col]})"]
        for r in rows:
            src += [f"    a = abs({w[r][col]})", "    if a > big:", f"        big, piv = a, {r}"]
        for r in rows:
            here = ", ".join(w[col][c] for c in range(col, size + 1))
            there = ", ".join(w[r][c] for c in range(col, size + 1))
            src += [f"    if piv == {r}:", f"        {here}, {there} = {there}, {here}"]
        src.append(f"    inv = 1.0 / {w[col][col]}")
        for r in rows:
            src += [f"    fac = {w[r][col]} * inv", "    if fac != 0.0:"]
            src += [f"        {w[r][c]} -= fac * {w[col][c]}" for c in range(col + 1, size + 1)]
    for r in range(size - 1, -1, -1):
        src.append(f"    acc = {w[r][size]}")
        src += [f"    acc -= {w[r][c]} * {w[c][size]}" for c in range(r + 1, size)]
        src.append(f"    {w[r][size]} = acc / {w[r][r]}")
    return src


def _compiled(src: list[str], name: str) -> Any:
    """The function ``fit`` defined by the source lines ``src``."""
    space: dict = {}
    exec(compile("\n".join(src), f"<{name}>", "exec"), space)
    return space["fit"]


def _square_fit(m: int, g: list) -> Any:
    """``fit(s, tau, e, F, f0) -> (dbase, G_m, (V, g, tau, known))`` of
    :meth:`ScalarCorrection.implicit` for ``m`` fitted nodes before the new one (``size = m + 1``
    unknowns, exponents ``g``): ``x_j = s_j / tau`` (``x_m = 1``), ``V_ji = x_j^g_i``, the system
    ``W_ij = V_ji``, ``W_i,size = e_i / tau^g_i`` solved as by :func:`solve_normal`
    (:func:`_elimination`); ``known_j = F_j - f0``, ``dbase = sum_j G_j known_j - G_m f0``."""
    size = m + 1
    w = [[f"w{i}_{j}" for j in range(size + 1)] for i in range(size)]
    v = [[f"v{j}_{i}" for i in range(size)] for j in range(size)]
    src = ["def fit(s, tau, e, F, f0):"]
    for j in range(m):
        src.append(f"    x{j} = s[{j}] / tau")
        src += [f"    {v[j][i]} = x{j} ** {g[i]!r}" for i in range(size)]
    for i in range(size):  # (W = V^T; the new node's column ones: 1.0 ** g = 1.0)
        src += [f"    {w[i][j]} = {v[j][i]}" for j in range(m)]
        src.append(f"    {w[i][m]} = 1.0")
        src.append(f"    {w[i][size]} = e[{i}] / tau ** {g[i]!r}")
    src += _elimination(w)
    src += [f"    k{j} = F[{j}] - f0" for j in range(m)]
    src.append("    dbase = 0.0")
    src += [f"    dbase += {w[j][size]} * k{j}" for j in range(m)]
    ones = "[" + ", ".join(["1.0"] * size) + "]"
    V = "[" + "".join("[" + ", ".join(v[j]) + "], " for j in range(m)) + ones + "]"
    known = "[" + ", ".join(f"k{j}" for j in range(m)) + "]"
    src.append(f"    return dbase - {w[m][size]} * f0, {w[m][size]}, ({V}, {g[:size]!r}, tau, {known})")
    return _compiled(src, f"square fit {m}")


@functools.lru_cache(maxsize=64)
def _scalar_constants(a: float) -> tuple:
    """What :class:`ScalarCorrection` reads of order ``a``, made once per order (its set-up is a
    run's fixed cost) and read only: the fitted exponents (array and list), the corrected ones'
    places (array and list), their constants and exponents (:func:`_defects`), the defects'
    terms ``(place, constant, gamma + a)``, each fitted power's column of ``S`` (-1 at
    ``gamma = 1``), the first K steps' square fits (:func:`_square_fit`, by ``m``) and the
    compiled loop's templates (:meth:`ScalarCorrection.loop_arrays`)."""
    fit, keep, exact = _defects(a)
    fit.flags.writeable = False
    K = fit.size
    exps_list = fit.tolist()
    index = np.array(keep, dtype=np.intp)
    index.flags.writeable = False
    dexps = [float(fit[k]) for k in keep]
    # per corrected power: its place among the fitted ones, its constant and the exponent of
    # I^a[s^gamma] (the defects' terms, _Engine._scalar_correction)
    rows = [(k, c, g + a) for k, c, g in zip(keep, exact, dexps, strict=True)]
    # (the corrected exponents are a, 2a, ...: folded_terms takes one pow, s^a)
    assert all(abs(g - (i + 1) * a) <= 1e-12 for i, g in enumerate(dexps)), dexps
    # per fitted power: its column of S (-1: gamma = 1, the node's s itself)
    columns = [keep.index(k) if k in keep else -1 for k in range(K)]
    fits = [_square_fit(m, exps_list) for m in range(K)]
    # the compiled loop's float table's rows of the order (ScalarCorrection.loop_arrays) and the
    # corrected powers' places as its ints (templates: each run takes copies)
    nd = len(keep)
    tab = np.zeros((6, K))
    tab[0] = fit
    tab[2, :nd], tab[3, :nd] = dexps, exact
    tab.flags.writeable = False
    cdi = index.astype(np.int64)
    cdi.flags.writeable = False
    return fit, exps_list, index, keep, exact, dexps, rows, columns, fits, (tab, cdi)


@functools.lru_cache(maxsize=16)
def scaled_normal_solver(size: int) -> Any:
    """``fit(G, b, d) -> cd``: the scaled normal equations ``W_ij = G_(i size + j) d_i d_j``,
    ``W_i,size = b_i d_i`` solved as by :func:`solve_normal` (:func:`_elimination`) and
    ``cd_i = x_i d_i``, written out for ``size`` unknowns (:meth:`ScalarCorrection.coefficients`)."""
    n = size
    w = [[f"w{i}_{j}" for j in range(n + 1)] for i in range(n)]
    src = [
        "def fit(G, b, d):",
        "    " + ", ".join(f"d{i}" for i in range(n)) + (", = d" if n == 1 else " = d"),
    ]
    for i in range(n):
        src += [f"    {w[i][j]} = G[{i * n + j}] * d{i} * d{j}" for j in range(n)]
        src.append(f"    {w[i][n]} = b[{i}] * d{i}")
    src += _elimination(w)
    src.append("    return [" + ", ".join(f"{w[i][n]} * d{i}" for i in range(n)) + "]")
    return _compiled(src, f"scaled normal solver {n}")


@functools.lru_cache(maxsize=16)
def sums_update(size: int) -> Any:
    """``fit(g, r, phi, df) -> (g', r')``: a node's terms added to the fit's running sums,
    ``g'_(i size + j) = g_(i size + j) + phi_i phi_j`` and ``r'_i = r_i + phi_i df``, written out
    for ``size`` powers (:meth:`ScalarCorrection.commit`; the compiled loop's order)."""
    n = size
    p = [f"p{i}" for i in range(n)]
    g = ", ".join(f"g[{i * n + j}] + {p[i]} * {p[j]}" for i in range(n) for j in range(n))
    r = ", ".join(f"r[{i}] + {p[i]} * df" for i in range(n))
    src = ["def fit(g, r, phi, df):", "    " + ", ".join(p) + (", = phi" if n == 1 else " = phi")]
    src.append(f"    return [{g}], [{r}]")
    return _compiled(src, f"sums update {n}")


class ScalarCorrection:
    """The correction of a one-component ``pece`` run on the float path
    (:meth:`.adaptive._Engine._attempt_scalar`; the compiled loop of
    :mod:`.kernels.adaptive_scalar` reads and updates the same arrays): the rule of
    :class:`StartingCorrection`, with ``Q_n[s^gamma]`` taken from the run's own window weights
    and SOE factors (moments of the powers as extra rows ``U``, their node values ``S``), and
    the fit by :func:`solve_normal` on running sums ``gram``, ``rhs`` of the nodes 1..m."""

    def __init__(self, eng: Any, stop: bool = False):
        a = float(eng.alpha[0])
        self.a = a
        self.t0 = float(eng.t0)
        # (the order's constants, made once per order and shared by its runs, read only:
        # _scalar_constants)
        (
            self.exps,
            self.exps_list,
            self.defect_index,
            self.defect_list,
            self.exact,
            self.dexps,
            self.defect_rows,
            self.columns,
            self._fits,
            self._loop_table,
        ) = _scalar_constants(a)
        keep = self.defect_list
        self.K = K = len(self.exps_list)
        self.last = FIT_NODES * K  # (the fit's last node)
        self._phi: tuple[float, list] = (math.nan, [])  # (T, s_T^gamma of the fitted powers)
        nd = len(keep)
        lam = eng.kernel.lam.size if eng.kernel is not None else 0
        self.U = np.zeros((nd, lam))  # the powers' exponential moments (rows, as the run's column)
        self.S = np.zeros((eng.t.size, max(nd, 1)))  # s_j^gamma at the nodes (s_0 = 0)
        self.gram = np.zeros((self.last + 1, K * K))  # sums over nodes 1..m of phi phi^T (rows)
        self.rhs = np.zeros((self.last + 1, K))  # and of phi (f_j - f_0), phi = s_j^gamma
        self.f0 = float(eng.F[0, 0])
        self.s_nodes: list[float] = []  # s_j of the nodes 1..min(n, last) (all a fit reads)
        self._fit: tuple[int, list] | None = None  # (m, coefficients) of the last explicit fit
        self._loop_parts: tuple | None = None  # (the compiled loop's arrays, loop_arrays)
        # (K, corrected, last node, the loop's cached m, folded, stop test on, stop: 1 due, 2 done):
        # shared with the compiled loop
        self.state = np.array([K, nd, self.last, -1, 0, int(stop), 0], dtype=np.int64)
        self.folded = False  # (fold: c fixed, p = sum c_k s^gamma_k folded into the run's f)
        self.fold_c: list = []  # c of the corrected powers, once folded
        self.p_nodes = [0.0, 0.0]  # (folded: p at the last two nodes, for the predictor)
        self._p_at: tuple[float, float] = (math.nan, 0.0)  # (T, p(T)) of the last folded attempt
        # (the loop's t0, f0, p_nodes, the first fit's lowest coefficient for the stop test)
        self.par = np.array([self.t0, self.f0, 0.0, 0.0, math.nan])

    def fold_due(self, n: int, s_T: float) -> bool:
        """Whether the step from node ``n`` to ``s_T`` fitted the last nodes, ``FIT_NODES K``
        (``fit_count`` = ``last``): every later step then takes the same ``c``."""
        last = self.last
        return n >= last and self.s_nodes[last - 1] <= REFIT * s_T

    def fold(self, eng: Any) -> None:
        """From here on ``c`` stays as it is: the run integrates ``r = f - p`` itself, ``p`` the
        corrected powers' ``sum c_k s^gamma_k``, and adds ``I^a p`` in closed form ("Folding" in
        the module docstring). The run's moments become those of ``r`` (``U - sum c_k U_k``),
        its ``f`` values at the nodes ``0 .. n`` those of ``r``; the powers' own moments,
        values and sums are read no more. The compiled loop does the same operations in the
        same order (:func:`.kernels.adaptive_scalar._scalar_steps`)."""
        cd = self.coefficients(self.last)
        c = [cd[k] for k in self.defect_list]
        n = eng.n
        if c:
            U = eng._s_U
            for ci, row in zip(c, self.U, strict=True):
                U -= ci * row
            S = self.S
            p = c[0] * S[: n + 1, 0]
            for i in range(1, len(c)):
                p += c[i] * S[: n + 1, i]
            eng.F[: n + 1, 0] -= p
            eng._s_f = float(eng.F[n, 0])
            eng._s_fprev = float(eng.F[n - 1, 0])
            self.p_nodes = [float(p[n - 1]), float(p[n])]
        self.fold_c = c
        self.folded = True
        if self._loop_parts is not None:  # (the compiled loop's cached fit: this one)
            self._loop_parts[1][1] = cd
        self.state[3] = self.last
        self.state[4] = 1

    def folded_terms(self, s_T: float) -> tuple[float, float]:
        """``(p(T), I^a p (T))`` of a folded run, ``s_T = T - t0``."""
        pT = IpT = 0.0
        sa = s_T**self.a
        pw = sa  # (s_T^(l a), l = 1, 2, ...: the corrected exponents, __init__)
        for ci, exact in zip(self.fold_c, self.exact, strict=True):
            pT += ci * pw
            IpT += ci * (exact * (pw * sa))
            pw *= sa
        self._p_at = (s_T, pT)
        return pT, IpT

    def folded_commit(self, s_T: float) -> None:
        """A folded run's node at ``s_T`` joins: ``p`` there becomes the last node's."""
        s_at, pT = self._p_at
        if s_at != s_T:  # (not the last attempted step)
            pT = self.folded_terms(s_T)[0]
        self.p_nodes = [self.p_nodes[1], pT]

    def ensure(self, cap: int) -> None:
        """Room for ``cap`` nodes' powers (the engine's arrays grew)."""
        old = self.S
        if old.shape[0] < cap:
            self.S = np.zeros((2 * cap, old.shape[1]))
            self.S[: old.shape[0]] = old

    def fit_count(self, n: int, s_T: float) -> int:
        """The fit's nodes 1..m: ``s_j <= REFIT s_T``, at least ``min(K, n)``, at most
        ``FIT_NODES K`` (:func:`fit_count`, written out)."""
        m = bisect_right(self.s_nodes, REFIT * s_T, 0, min(n, self.last))
        low = self.K if n > self.K else n
        return m if m > low else low

    def coefficients(self, m: int) -> list:
        """The explicit fit on the nodes 1..m (``m >= K``): ``c_k tau^-gamma_k`` of the corrected
        powers, ``c`` their coefficients in the basis ``(s / tau)^gamma``, ``tau = s_m``
        (cached for the last ``m``)."""
        cached = self._fit
        if cached is not None and cached[0] == m:
            return cached[1]
        tau = self.s_nodes[m - 1]
        size = self.K
        d = [tau**-g for g in self.exps_list]
        # (solve_normal on the scaled sums, written out: scaled_normal_solver)
        cd = scaled_normal_solver(size)(self.gram[m].tolist(), self.rhs[m].tolist(), d)
        self._fit = (m, cd)
        if self.state[5] and m <= 2 * size:
            stop_test(m, cd[0], size, self.state, self.par)
        return cd

    def implicit(self, eng: Any, m: int, s_T: float, e: list) -> tuple[float, float, tuple]:
        """The first steps (fewer than K nodes, the new one fitted too: as
        :meth:`StartingCorrection.prepare`): ``(dbase, dc1, state)``. The square system
        ``V^T G = e / tau^gamma``, ``V_ji = (s_j / tau)^gamma_i`` (``tau = s_T``, the new node's row
        ones), gives the weights ``G`` of ``f_j - f_0`` on the fitted nodes; it is solved by
        :func:`solve_normal`'s operations written out for ``m + 1`` unknowns
        (:func:`_square_fit`)."""
        return self._fits[m](self.s_nodes, s_T, e, eng.F[1 : m + 1, 0].tolist(), self.f0)

    def powers_at(self, T: float, s_T: float) -> list:
        """``s_T^gamma`` of the fitted powers (``s_T = T - t0``), kept for :meth:`commit`
        (one pow per power and attempt: the compiled loop's ``cphi``)."""
        phi = [s_T**g for g in self.exps_list]
        self._phi = (T, phi)
        return phi

    def defects(self, T: float, q: list) -> list:
        """``e(gamma_k)`` at ``T`` of every fitted power (0 at ``gamma = 1``), ``q`` the rule's
        values ``Q[s^gamma]`` of the corrected ones."""
        s_T = T - self.t0
        e = [0.0] * self.K
        for i, k in enumerate(self.defect_list):
            e[k] = self.exact[i] * s_T ** (self.dexps[i] + self.a) - q[i]
        return e

    def commit(self, n: int, T: float, f: float) -> None:
        """Node ``n`` (at ``T``, ``f(T)``) joins: its powers and the fit's running sums."""
        if n >= self.S.shape[0]:
            self.ensure(n + 1)
        s = T - self.t0
        if n <= self.last:  # (no fit, fold_due or coefficients reads a later node's s)
            self.s_nodes.append(s)
        T_phi, phi = self._phi
        if T_phi != T:  # (the step is not the last attempted one: a first-step trial)
            phi = [s**g for g in self.exps_list]
        if self.defect_list:
            self.S[n, : len(self.defect_list)] = [phi[k] for k in self.defect_list]
        if n <= self.last:  # (no later fit reads the sums of more nodes)
            # (rows of phi phi^T, as the compiled loop: sums_update)
            gram, rhs = self.gram, self.rhs
            gram[n], rhs[n] = sums_update(self.K)(gram[n - 1].tolist(), rhs[n - 1].tolist(), phi, f - self.f0)

    def sync(self, t: np.ndarray, n: int) -> None:
        """``s_j`` of the nodes up to ``n`` that the compiled loop committed (it wrote their
        powers and sums into the arrays)."""
        s_nodes = self.s_nodes
        lo, hi = len(s_nodes) + 1, min(n, self.last) + 1  # (as commit: the fit's nodes)
        if hi > lo:  # (t_j - t0 as commit's floats: one subtraction each)
            s_nodes += (t[lo:hi] - self.t0).tolist()
        if not self.folded and self.state[4]:  # (the loop folded the run)
            tab = self._loop_parts[1]  # type: ignore[index]  # (the loop ran: its arrays exist)
            self.fold_c = [float(tab[1, k]) for k in self.defect_list]
            self.folded = True
        if self.folded:
            self.p_nodes = self.par[2:4].tolist()
        else:  # (the loop's last explicit fit, cst[3]: coefficients' float operations, kept
            # for the float path's next step, a landing's or an event's)
            m = int(self.state[3])
            cached = self._fit
            if m >= self.K and (cached is None or cached[0] != m):
                self._fit = (m, self._loop_parts[1][1].tolist())  # type: ignore[index]

    def loop_arrays(self) -> tuple:
        """The arrays of the compiled loop (:func:`.kernels.adaptive_scalar._scalar_steps`):
        ``U``, ``S``, ``gram``, ``rhs``, a work array, the float table (exponents, the cached
        fit's coefficients, the corrected exponents and their exact constants, two work rows),
        the corrected powers' places and the state ``(K, corrected, last node, cached m,
        folded)``, ``(t0, f0, p at the last two nodes once folded)``."""
        parts = self._loop_parts
        if parts is None:  # (made once per run; the loop updates the cached fit in place)
            K = self.K
            tab0, cdi = self._loop_table
            tab = tab0.copy()  # (the order's rows 0, 2, 3; the loop writes rows 1, 4, 5)
            if self.folded:  # (folded on the float path: the loop's cached fit is its c)
                tab[1] = self.coefficients(self.last)
            parts = self._loop_parts = (np.zeros((K, K + 1)), tab, cdi.copy(), self.state, self.par)
        if self.folded:
            self.par[2:4] = self.p_nodes
        return (self.U, self.S, self.gram, self.rhs, *parts)

    def absorb_usual(self, A: np.ndarray, E: np.ndarray, n: int) -> None:
        """The usual commit's update of the powers' moments (as the run's column):
        ``U <- (U + (s_(n-2)^gamma A0 + s_(n-1)^gamma A1)) e^(-lam h)``, every power at once and
        elementwise (the compiled loop's operations, in its order)."""
        nd = self.U.shape[0]
        if nd:
            S = self.S
            U = self.U
            U += S[n - 2, :nd, None] * A[:, 0] + S[n - 1, :nd, None] * A[:, 1]
            U *= E

    def absorb_interval(self, A: np.ndarray, decay: np.ndarray, p: int) -> None:
        """Interval ``p`` into the powers' moments, decayed by ``decay`` (``_Engine._absorb``)."""
        nd = self.U.shape[0]
        if nd:
            S = self.S
            self.U += (S[p, :nd, None] * A[:, 0] + S[p + 1, :nd, None] * A[:, 1]) * decay

    def widen(self, size: int) -> None:
        """The kernel gained nodes (``_Engine._narrow_window``): their moments start at zero."""
        U = np.zeros((self.U.shape[0], size))
        U[:, : self.U.shape[1]] = self.U
        self.U = U
