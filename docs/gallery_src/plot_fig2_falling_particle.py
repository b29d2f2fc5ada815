"""
Fig. 2: a particle dropped on a plate
=====================================

The linear law (paper Eq. 14) against the fractional law (Eq. 15) for a bead falling
under gravity onto a plate, and whether the fractional order can be identified from the
trajectory.

Full figure: ``python examples/fig2_falling_particle.py``; here with ``--quick``.
"""

from _gallery_support import run_example

run_example("fig2_falling_particle.py", "--quick")
