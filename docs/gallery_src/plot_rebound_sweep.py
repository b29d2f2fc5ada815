"""
Restitution against the fractional order
========================================

The coefficient of restitution and the contact time of the fractional law against its
order, numerical against the exact Mittag-Leffler solution, for both release criteria,
and the critical order above which the contact never releases.

Full figure: ``python examples/rebound_sweep.py``; here 7 orders and 1000 steps per
contact.
"""

from _gallery_support import run_example

run_example("rebound_sweep.py", "--count", "7", "--steps", "1000")
