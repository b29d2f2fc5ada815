"""
A single-contact rebound analysis
=================================

A bead of mass :math:`m` hits a plate at speed :math:`v`. For each contact law fode
solves the contact from the onset to the release, locating both as events, and reports
the coefficient of restitution, the contact time and the peak overlap. For the
fractional law the exact Mittag-Leffler solution gives an independent reference.
"""

# %%
# The laws, with the paper's parameters
# -------------------------------------
# :math:`k = 5000` N/m, :math:`c = 0.4` kg/s, :math:`m = 4.2` g, :math:`v = 0.2` m/s
# (paper Figs. 3-4). The linear law gets its :math:`k, c`; the fractional law the same
# two coefficients and an order.
from fode.contact import Fractional, LinearSpringDashpot, WaltonBraun, rebound
from fode.contact.analytic import analytic_rebound

m, v = 0.0042, 0.2
laws = {
    "linear (Eq. 7)": LinearSpringDashpot(k=5000.0, c=0.4),
    "Walton-Braun (Eq. 9)": WaltonBraun(k=5000.0, k_unload=5000.0 / 0.8**2),
    "fractional a=0.1 (Eq. 10)": Fractional(k=5000.0, c=0.4, alpha=0.1),
    "fractional a=0.3 (Eq. 10)": Fractional(k=5000.0, c=0.4, alpha=0.3),
}
for name, law in laws.items():
    r = rebound(law, mass=m, velocity=v)
    print(
        f"{name:28s} e = {r.restitution:.6f}  t_c = {r.contact_time * 1e3:.4f} ms  "
        f"peak overlap = {r.max_overlap * 1e6:.2f} um"
    )

# %%
# The analytic reference
# ----------------------
# Without load the fractional contact is :math:`m \ddot z + K D^a z = 0` with
# :math:`K = c^a k^{1-a}`, solved by :math:`z(s) = v s E_{2-a,2}(-\lambda s^{2-a})`. Its
# restitution depends on the order alone.
law = Fractional(k=5000.0, c=0.4, alpha=0.3)
num = rebound(law, mass=m, velocity=v)
ref = analytic_rebound(law, m, v)
print(
    f"restitution: numerical {num.restitution:.9f}, "
    f"Mittag-Leffler {ref.restitution:.9f}"
)
print(
    f"contact time: numerical {num.contact_time:.9e} s, "
    f"Mittag-Leffler {ref.contact_time:.9e} s"
)

# %%
# Restitution against the order, and the critical order
# -----------------------------------------------------
# Above a critical order (about 0.40 without load) the overlap never returns to zero:
# the contact does not release, the cohesion of the paper.
import matplotlib.pyplot as plt
import numpy as np

alphas = np.linspace(0.0, 0.42, 12)
e_num, e_ref = [], []
for a in alphas:
    lw = Fractional(k=5000.0, c=0.4, alpha=float(a))
    r = rebound(lw, mass=m, velocity=v)
    e_num.append(r.restitution if r.released else np.nan)
    e_ref.append(analytic_rebound(lw, m, v).restitution)
fig, ax = plt.subplots(figsize=(6, 4))
ax.plot(alphas, e_ref, "-", color="0.6", lw=3, label="Mittag-Leffler (exact)")
ax.plot(alphas, e_num, "o", ms=4, label="fode.contact.rebound")
ax.set_xlabel(r"order $\alpha$")
ax.set_ylabel("coefficient of restitution e")
ax.set_title(r"Fractional law, no load: $e$ depends on $\alpha$ alone")
ax.legend()
ax.grid(True, alpha=0.3)
fig.tight_layout()

# %%
# Release criteria
# ----------------
# ``release="overlap"`` (the paper's) ends the contact when the overlap returns to zero;
# the fractional force is then already attractive. ``release="force"`` ends it when the
# force returns to zero.
for release in ("overlap", "force"):
    r = rebound(
        Fractional(k=5000.0, c=0.4, alpha=0.3), mass=m, velocity=v, release=release
    )
    print(
        f"release={release!r:10s} e = {r.restitution:.6f}, "
        f"t_c = {r.contact_time * 1e3:.4f} ms"
    )
