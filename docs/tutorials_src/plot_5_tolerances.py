"""
Asking for a tolerance, and what you get
========================================

``fode.solve`` steps adaptively when you give it ``rtol`` (and optionally ``atol``)
instead of a step size. This tutorial asks for tolerances on a problem with an exact
solution, measures the error you actually get, compares the work with fixed steps, and
explains what a tolerance means for a fractional equation, whose solution remembers its
whole past.
"""

# %%
# Ask for a tolerance
# -------------------
# The relaxation equation :math:`D^{1/2} y = -y`, :math:`y(0) = 1` on :math:`[0, 2]`.
# Its solution :math:`y(t) = E_{1/2}(-t^{1/2})` starts like :math:`1 - 2\sqrt{t/\pi}`: a
# derivative that is infinite at :math:`t = 0`, the usual start of a fractional problem.
# Give ``rtol`` (and ``atol``) and the run is adaptive: each step's local error estimate
# is kept below ``atol + rtol * |y|``, component by component.
import numpy as np

import fode


def relax(t, y):
    return -y


T = 2.0
res = fode.solve(relax, (0.0, T), [1.0], 0.5, rtol=1e-6, atol=1e-9)
print(res.message)
print(f"{res.nsteps} steps ({res.nrejected} rejected), {res.nfev} evaluations of fun")
steps = np.diff(res.t)
print(f"first step {steps[0]:.1e}, last step {steps[-1]:.1e}")

# %%
# The steps start tiny, where the solution has its square-root start, and grow by orders
# of magnitude once it is smooth.

# %%
# Check that you got it
# ---------------------
# Here the exact solution has a closed form:
# :math:`E_{1/2}(-z) = e^{z^2} \operatorname{erfc}(z)`, scipy's ``erfcx``, which we
# check against the mpmath reference of :mod:`fode.verification.reference` first. Then
# we measure the **global** error, the largest :math:`|y_n - y(t_n)|` over the whole
# grid, for a range of tolerances.
from scipy.special import erfcx

from fode.verification.reference import mittag_leffler_ref


def exact(t):
    return erfcx(np.sqrt(t))


t_check = np.array([0.01, 0.5, 2.0])
ref = mittag_leffler_ref(-np.sqrt(t_check), 0.5, 1.0, dps=30)
print(f"erfcx against mpmath: {np.max(np.abs(exact(t_check) - ref)):.1e}")

import time

rtols = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7]
adaptive = []
print(
    f"{'rtol':>7} {'steps':>6} {'nfev':>6} {'global error':>13} "
    f"{'error / rtol':>13} {'wall [s]':>9}"
)
for rtol in rtols:
    t0 = time.perf_counter()
    r = fode.solve(relax, (0.0, T), [1.0], 0.5, rtol=rtol, atol=1e-3 * rtol)
    wall = time.perf_counter() - t0
    err = np.max(np.abs(r.y[0] - exact(r.t)))
    adaptive.append((r.nfev, err, abs(r.y[0, -1] - exact(T))))
    print(
        f"{rtol:7.0e} {r.nsteps:6d} {r.nfev:6d} {err:13.2e} "
        f"{err / rtol:13.2f} {wall:9.3f}"
    )

# %%
# The error falls in proportion to the tolerance ("tolerance proportionality"): ten
# times smaller ``rtol``, about ten times smaller error. But the tolerance is not the
# error: here the global error is a fraction of ``rtol``; on another problem it can be a
# multiple. What the solver controls is the error of each step, not the error at the
# end.

# %%
# Without an exact solution
# -------------------------
# For your own problem there is no ``exact``. Solve again with a ten times smaller
# tolerance: the difference of the two runs estimates the error of the first (its error
# is about ten times larger than the second's).
coarse = fode.solve(relax, (0.0, T), [1.0], 0.5, rtol=1e-5, atol=1e-8)
fine = fode.solve(relax, (0.0, T), [1.0], 0.5, rtol=1e-6, atol=1e-9)
estimate = abs(coarse.y[0, -1] - fine.y[0, -1])
print(f"y(T) at rtol 1e-5: estimated error {estimate:.2e}")
print(f"                   true error      {abs(coarse.y[0, -1] - exact(T)):.2e}")

