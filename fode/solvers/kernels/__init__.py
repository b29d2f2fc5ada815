"""Compiled step kernels: the optional ``fast`` extra (numba).

The uniform-grid time loops of every fixed-step method, one component or a system
(:mod:`.pirect`, :mod:`.pece`, and :mod:`.implicit` with the Newton iterations of :mod:`.pitrap`
and :mod:`.flmm`) and the sum-of-exponentials absorb of one interval (:mod:`.soe`,
for the adaptive loop), written once
in the numba-compatible subset of Python. :class:`Kernel` runs that source as plain Python
(``kernel.py``, the reference the compiled version is tested against) or compiled by
``numba.njit(cache=True)`` on first use (calling the kernel).

When fode uses them (:func:`compiled_rhs`): ``pip install '.[fast]'`` installs numba; a
``fun`` compiled by ``numba.njit`` that returns a float64 array of the shape of ``y`` is then
called inside the compiled loop (no Python per step). A plain Python ``fun``, a run with events,
or ``FODE_NO_NUMBA=1`` in the environment take the pure-numpy path of the schemes, unchanged.
numba is never imported by fode itself: only a ``fun`` that is already a numba function
selects these kernels.
"""

from __future__ import annotations

from .implicit import implicit_advance
from .jit import NO_NUMBA_VARIABLE, Kernel, compiled_rhs, numba_enabled
from .pece import pece_advance
from .pirect import pirect_advance
from .soe import soe_absorb

__all__ = [
    "Kernel",
    "NO_NUMBA_VARIABLE",
    "compiled_rhs",
    "numba_enabled",
    "pece_advance",
    "implicit_advance",
    "pirect_advance",
    "soe_absorb",
]
