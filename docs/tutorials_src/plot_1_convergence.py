"""
A convergence-order study of your own problem
=============================================

The empirical order of convergence (EOC) of a scheme is the slope of its error against
the step size on a log-log scale. With an exact solution the error is measured directly;
without one, fode measures the difference between successive refinements, whose EOC
tends to the same order. This tutorial does both, in Python and from the command line.
"""

# %%
# A problem with no closed form
# -----------------------------
# A fractionally damped pendulum-like relaxation, :math:`D^{0.5} y = -\sin y`,
# :math:`y(0) = 1` on :math:`[0, 1]`. Its solution behaves like :math:`1 - c\, t^{0.5}`
# near 0, so the product integration rules reach order :math:`1 + \alpha = 1.5` at
# :math:`T`, the rectangle rule 1.
import numpy as np

from fode.studies.convergence import convergence

problem = {
    "name": "sine-relaxation-a0.5",
    "fun": lambda t, y: -np.sin(y),
    "t_span": (0.0, 1.0),
    "y0": [1.0],
    "alpha": 0.5,
}
study = convergence(
    problem,
    methods=["pi-rect", "pece", "pi-trap"],
    n_steps=(64, 128, 256, 512, 1024, 2048),
)
print(study.summary_markdown())

# %%
# Every table says what it measured: here ``reference="successive"``, the distance
# :math:`|y_N - y_{2N}|` at :math:`T`. The same runs give a Richardson-extrapolated
# reference, or one much finer run (``reference="finest"``).
table = study.tables[1]
print(table.to_markdown())

# %%
# The same study with an exact solution
# -------------------------------------
# :math:`D^{0.5} y = -y` has
# :math:`y = E_{0.5}(-t^{0.5}) = e^t \operatorname{erfc}(\sqrt t)`. Given ``exact``,
# fode measures the true error, and the reference-free EOC next to it shows the two
# agree.
from scipy.special import erfcx

relaxation = {
    "name": "relaxation-a0.5",
    "fun": lambda t, y: -y,
    "t_span": (0.0, 1.0),
    "y0": [1.0],
    "alpha": 0.5,
    "exact": lambda t: erfcx(np.sqrt(t)),
}
both = convergence(
    relaxation,
    methods=["pece"],
    reference=["exact", "successive"],
    n_steps=(64, 128, 256, 512, 1024, 2048),
)
print(both.summary_markdown())

# %%
# A plot
# ------
import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(6, 4))
for t in study.tables:
    ax.loglog(t.n_steps, t.errors, "o-", label=f"{t.method} (successive)")
ax.set_xlabel("steps N")
ax.set_ylabel(r"$|y_N - y_{2N}|$ at $T$")
ax.set_title(r"$D^{0.5} y = -\sin y$: reference-free convergence")
ax.legend()
ax.grid(True, which="both", alpha=0.3)
fig.tight_layout()

# %%
# From the command line
# ---------------------
# Put the problem in a file with a function returning the same dictionary (the
# repository's ``examples/my_problem.py`` is one to copy) and run
#
# .. code-block:: console
#
#    fode convergence my_problem.py:problem --methods pi-rect,pece,pi-trap,flmm-trap
#
# It prints the EOC tables and writes a CSV, a PNG and a Markdown file into
# ``fode-convergence/``. ``--reference exact,successive`` compares the modes where an
# exact solution is given.
