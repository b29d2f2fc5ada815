"""
A multiparticle scene from a TOML file
======================================

A scene is particles, plates, gravity and one contact law per pair type. Contacts are
normal and central (paper Eq. 2): no friction, no rotation. This tutorial writes a small
scene file, simulates it, and reads the trajectories, the contacts and the energy
balance.
"""

# %%
# The scene file
# --------------
# Three beads above a plate under gravity, the fractional law of the paper (Eq. 10)
# between the beads and for the plate. Every key of the format is listed in
# :mod:`fode.scenes.toml_io`; ``fode run scene.toml`` runs the same file from the
# command line.
import tempfile
from pathlib import Path

SCENE = """
name = "three beads on a plate"
gravity = [-9.81]

[simulation]
t_end = 0.2

[laws.particle]
type = "fractional"
k = 5000.0
c = 0.4
alpha = 0.1

[laws.plate]
type = "fractional"
k = 5000.0
c = 0.4
alpha = 0.1

[[plates]]
name = "floor"
point = [0.0]
normal = [1.0]

[[particles]]
name = "bottom"
position = [0.015]
velocity = [-0.2]
radius = 0.01
mass = 0.0042

[[particles]]
name = "middle"
position = [0.0355]
velocity = [-0.2]
radius = 0.01
mass = 0.0042

[[particles]]
name = "top"
position = [0.056]
velocity = [-0.2]
radius = 0.01
mass = 0.0042
"""
path = Path(tempfile.mkdtemp()) / "three_beads.toml"
path.write_text(SCENE)
print(f"wrote {path.name}")

# %%
# Read and simulate
# -----------------
# :func:`fode.scenes.read_scene` checks every entry; the file's ``[simulation]``
# table comes with the scene as ``scene.settings``. :func:`fode.scenes.simulate`
# integrates the equations of motion to the file's ``t_end`` with its settings
# (arguments override them: ``simulate(scene, 0.05)``), every contact onset and
# release located as an event, exactly as ``fode run`` does. A fractional contact's
# memory starts at its own onset and is dropped at its release.
from fode.scenes import read_scene, simulate

scene = read_scene(path)
print(scene.settings)
res = simulate(scene)
print(res.status, res.message)
print(f"{len(res.t)} recorded times, {res.nsteps} steps, {len(res.contacts)} contacts")

# %%
# The contacts
# ------------
# Each contact interval records its onset and release, the peak overlap and the work of
# its force; ``res.contact_rows()`` names each contact by its bodies' names, as
# ``fode run`` does.
for row in res.contact_rows()[:8]:
    t_off = "active" if row["t_off"] is None else f"{row['t_off']:.4f} s"
    print(
        f"{row['pair']:<14} {row['t_on']:.4f} s to {t_off}, "
        f"peak overlap {row['max_overlap'] * 1e3:.3f} mm, "
        f"W - E_el {row['absorbed']:.2e} J"
    )

# %%
# Trajectories
# ------------
# ``res.x`` has shape ``(len(t), n_particles, dim)``. The dashed line is the lowest
# possible centre of the bottom bead (one radius above the plate).
import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(6.5, 4))
for i, p in enumerate(scene.particles):
    ax.plot(res.t, res.x[:, i, 0] * 1e3, label=p.name or f"bead {i + 1}")
ax.axhline(scene.particles[0].radius * 1e3, ls="--", color="0.4", lw=1, label="x = r")
ax.axhline(0.0, color="k", lw=2, label="plate")
ax.set_xlabel("time t [s]")
ax.set_ylabel("centre height x [mm]")
ax.set_title(r"Three beads on a plate, fractional law $\alpha = 0.1$")
ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
fig.tight_layout()

# %%
# Energy balance
# --------------
# Kinetic plus gravitational plus stored elastic energy, plus the work the contact
# forces absorbed (``W - E_el``), is conserved up to the integration error: the residual
# measures the run's accuracy. ``res.summary()`` is the summary ``fode run`` prints. It
# splits the absorbed work into the energy dissipated (contacts that have released) and
# the work of the fractional contacts still active, which also holds the energy stored
# in their memory.
s = res.summary()
print(f"energy-balance residual {s['residual_relative']:.2e} of the energy scale")
print(f"dissipated by the contacts: {s['dissipated']:.3e} J")
print(f"work of the active fractional contacts: {s['work_active_fractional']:.3e} J")
