"""
A cohesive packing settling
===========================

Beads with the fractional contact law fall onto the floor of their box, below the
critical order (contacts rebound) and above it (contacts stick where they first
touch): packing height, mean coordination number and the energy balance against time.

Full figure: ``python examples/agglomerate.py`` (200 discs, 60 ms); here 20 discs
for 20 ms, the fall and the first impacts only.
"""

from _gallery_support import run_example

run_example("agglomerate.py", "--n", "20", "--t-end", "0.02", "--frames", "60")
