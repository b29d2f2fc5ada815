"""
Figs. 3 and 4: four beads stacked over a plate
==============================================

Four beads fall onto a plate under gravity, with gaps of 0.5 mm between the beads (Fig.
3) or touching (Fig. 4), for a low and a high fractional order. At the high order the
contacts bond (cohesion) and the stack creeps into the plate.

Full figure: ``python examples/fig3_4_stack.py`` (orders 0.01, 0.3, 0.6, 0.9 over 0.25
s); here two orders over 0.15 s.
"""

from _gallery_support import run_example

run_example("fig3_4_stack.py", "--alphas", "0.01,0.9", "--t-end", "0.15")