# %%
# Fixed steps: work and error
# ---------------------------
# The same problem on uniform grids (``n_steps``), with the same method (``pece``). Work
# is counted in evaluations of ``fun``; the wall time depends on the machine, and a
# uniform grid's history sum is cheaper per step (FFT), so we print both (after one
# untimed run).
fode.solve(relax, (0.0, T), [1.0], 0.5, n_steps=64)
print(f"{'N':>6} {'nfev':>6} {'global error':>13} {'error at T':>11} {'wall [s]':>9}")
fixed = []
for n in [64, 256, 1024, 4096, 16384]:
    t0 = time.perf_counter()
    r = fode.solve(relax, (0.0, T), [1.0], 0.5, n_steps=n)
    wall = time.perf_counter() - t0
    err = np.max(np.abs(r.y[0] - exact(r.t)))
    fixed.append((r.nfev, err, abs(r.y[0, -1] - exact(T))))
    print(
        f"{n:6d} {r.nfev:6d} {err:13.2e} {abs(r.y[0, -1] - exact(T)):11.2e} {wall:9.3f}"
    )

# %%
# On a uniform grid the largest error sits in the first steps, where the square-root
# start is not resolved: the global error falls only about like :math:`1/N`. At the
# final time the error is much smaller and falls with order :math:`1 + \alpha = 1.5`.
# The adaptive run puts its small steps at the start and reaches a given global error
# with far fewer evaluations; per step it costs more (its history sum is not an FFT), so
# compare wall times too when ``fun`` is cheap, as here.
import matplotlib.pyplot as plt

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(8, 3.6), sharey=True)
for ax, k, title in ((ax1, 1, "largest error over the grid"), (ax2, 2, "error at T")):
    ax.loglog([a[0] for a in adaptive], [a[k] for a in adaptive], "o-", label="rtol")
    ax.loglog([f[0] for f in fixed], [f[k] for f in fixed], "s--", label="fixed N")
    ax.set_xlabel("evaluations of fun")
    ax.set_title(title, fontsize=10)
    ax.legend()
ax1.set_ylabel("error")
fig.tight_layout()

# %%
# What a tolerance means when the equation has memory
# ---------------------------------------------------
# The step controller keeps each step's *local* error (the error that step adds,
# estimated from the step itself) below the tolerance. The *global* error at time
# :math:`t` is the sum of all the local errors made before, each carried forward by the
# equation. For an ordinary differential equation like :math:`y' = -y`, an error made at
# time :math:`s` is damped by :math:`e^{-(t-s)}` and soon forgotten. A fractional
# equation's solution depends on its whole history through the kernel
# :math:`(t-s)^{\alpha-1}`: an error made early stays in the memory and decays only like
# a power of :math:`t`.
#
# Measure it: perturb the initial value by :math:`\delta` and follow the difference. The
# problem is linear, so the difference is exactly :math:`\delta\, E_\alpha(-t^\alpha)`:
# :math:`\delta e^{-t}` for :math:`\alpha = 1`,
# :math:`\delta\, \operatorname{erfcx}(\sqrt t)` for :math:`\alpha = 1/2`.
delta = 1e-3
t_long = 20.0
for alpha, carried in ((1.0, lambda t: np.exp(-t)), (0.5, exact)):
    base = fode.solve(relax, (0.0, t_long), [1.0], alpha, n_steps=4096)
    bumped = fode.solve(relax, (0.0, t_long), [1.0 + delta], alpha, n_steps=4096)
    left = abs(bumped.y[0, -1] - base.y[0, -1]) / delta
    print(
        f"alpha = {alpha}: at t = {t_long:g}, {left:.2e} of the initial error is left "
        f"(exact {carried(t_long):.2e})"
    )

# %%
# With memory, one early error of size :math:`\delta` still weighs about
# :math:`\delta / \sqrt{\pi t}` at time :math:`t`. This is why the start-up steps of a
# fractional problem matter for the whole run, why the adaptive solver takes them so
# small, and why you should judge a run by its global error (against an exact solution,
# or the two-tolerance estimate above), not by the tolerance you asked for.
