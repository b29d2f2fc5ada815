"""
Fig. 5: an order that depends on the impact
===========================================

Three beads under gravity; each contact's order is chosen at its onset from the impact
velocity (0.45 below 0.5 m/s, 0.05 above). The first pair bonds; the third bead's faster
impact switches the cluster's order and breaks the bond.

Command: ``python examples/fig5_switching_order.py`` (the full figure; it is short).
"""

from _gallery_support import run_example

run_example("fig5_switching_order.py")
