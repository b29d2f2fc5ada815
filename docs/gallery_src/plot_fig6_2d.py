"""
Fig. 6: four discs in two dimensions
====================================

The largest disc moves onto three discs at rest. At low orders only binary contacts
occur; at high orders discs move as one body for a while (thick lines).

Full figure: ``python examples/fig6_2d.py`` (orders 0.01, 0.3, 0.6, 0.9); here two
orders.
"""

from _gallery_support import run_example

run_example("fig6_2d.py", "--alphas", "0.01,0.9")
