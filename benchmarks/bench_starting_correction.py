"""Prototype: a starting correction for the product trapezoid rule on any mesh (issue 17, the
method gap of the adaptive scheme on the Mittag-Leffler relaxations).

    python benchmarks/bench_starting_correction.py [--problems relax-a0.3,...] [--grades 1,1.5,2,3,4]
                                                   [--rtols 1e-4,1e-6,1e-8] [--max-n 1536]
                                                   [--parts a,b,c,d] [--compiled] [--rounds 5] [--time 0]

The method. ``Q_n[g]`` is the product trapezoid rule for ``I^a g (t_n)`` on the mesh
``t_0 < t_1 < ...`` (``g`` piecewise linear through its node values, kernel integrated exactly:
:func:`fode.solvers.weights.pi_weights_at`). Its defect for a power,

    e_n(gamma) = I^a[s^gamma](t_n) - Q_n[s^gamma],  I^a[s^gamma](t) = Gamma(gamma+1)/Gamma(gamma+1+a) t^(gamma+a),

is known exactly (``e_n = 0`` for ``gamma`` in {0, 1}). For any coefficients ``c``,

    y_n = y_0 + Q_n[f] + sum_k c_k e_n(gamma_k)

has the error ``I^a[r](t_n) - Q_n[r](t_n)`` with ``r = f - sum_k c_k s^gamma_k``: the scheme is
the product trapezoid rule applied to ``r``, whatever ``c`` is. ``f(t, y(t)) - f_0`` of a Caputo
problem of order ``a`` is a sum of ``t^gamma``, ``gamma = k + l a`` (:func:`.starting_weights.exponent_set`),
plus smoother terms; with ``c`` the coefficients of its low ``gamma``, ``r`` is smooth enough for
the trapezoid rule. Here ``c`` interpolates ``f_j - f_0`` on the first ``K`` nodes
(``K`` = the number of exponents, scaled basis ``(s / t_K)^gamma``), as Lubich's starting
weights do for the convolution quadratures (``c = V^{-1} (f_J - f_0)``, the same for every
later step); the first ``K`` values are therefore solved together (one ``K x K`` Newton
system, since each of ``y_1 .. y_K`` depends on all of ``f_1 .. f_K``), and from ``y_(K+1)`` on
each step is the implicit product trapezoid step (Newton on ``y = base + w_nn f(t_n, y)``) with
``sum_k c_k e_n(gamma_k)`` added to its base. Exponent sets:

* ``none``: the plain implicit product trapezoid rule (``pi-trap``; the adaptive ``pece``
  iterates its corrector towards it);
* ``lubich``: ``gamma <= 1``, the set of fode's FLMM starting weights
  (:func:`.starting_weights.starting_exponents`);
* ``wide``: ``gamma < 2`` of :func:`.starting_weights.exponent_set` (every ``k + l a``, not only the
  relaxation's own ``l a``), the smallest first while ``||V^{-1}||_1`` of the integer-node matrix
  (:func:`.starting_weights.inverse_norm`) stays at most ``--max-inverse-norm``.

(a) Graded meshes ``t_j = T (j / N)^r``: for each grade and set the max-norm error over the mesh
on a ladder of ``N`` (ratio 1.5, 8 .. ``--max-n``); for the errors of the uniform ``flmm-trap``
(``fode.solve(..., method="flmm-trap", n_steps=N)``, N = 32, 64, 128) the ``N`` each set needs on
its best grade, interpolated on the log-log curve where the error stays below it (``>`` the ladder's end: not reached).

(b) A simple adaptive controller around the same steps (``rtol = atol`` = each ``--rtols``): the
estimate of a step ``[t_n, T]`` is the divided-difference term of the adaptive engine,
``r[t_(n-1), t_n, T] h^(a+2) a / Gamma(a+3)``, of ``r = f - sum_k c_k s^gamma_k`` (the function
the corrected scheme integrates; ``r = f`` for ``none``), weighted by ``((T - t0) / h)^a`` in the
scaled max norm, accepted at norm <= 1, next ``h = h min(4, max(0.2, (0.23 / norm)^(1/2)))``
(0.23: the engine's settle level). The start: the uncorrected run takes the engine's first-step
estimate ``M1 (f(h) - f_0)``; the corrected run takes ``K`` equal steps of length ``h`` (the block)
with the estimate ``y_K - y'_K``, ``y'`` the block of the first ``K - 1`` exponents on the
first ``K - 1`` nodes (the embedded lower set), per step (unweighted) like the engine's first step.
The last column starts one step at a time instead (no block: what the engine's one-step
``attempt`` could do as it is): step ``k <= K`` takes the first ``k`` exponents interpolating
the nodes ``1 .. k`` (the new node included), its estimate the difference to ``k - 1``
exponents on the first ``k - 1`` nodes; ``c`` is then fixed by the first ``K`` nodes as in the
block. The column after it starts the same way but then refits ``c`` at every step: least squares
(scaled basis) of ``f_j - f_0`` on the nodes with ``t_j - t0 <= REFIT (T - t0)`` (at least the
first ``K``), so the fit is explicit after the start and its nodes only grow with ``T``. A run
stops after ``MAX_STEPS`` steps (printed).
Printed next to it: ``fode.solve(..., method="pece", rtol, atol)``'s steps and error, and the
uniform ``flmm-trap``'s ``N`` at each run's error.

(c) The engine's own option (``fode.solve(..., rtol, atol, starting_correction=True)``,
:mod:`fode.solvers.starting_correction`: the refitted rule of (b)'s last column inside the
adaptive engine, its own controller and first step): steps and max-norm error of ``pece`` and
``pi-trap`` with and without it; with ``--time`` also the CPU time of each corrected run over
the plain one (median over ``--time`` rounds in which the two runs alternate, in one process);
with ``--compiled`` the right-hand sides' numba twins (the one-component pece runs then take
the compiled loop; pi-trap has none). Part (c) also runs ``--smooth``'s problems, whose solutions have no ``t^(k a)`` start (errors
against their closed form or mpmath values at :func:`.reference_sample`'s nodes).

(d) ``--parts d [--compiled] [--rounds 5]``: the CPU time (``time.process_time``, median of
``--rounds`` rounds in which every run takes its turn, forwards and backwards in alternate
rounds, in one process) of adaptive ``pece`` at each ``--rtols`` with and without the option,
against the best uniform method (``bench_adaptive_targets.py``'s methods, N = 2^5 .. 2^12,
interpolated on its log-log curve at the corrected run's max-norm error, as that benchmark's
catalogue table); ``--compiled`` takes the numba twins of the right-hand sides
(``benchmarks/compiled_catalogue.py``), so that the runs take the compiled loops; numpy
otherwise (run it with ``FODE_NO_NUMBA=1``).

Errors are against the Mittag-Leffler series in float64 (``sum z^k / Gamma(a k + b)``,
``|z| <= 2`` on these problems), checked at start-up against :mod:`fode.verification.exact`'s
mpmath values (the difference is printed), and the set ``none`` against ``fode.solve(...,
method="pi-trap", n_steps=64)`` on the uniform mesh (printed too). Everything is deterministic (steps and errors; no
timing). An ``O(N^2)`` prototype, not the engine (no SOE history, no compiled loop).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np
from scipy.special import gamma as gamma_fn
from scipy.special import rgamma

import fode
from fode.solvers.starting_weights import exponent_set, inverse_norm, starting_exponents
from fode.solvers.weights import pi_weights_at
from fode.studies.work_precision import reference_sample
from fode.verification import exact as ex

PROBLEMS = ("relax-a0.3", "relax-a0.5", "relax-a0.8", "forced-ml-a0.7")
FLMM_N = (32, 64, 128)
SETTLE = 0.23  # the adaptive engine's settle level (control.PIController.settle_level, k = 2)
REFIT = 0.2  # the refitted run's c: least squares on the nodes t - t0 <= REFIT (T - t0)
MAX_STEPS = 4500  # an adaptive prototype run stops here (O(n^2); printed as "stopped")


# --------------------------------------------------------------------------------------------
# reference
# --------------------------------------------------------------------------------------------
def ml_series(z: np.ndarray, a: float, b: float = 1.0, terms: int = 240) -> np.ndarray:
    """``E_{a,b}(z) = sum_k z^k / Gamma(a k + b)`` in float64 (accurate for ``|z| <= 2``)."""
    k = np.arange(terms)
    return (np.asarray(z, dtype=float)[:, None] ** k[None, :]) @ rgamma(a * k + b)


def reference(name: str, t: np.ndarray) -> np.ndarray:
    """The catalogue problem's exact solution at ``t`` (its closed form, by the series)."""
    t = np.asarray(t, dtype=float)
    if name.startswith("relax-a"):  # D^a y = -y, y(0) = 1
        a = float(name[len("relax-a") :])
        return ml_series(-(t**a), a)
    if name.startswith("forced-ml-a"):  # D^a y = -2 y + 1, y(0) = 1
        a = float(name[len("forced-ml-a") :])
        z = -2.0 * t**a
        return ml_series(z, a) + t**a * ml_series(z, a, a + 1.0)
    raise ValueError(f"no series reference for {name!r}")


