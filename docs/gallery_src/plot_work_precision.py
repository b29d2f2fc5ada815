"""
Work-precision: error against cost for every method
===================================================

Error at :math:`T` against wall time for each method on :math:`D^{0.5} y = -y`,
:math:`y(0) = 1` on :math:`[0, 1]`, whose solution
:math:`E_{0.5}(-t^{0.5}) = e^t \\operatorname{erfc}(\\sqrt t)` is known in closed form,
on uniform grids and, for the product-integration rules, with error control (``rtol``).
``fode bench`` and ``fode report`` print the full study (more problems, the max-norm
error, pycaputo beside fode where it is installed).
"""

import time

import matplotlib.pyplot as plt
import numpy as np
from scipy.special import erfcx

import fode

exact_T = float(erfcx(1.0))


def timed(repeats=3, **kwargs):
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        res = fode.solve(lambda t, y: -y, (0.0, 1.0), [1.0], 0.5, **kwargs)
        best = min(best, time.perf_counter() - start)
    return best, abs(res.y[0, -1] - exact_T), res.nsteps


fig, ax = plt.subplots(figsize=(7, 4.5))
for method, marker in [
    ("pi-rect", "v"),
    ("pece", "o"),
    ("pi-trap", "s"),
    ("flmm-trap", "D"),
]:
    pts = [timed(method=method, n_steps=n) for n in (64, 256, 1024, 4096)]
    ax.loglog(
        [p[0] for p in pts],
        [p[1] for p in pts],
        marker + "-",
        label=f"{method}, uniform N",
    )
for method, marker in [("pece", "o"), ("pi-trap", "s")]:
    pts = [
        timed(1, method=method, rtol=r, atol=r * 1e-3) for r in (1e-3, 1e-4, 1e-5, 1e-6)
    ]
    ax.loglog(
        [p[0] for p in pts],
        [p[1] for p in pts],
        marker + "--",
        mfc="none",
        label=f"{method}, adaptive rtol 1e-3..1e-6",
    )
    for (t, e, n), r in zip(pts, (1e-3, 1e-4, 1e-5, 1e-6), strict=False):
        print(
            f"{method:8s} rtol = {r:.0e}: {n:5d} steps, error at T {e:.2e}, "
            f"{t * 1e3:.1f} ms"
        )
ax.set_xlabel("wall time [s] (uniform: best of 3; adaptive: one run)")
ax.set_ylabel(r"error at $T$, $|y_N - y(1)|$")
ax.set_title(r"$D^{0.5} y = -y$ on [0, 1]: work-precision")
ax.grid(True, which="both", alpha=0.3)
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
fig.tight_layout()
