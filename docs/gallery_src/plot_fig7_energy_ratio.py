"""
Fig. 7: energy ratio of a column hitting a plate
================================================

The final over initial kinetic energy of a column of np touching beads hitting a plate,
for the linear, Kuwabara-Kono, Walton-Braun and fractional laws against the event-driven
(hard-sphere) reference, and the fractional law with the order fitted to the
event-driven curve.

Full figure: ``python examples/fig7_energy_ratio.py``; here np up to 6 and a coarser
step.
"""

from _gallery_support import run_example

run_example(
    "fig7_energy_ratio.py",
    "--nps",
    "1,2,3,4,6",
    "--match-nps",
    "1,2,3",
    "--force-nps",
    "",
    "--steps-per-contact",
    "30",
)