def check_reference(p) -> float:
    """Max difference between the series and the catalogue's mpmath values at 25 times."""
    t = np.r_[0.0, np.geomspace(1e-9, 1.0, 24)] * p.t_span[1]
    return float(np.max(np.abs(reference(p.name, t) - p.exact(t)[0])))


# --------------------------------------------------------------------------------------------
# the scheme
# --------------------------------------------------------------------------------------------
def correction_set(a: float, kind: str, max_inverse_norm: float) -> np.ndarray:
    """The exponents ``gamma > 0`` the correction covers (``kind``: none, lubich, wide)."""
    if kind == "none":
        return np.empty(0)
    if kind == "lubich":
        full = starting_exponents([a])
    else:
        full = exponent_set([a], 2.0)
        full = full[full < 2.0 - 1e-12]
        k = 2
        while k < full.size and inverse_norm(full[: k + 1]) <= max_inverse_norm:
            k += 1
        full = full[:k]
    return full[full > 0]


class Scalar:
    """A scalar linear catalogue problem's ``f`` and ``df/dy`` as float functions."""

    def __init__(self, p):
        self.a = float(p.alpha)
        self.y0 = float(np.ravel(p.y0)[0])
        self.t0, self.t1 = (float(x) for x in p.t_span)
        self._f, self._j = p.fun, p.jac

    def f(self, t: float, y: float) -> float:
        return float(self._f(t, np.array([y]))[0])

    def df(self, t: float, y: float) -> float:
        return float(np.asarray(self._j(t, np.array([y]))).ravel()[0])


