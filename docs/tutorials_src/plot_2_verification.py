"""
Verifying a solver against Mittag-Leffler solutions
====================================================

Every solver in fode is checked against exact solutions written with Mittag-Leffler
functions and evaluated in high-precision arithmetic (mpmath), never with fode's own
float64 code. This tutorial does the same checks by hand, then on a problem of your own.
"""

# %%
# The Mittag-Leffler function
# ---------------------------
# :func:`fode.mittag_leffler` evaluates :math:`E_{a,b}(x)` in float64 (Garrappa's
# contour integral where the power series cancels).
# :func:`fode.verification.reference.mittag_leffler_ref` is the independent mpmath
# reference. On the negative real axis the function decays like :math:`1/|x|`, so
# compare *relative* errors.
import numpy as np

import fode
from fode.verification.reference import mittag_leffler_ref

x = -np.logspace(-2, 2, 9)
for a, b in [(0.5, 1.0), (0.5, 0.5), (1.5, 2.0)]:
    mine = fode.mittag_leffler(x, a, b)
    ref = mittag_leffler_ref(x, a, b, dps=40)
    rel = np.max(np.abs(mine - ref) / np.abs(ref))
    print(f"E_{{{a},{b}}} on [-100, -0.01]: max relative error {rel:.1e}")

# %%
# A relaxation equation and its exact solution
# --------------------------------------------
# :math:`D^a y = -y`, :math:`y(0) = 1` has the solution :math:`y(t) = E_a(-t^a)`, which
# behaves like :math:`1 - t^a/\Gamma(1+a)` near 0: the non-smooth start that limits the
# product integration rules to order :math:`1 + a` at :math:`T`.
a = 0.5
exact_T = float(mittag_leffler_ref(np.array([-1.0]), a, 1.0, dps=40)[0])
res = fode.solve(lambda t, y: -y, (0.0, 1.0), [1.0], a, n_steps=1024, method="pece")
print(
    f"pece, N = 1024: y(1) = {res.y[0, -1]:.12f}, exact {exact_T:.12f}, "
    f"error {abs(res.y[0, -1] - exact_T):.2e}"
)

# %%
# Empirical order of convergence
# ------------------------------
# :func:`fode.studies.convergence` solves on a sequence of grids and tabulates the error
# and the empirical order (EOC) between successive grids. For this problem the theory
# says 1 for ``pi-rect``, :math:`1 + a = 1.5` for ``pece`` and ``pi-trap``, and 2 for
# the convolution quadrature ``flmm-trap`` whose starting weights absorb the
# :math:`t^{ka}` terms.
import matplotlib.pyplot as plt

from fode.studies import convergence

steps = (64, 128, 256, 512, 1024)
fig, ax = plt.subplots(figsize=(6, 4))
for method in ("pi-rect", "pece", "pi-trap", "flmm-trap"):
    table = convergence(
        lambda t, y: -y,
        (0.0, 1.0),
        [1.0],
        a,
        np.array([exact_T]),
        method=method,
        n_steps=steps,
    )
    print(f"{method:10s} EOC", np.round(table.eoc[1:], 2))
    ax.loglog(table.n_steps, table.errors, "o-", label=method)
ax.set_xlabel("steps N")
ax.set_ylabel(r"$|y_N - y(1)|$")
ax.set_title(r"$D^{0.5} y = -y$: error at $T = 1$ against the mpmath solution")
ax.legend()
ax.grid(True, which="both", alpha=0.3)
fig.tight_layout()

# %%
# The exact-solution catalogue
# ----------------------------
# :mod:`fode.verification.exact` holds the problems the test suite uses, each with its
# exact solution and the order every method should reach. ``fode verify`` runs all of
# them.
from fode.verification.exact import catalogue

for problem in catalogue()[:6]:
    print(
        f"{problem.name:32s} alpha = {problem.alpha}  expected pece order "
        f"{problem.expected_order.get('pece', float('nan')):.2f}"
    )

# %%
# Your own problem
# ----------------
# Suppose you know the exact solution of your problem: :math:`D^{0.7} y = -2 y + 1`,
# :math:`y(0) = 0`, solved by :math:`y = (1 - E_{0.7}(-2 t^{0.7}))/2`. Check the exact
# solution independently first (:func:`fode.verification.exact.volterra_residual`
# integrates the Volterra form with mpmath quadrature), then measure the orders.
import mpmath as mp

from fode.verification.exact import Problem, volterra_residual
from fode.verification.reference import mittag_leffler_mp

mine = Problem(
    name="my forced relaxation",
    fun=lambda t, y: -2.0 * y + 1.0,
    t_span=(0.0, 1.0),
    y0=np.array([0.0]),
    alpha=0.7,
    exact_point=lambda t: [
        (1 - mittag_leffler_mp(-2 * t ** mp.mpf("0.7"), 0.7, 1)) / 2
    ],
    expected_order={"pece": 1.7, "pi-trap": 1.7},
    note="solution ~ t^0.7 at 0",
)
print(
    "Volterra residual of the exact solution:",
    f"{volterra_residual(mine, [0.25, 0.5, 1.0]):.1e}",
)
for method, expected in mine.expected_order.items():
    table = convergence(
        mine.fun,
        mine.t_span,
        mine.y0,
        mine.alpha,
        mine.exact,
        method=method,
        n_steps=(128, 256, 512, 1024),
    )
    print(f"{method:8s} EOC {table.eoc[-1]:.2f} (theory {expected})")