def power_defect(g: float, a: float, t: np.ndarray, w: np.ndarray) -> float:
    """``e(gamma) = I^a[s^gamma](T) - sum_j w_j t_j^gamma`` at ``T = t[-1]`` (``t`` from 0; ``w``
    the product trapezoid weights of the nodes ``t``); zero for gamma in {0, 1}, where the rule is exact."""
    if g in (0.0, 1.0):
        return 0.0
    return float(gamma_fn(g + 1) / gamma_fn(g + 1 + a) * t[-1] ** (g + a) - w @ t**g)


def newton_scalar(pr: Scalar, T: float, base: float, weight: float, y: float) -> float:
    """Solve ``y = base + weight f(T, y)``."""
    for _ in range(50):
        dy = (y - base - weight * pr.f(T, y)) / (1.0 - weight * pr.df(T, y))
        y -= dy
        if abs(dy) <= 1e-15 * (1.0 + abs(y)):
            break
    return y


def block_start(pr: Scalar, t: np.ndarray, exps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``y_1 .. y_K`` (``K = len(exps)``, nodes ``t[1..K]``) solved together, and ``P = V^{-1}``
    (``c = P (f_J - f_0)`` in the basis ``(s / t_K)^gamma``)."""
    a, K = pr.a, exps.size
    f0 = pr.f(t[0], pr.y0)
    J = np.arange(1, K + 1)
    tau = t[K] - t[0]
    P = np.linalg.inv(((t[J] - t[0])[:, None] / tau) ** exps[None, :])
    A = np.zeros((K, K))
    b = np.full(K, pr.y0)
    for n in range(1, K + 1):
        w = pi_weights_at(t[:n], t[n], a)[1]
        e = np.array([power_defect(g, a, t[: n + 1] - t[0], w) for g in exps]) / tau**exps
        G = e @ P
        A[n - 1, :n] += w[1:]
        A[n - 1] += G
        b[n - 1] += (w[0] - G.sum()) * f0
    y = np.full(K, pr.y0)
    for _ in range(50):
        fy = np.array([pr.f(t[j], y[j - 1]) for j in J])
        Jd = np.array([pr.df(t[j], y[j - 1]) for j in J])
        dy = np.linalg.solve(np.eye(K) - A * Jd[None, :], y - b - A @ fy)
        y -= dy
        if np.max(np.abs(dy)) <= 1e-15 * (1.0 + np.max(np.abs(y))):
            break
    return y, P


class Run:
    """The corrected implicit product trapezoid rule, one step after another (``O(n)`` a step)."""

    def __init__(self, pr: Scalar, exps: np.ndarray):
        self.pr, self.exps = pr, np.asarray(exps, dtype=float)
        self.t = [pr.t0]
        self.y = [pr.y0]
        self.F = [pr.f(pr.t0, pr.y0)]
        self.c = np.zeros(self.exps.size)  # coefficients in the basis (s / tau)^gamma
        self.tau = 1.0
        self.refit: float | None = None  # refit c at every step on the nodes t - t0 <= refit (T - t0)

    def start(self, nodes: np.ndarray) -> None:
        """The first ``K`` steps (``nodes`` = ``t_1 .. t_K``) as one block."""
        K = self.exps.size
        t = np.r_[self.pr.t0, nodes[:K]]
        ys, P = block_start(self.pr, t, self.exps)
        self.t += t[1:].tolist()
        self.y += ys.tolist()
        self.F += [self.pr.f(tj, yj) for tj, yj in zip(t[1:], ys, strict=True)]
        self.tau = t[K] - t[0]
        self.c = P @ (np.array(self.F[1 : K + 1]) - self.F[0])

    def residual(self, t: np.ndarray, F: np.ndarray) -> np.ndarray:
        """``r = f - sum_k c_k ((t - t0) / tau)^gamma_k`` (``f`` itself without a correction)."""
        if not self.exps.size:
            return F
        s = (t - self.pr.t0) / self.tau
        return F - (s[:, None] ** self.exps[None, :]) @ self.c

    def attempt(self, T: float) -> float:
        """``y(T)`` after the last node (not committed)."""
        pr = self.pr
        t = np.asarray(self.t)
        w = pi_weights_at(t, T, pr.a)[1]
        base = pr.y0 + w[:-1] @ np.asarray(self.F)
        if self.exps.size:
            tt = np.r_[t, T] - pr.t0
            if self.refit is not None:  # least squares on the nodes up to refit (T - t0), at least K
                K = self.exps.size
                m = max(K, int(np.searchsorted(tt[1:-1], self.refit * tt[-1], side="right")))
                self.tau = tt[m]
                V = (tt[1 : m + 1, None] / self.tau) ** self.exps[None, :]
                self.c = np.linalg.lstsq(V, np.asarray(self.F[1 : m + 1]) - self.F[0], rcond=None)[0]
            e = np.array([power_defect(g, pr.a, tt, w) for g in self.exps]) / self.tau**self.exps
            base += e @ self.c
        return newton_scalar(pr, T, base, w[-1], self.y[-1])

    def attempt_growing(self, T: float, k: int) -> float:
        """``y(T)`` as node ``n + 1 = k`` of the growing start: the first ``k`` exponents
        interpolate ``f_j - f_0`` on the nodes ``1 .. k`` (``T`` the last, so the step is implicit
        in their weight), with no block solve."""
        pr = self.pr
        t = np.asarray(self.t)
        assert t.size == k and 0 < k <= self.exps.size
        g = self.exps[:k]
        w = pi_weights_at(t, T, pr.a)[1]
        tt = np.r_[t, T] - pr.t0
        tau = tt[-1]
        P = np.linalg.inv((tt[1:, None] / tau) ** g[None, :])
        G = (np.array([power_defect(x, pr.a, tt, w) for x in g]) / tau**g) @ P
        f0 = self.F[0]
        base = pr.y0 + w[:-1] @ np.asarray(self.F) + G[:-1] @ (np.asarray(self.F[1:]) - f0) - G[-1] * f0
        return newton_scalar(pr, T, base, w[-1] + G[-1], self.y[-1])

    def attempt_explicit(self, T: float, k: int) -> float:
        """``y(T)`` with the first ``k`` exponents interpolating ``f_j - f_0`` on the nodes
        ``1 .. k`` already taken (``k = n``; ``k = 0``: the plain rule)."""
        pr = self.pr
        t = np.asarray(self.t)
        assert t.size == k + 1
        w = pi_weights_at(t, T, pr.a)[1]
        base = pr.y0 + w[:-1] @ np.asarray(self.F)
        if k:
            g = self.exps[:k]
            tt = np.r_[t, T] - pr.t0
            tau = tt[k]
            c = np.linalg.solve((tt[1 : k + 1, None] / tau) ** g[None, :], np.asarray(self.F[1:]) - self.F[0])
            base += (np.array([power_defect(x, pr.a, tt, w) for x in g]) / tau**g) @ c
        return newton_scalar(pr, T, base, w[-1], self.y[-1])

    def commit(self, T: float, y: float) -> None:
        self.t.append(T)
        self.y.append(y)
        self.F.append(self.pr.f(T, y))
        K = self.exps.size
        if len(self.t) == K + 1 and not self.c.any():  # the growing start's last node: c fixed
            self.tau = self.t[K] - self.pr.t0
            s = (np.asarray(self.t[1:]) - self.pr.t0) / self.tau
            self.c = np.linalg.solve(s[:, None] ** self.exps[None, :], np.asarray(self.F[1:]) - self.F[0])


def graded_run(pr: Scalar, grid: np.ndarray, exps: np.ndarray) -> np.ndarray:
    """The corrected scheme on a given mesh: ``y`` at its nodes."""
    run = Run(pr, exps)
    K = exps.size
    if K:
        run.start(grid[1 : K + 1])
    for T in grid[K + 1 :].tolist():
        run.commit(T, run.attempt(T))
    return np.asarray(run.y)


# --------------------------------------------------------------------------------------------
# the adaptive prototype
# --------------------------------------------------------------------------------------------
def adaptive_run(
    pr: Scalar, exps: np.ndarray, tol: float, start: str = "block"
) -> tuple[np.ndarray, np.ndarray, int]:
    """Steps of the simple controller described in the module docstring: ``(t, y, rejected)``;
    ``start``: ``"block"``, ``"growing"`` or ``"refit"``."""
    a, t0, t1 = pr.a, pr.t0, pr.t1
    span = t1 - t0
    K = exps.size
    rejected = 0
    h = 1e-3 * span
    if K and start in ("growing", "refit"):
        return growing_run(pr, exps, tol, h, REFIT if start == "refit" else None)
    for _ in range(60):  # the start: K equal steps (one for the plain rule)
        run = Run(pr, exps)
        if K:
            nodes = t0 + h * np.arange(1, K + 1)
            run.start(nodes)
            if K > 1:
                low = Run(pr, exps[:-1])
                low.start(nodes[: K - 1])
                est = run.y[K] - low.attempt(nodes[-1])
            else:  # one exponent: the plain rule's value at t_1 is the embedded one
                est = run.y[1] - Run(pr, np.empty(0)).attempt(nodes[0])
            order = exps[-1] + a  # the error of the set without its last exponent
        else:
            T = t0 + h
            y = run.attempt(T)
            w = pi_weights_at(np.array([t0]), T, a)[1]
            est = w[-1] * (pr.f(T, y) - run.F[0])
            order = 2 * a
            run.commit(T, y)
        norm = abs(est) / (tol + tol * max(abs(v) for v in run.y))
        if norm <= 1.0:
            break
        rejected += 1
        h *= min(0.9, max(0.1, 0.9 * (SETTLE / norm) ** (1.0 / order)))
    h *= min(4.0, max(0.2, (SETTLE / max(norm, 1e-10)) ** (1.0 / order)))
    return run_on(run, tol, h, rejected)


def growing_run(
    pr: Scalar, exps: np.ndarray, tol: float, h: float, refit: float | None = None
) -> tuple[np.ndarray, np.ndarray, int]:
    """The adaptive run with the growing start: step ``k <= K`` is :meth:`Run.attempt_growing`
    with ``k`` exponents, its estimate the difference to ``k - 1`` exponents on the first
    ``k - 1`` nodes (the plain rule for ``k = 1``), per step, with the next step from an error
    ``~ h^(gamma_k + a)``; then the steps of :func:`run_on`, with ``c`` refitted at every step
    where ``refit`` is given (:attr:`Run.refit`)."""
    run = Run(pr, exps)
    rejected = 0
    K = exps.size
    t0 = pr.t0
    for k in range(1, K + 1):
        order = exps[k - 1] + pr.a
        for _ in range(60):
            T = run.t[-1] + h
            y = run.attempt_growing(T, k)
            low = run.attempt_explicit(T, k - 1)
            norm = abs(y - low) / (tol + tol * max(max(abs(v) for v in run.y), abs(y)))
            if norm <= 1.0:
                break
            rejected += 1
            h *= min(0.9, max(0.1, 0.9 * (SETTLE / norm) ** (1.0 / order)))
        run.commit(T, y)
        h *= min(4.0, max(0.2, (SETTLE / max(norm, 1e-10)) ** (1.0 / order)))
        assert T > t0
    run.refit = refit
    return run_on(run, tol, h, rejected)


def run_on(run: Run, tol: float, h: float, rejected: int) -> tuple[np.ndarray, np.ndarray, int]:
    """The steps after the start, to the end: the divided-difference estimate of ``r``."""
    pr = run.pr
    a, t0, t1 = pr.a, pr.t0, pr.t1
    c3 = a / gamma_fn(a + 3)
    while run.t[-1] < t1 and len(run.t) <= MAX_STEPS:
        tn = run.t[-1]
        T = min(tn + h, t1) if tn + 1.01 * h < t1 else t1
        h = T - tn
        y = run.attempt(T)
        tt = np.array([run.t[-2], tn, T])
        r = run.residual(tt, np.array([run.F[-2], run.F[-1], pr.f(T, y)]))
        dd = ((r[2] - r[1]) / (tt[2] - tt[1]) - (r[1] - r[0]) / (tt[1] - tt[0])) / (tt[2] - tt[0])
        est = dd * h ** (a + 2) * c3 * ((T - t0) / h) ** a
        norm = abs(est) / (tol + tol * max(max(abs(v) for v in run.y), abs(y)))
        if norm <= 1.0:
            run.commit(T, y)
        else:
            rejected += 1
        h *= min(4.0, max(0.2, (SETTLE / max(norm, 1e-10)) ** 0.5))
    return np.asarray(run.t), np.asarray(run.y), rejected


# --------------------------------------------------------------------------------------------
# the tables
# --------------------------------------------------------------------------------------------
def steps_at(curve: list[tuple[int, float]], target: float) -> float:
    """``N`` from which on the ladder's errors stay at most ``target``: interpolated on the
    log-log line between the last ``N`` above it and the next (NaN: the last is above it; the
    first ``N`` itself where none is). The errors of a corrected scheme need not fall
    monotonically, so the last crossing counts, not the first."""
    above = [i for i, (_, e) in enumerate(curve) if e > target]
    if not above:
        return float(curve[0][0])
    i = above[-1]
    if i == len(curve) - 1:
        return math.nan
    (n1, e1), (n2, e2) = curve[i], curve[i + 1]
    w = math.log(e1 / target) / math.log(e1 / e2) if e2 > 0 else 1.0
    return math.exp(math.log(n1) + w * math.log(n2 / n1))


def fmt_n(x: float, top: int) -> str:
    return f"> {top}" if x != x else f"{x:.0f}"


def catalogue_error(p, t: np.ndarray, y: np.ndarray) -> float:
    """Max-norm error of a run: the series where there is one, else the catalogue's closed form
    or mpmath values at :func:`fode.studies.work_precision.reference_sample`'s nodes."""
    try:
        return float(np.max(np.abs(y[0] - reference(p.name, t))))
    except ValueError:
        idx = reference_sample(t.size, 100, 200)
        ref = np.asarray((p.closed_form or p.exact)(t[idx]), dtype=float).reshape(-1, idx.size)
        return float(np.max(np.abs(y[: ref.shape[0], idx] - ref)))


def engine_rows(p, rtols: list[float], rounds: int, compiled: bool = False) -> list[str]:
    """Part (c): ``fode.solve`` with and without ``starting_correction`` (module docstring);
    ``compiled``: the rhs's numba twin (``benchmarks/compiled_catalogue.py``), so that the
    one-component pece runs take the compiled loop."""
    fun = p.fun
    if compiled:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from compiled_catalogue import twin

        fun = twin(p)
    rows = []
    for tol in rtols:
        cells = []
        for method in ("pece", "pi-trap"):

            def run(corr: bool, method: str = method, tol: float = tol):
                return fode.solve(
                    fun,
                    p.t_span,
                    p.y0,
                    p.alpha,
                    method=method,
                    rtol=tol,
                    atol=tol,
                    starting_correction=corr,
                )

            runs = {}
            for corr in (False, True):
                r = run(corr)
                runs[corr] = f"{r.nsteps} ({catalogue_error(p, r.t, r.y):.1e})"
            if rounds:
                cpu: dict[bool, list[float]] = {False: [], True: []}
                for _ in range(rounds):
                    for corr in (False, True):
                        start = time.process_time()
                        run(corr)
                        cpu[corr].append(time.process_time() - start)
                ratio = statistics.median(c / b for b, c in zip(cpu[False], cpu[True], strict=True))
                runs[True] += f", CPU {ratio:.2f}x"
            cells += [runs[False], runs[True]]
        rows.append(f"| {p.name} | {tol:.0e} | " + " | ".join(cells) + " |")
    return rows


#: part (d): the uniform ladder (bench_adaptive_targets.py's methods, N = 2^5 .. 2^12)
UNIFORM_N = tuple(2**k for k in range(5, 13))


def against_uniform(names: list[str], rtols: list[float], rounds: int, compiled: bool) -> None:
    """Part (d): CPU of adaptive pece with and without the correction against the best uniform
    method at the same max-norm error (module docstring)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from bench_adaptive_targets import UNIFORM_METHODS, _at_error

    print(
        f"\n(d) CPU (median of {rounds} rounds, runs in turns) of adaptive pece plain and corrected "
        f"against the best uniform method ({', '.join(UNIFORM_METHODS)}, N = 2^5 .. 2^12, "
        f"interpolated at equal max-norm error); {'compiled rhs (the fast extra)' if compiled else 'numpy'}; "
        f"load {os.getloadavg()[0]:.1f}\n"
    )
    print(
        "| problem | rtol | plain steps | corrected steps | plain err | corrected err | plain ms "
        "| corrected ms | best uniform at corrected err | corrected / best | plain / best (at plain err) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        p = ex.get_problem(name)
        fun = p.fun
        if compiled:
            from compiled_catalogue import twin

            fun = twin(p)
        configs = [("u", m, N) for N in UNIFORM_N for m in UNIFORM_METHODS]
        configs += [("a", corr, tol) for tol in rtols for corr in (False, True)]

        def call(cfg, p=p, fun=fun):
            kind, x, y = cfg
            if kind == "u":
                kw = {"method": x, "n_steps": y}
                if not compiled and x != "pece" and p.jac is not None:
                    kw["jac"] = p.jac
            else:
                kw = {"method": "pece", "rtol": y, "atol": y, "starting_correction": x}
            return fode.solve(fun, p.t_span, p.y0, p.alpha, **kw)

        runs = {}
        for cfg in configs:
            r = call(cfg)
            runs[cfg] = dict(method=cfg[1], N=r.t.size - 1, em=catalogue_error(p, r.t, r.y), times=[])
        for k in range(rounds):
            for cfg in configs if k % 2 == 0 else configs[::-1]:
                start = time.process_time()
                call(cfg)
                runs[cfg]["times"].append(time.process_time() - start)
        uniform = [runs[c] for c in configs if c[0] == "u"]
        med = statistics.median
        for tol in rtols:
            a, c = runs[("a", False, tol)], runs[("a", True, tol)]
            best_c, best_a = _at_error(uniform, c["em"]), _at_error(uniform, a["em"])
            cells = [
                str(a["N"]),
                str(c["N"]),
                f"{a['em']:.1e}",
                f"{c['em']:.1e}",
                f"{1e3 * med(a['times']):.2f}",
                f"{1e3 * med(c['times']):.2f}",
            ]
            if best_c is None:
                cells += ["none reaches it", "-"]
            else:
                cells += [
                    f"{best_c[0]} N={best_c[1]:.0f} {1e3 * med(best_c[2]):.2f} ms",
                    f"{med(x / y for x, y in zip(c['times'], best_c[2], strict=True)):.2f}",
                ]
            cells.append(
                "-"
                if best_a is None
                else f"{med(x / y for x, y in zip(a['times'], best_a[2], strict=True)):.2f}"
            )
            print(f"| {name} | {tol:.0e} | " + " | ".join(cells) + " |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problems", default=",".join(PROBLEMS))
    ap.add_argument("--grades", default="1,1.5,2,3,4", help="grades r of t_j = T (j/N)^r")
    ap.add_argument("--rtols", default="1e-4,1e-6,1e-8", help="tolerances of the adaptive part (b)")
    ap.add_argument("--max-n", type=int, default=1536, help="largest N of the graded ladders")
    ap.add_argument("--max-inverse-norm", type=float, default=1e8, help="bound of the wide set")
    ap.add_argument("--time", type=int, default=0, help="rounds of the CPU timing of part (c) (0: none)")
    ap.add_argument("--parts", default="a,b,c", help="which of the parts a, b, c, d to run")
    ap.add_argument("--rounds", type=int, default=5, help="part (d): timed rounds")
    ap.add_argument("--compiled", action="store_true", help="parts (c), (d): numba twins of the rhs")
    ap.add_argument(
        "--smooth", default="dff-a0.5,forced-poly-a0.4", help="problems with a smooth solution, part (c) only"
    )
    args = ap.parse_args()
    grades = [float(x) for x in args.grades.split(",")]
    rtols = [float(x) for x in args.rtols.split(",")]
    ladder = sorted({int(round(8 * 1.5**k)) for k in range(40) if 8 * 1.5**k <= args.max_n * 1.0001})
    kinds = ("none", "lubich", "wide")
    parts = set(args.parts.split(","))
    if "d" in parts:
        against_uniform(
            args.problems.split(","), [float(x) for x in args.rtols.split(",")], args.rounds, args.compiled
        )
        parts.discard("d")
        if not parts:
            return
    rows_a, rows_b, rows_c = [], [], []
    for name in args.problems.split(","):
        p = ex.get_problem(name)
        pr = Scalar(p)
        sets = {k: correction_set(pr.a, k, args.max_inverse_norm) for k in kinds}
        uniform = np.linspace(pr.t0, pr.t1, 65)
        same = fode.solve(p.fun, p.t_span, p.y0, p.alpha, method="pi-trap", n_steps=64).y[0]
        print(
            f"{name}: series reference - mpmath (fode.verification) = {check_reference(p):.1e}; "
            f"none - fode pi-trap (N = 64) = {np.max(np.abs(graded_run(pr, uniform, sets['none']) - same)):.1e}; "
            + "; ".join(f"{k} = {{{', '.join(f'{g:g}' for g in s)}}}" for k, s in sets.items()),
            flush=True,
        )
        if "c" in parts:
            rows_c += engine_rows(p, rtols, args.time, args.compiled)
        if not parts & {"a", "b"}:
            continue
        flmm = []
        for N in sorted({*FLMM_N, *(int(round(8 * 1.5**k)) for k in range(19))}):
            r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, method="flmm-trap", n_steps=N)
            flmm.append((N, float(np.max(np.abs(r.y[0] - reference(name, r.t))))))
        curves: dict[tuple[str, float], list[tuple[int, float]]] = {}
        for g in grades if "a" in parts else ():
            for N in ladder:
                grid = pr.t0 + (pr.t1 - pr.t0) * (np.arange(N + 1) / N) ** g
                ref = reference(name, grid)
                for k in kinds:
                    if sets[k].size >= N:
                        continue
                    y = graded_run(pr, grid, sets[k])
                    curves.setdefault((k, g), []).append((N, float(np.max(np.abs(y - ref)))))
        for N, err in flmm if "a" in parts else ():
            if N not in FLMM_N:
                continue
            cells = []
            for k in kinds:
                at = {g: steps_at(curves[(k, g)], err) for g in grades}
                ok = {g: x for g, x in at.items() if x == x}
                best = min(ok, key=ok.get) if ok else None
                cells.append(f"{fmt_n(ok[best], ladder[-1])} (r = {best:g})" if best else f"> {ladder[-1]}")
            rows_a.append(f"| {name} | {N} | {err:.2e} | " + " | ".join(cells) + " |")
        for tol in rtols if "b" in parts else ():
            kw = {"rtol": tol, "atol": tol, "starting_correction": False}  # (the engine's plain pece)
            eng = fode.solve(p.fun, p.t_span, p.y0, p.alpha, method="pece", **kw)
            e_eng = float(np.max(np.abs(eng.y[0] - reference(name, eng.t))))
            cells = [f"{eng.nsteps} ({e_eng:.1e}; {fmt_n(steps_at(flmm, e_eng), flmm[-1][0])})"]
            for k, start in (*((k, "block") for k in kinds), ("lubich", "growing"), ("lubich", "refit")):
                t, y, rej = adaptive_run(pr, sets[k], tol, start)
                if t[-1] < pr.t1:
                    cells.append(f"stopped at {t.size - 1} steps, t = {t[-1]:.1e}")
                    continue
                e = float(np.max(np.abs(y - reference(name, t))))
                cells.append(f"{t.size - 1} ({e:.1e}; {fmt_n(steps_at(flmm, e), flmm[-1][0])})")
            rows_b.append(f"| {name} | {tol:.0e} | " + " | ".join(cells) + " |")
    print(
        "\n(a) graded meshes t_j = T (j/N)^r: the N each set needs on its best grade r "
        f"(of {', '.join(f'{g:g}' for g in grades)}) for the max-norm error of the uniform flmm-trap at N\n"
    )
    print("| problem | flmm-trap N | its max error | none | lubich | wide |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows_a))
    print(
        "\n(b) adaptive: steps (max error; uniform flmm-trap N at that error) of the engine's pece "
        "and of the prototype controller with each set\n"
    )
    print(
        "| problem | rtol = atol | fode.solve pece | none | lubich | wide | lubich, growing start "
        f"| lubich, growing start, refit {REFIT:g} |"
    )
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(rows_b))
    print(
        "\n(c) the engine's option starting_correction: steps (max error) of fode.solve, and with "
        "--time the CPU of the corrected run over the plain one\n"
    )
    for name in args.smooth.split(",") if "c" in parts and args.smooth else ():
        rows_c += engine_rows(ex.get_problem(name), rtols, args.time, args.compiled)
    print("| problem | rtol = atol | pece | pece, corrected | pi-trap | pi-trap, corrected |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows_c))


if __name__ == "__main__":
    main()
