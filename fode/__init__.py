r"""fode: fractional differential equations for particle contacts.

Caputo solvers (product integration, fractional Adams-Bashforth-Moulton, FLMM),
Mittag-Leffler functions, the fractional contact law of Leszczynski
(:math:`P = c^a k^{1-a} D^a z`) beside the classical laws, and multiparticle scenes.

The top-level names are imported lazily (``fode --help`` stays fast):

* :func:`fode.solve` -- solve :math:`D^\alpha y = f(t, y)` on a uniform grid
  (``fode.solvers.solve``);
* :class:`fode.CaputoStepper` -- the same methods step by step (``fode.solvers.stepper``);
* :func:`fode.mittag_leffler`, :func:`fode.mittag_leffler_derivative` --
  :math:`E^{\gamma}_{\alpha,\beta}(z)` and its derivatives (:mod:`fode.special.mittag_leffler`).

Subpackages: ``fode.solvers``, ``fode.special``, ``fode.contact``, ``fode.scenes``,
:mod:`fode.studies` (convergence and work-precision studies) and :mod:`fode.verification`
(mpmath references, exact solutions, sympy checks).

Examples
--------
>>> import fode
>>> print(f"{fode.mittag_leffler(-1.0, 2.0):.12f}")  # E_2(-1) = cos(1)
0.540302305868
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names __getattr__ below imports lazily, for the type checker
    from fode.solvers.solve import solve
    from fode.solvers.stepper import CaputoStepper
    from fode.special.mittag_leffler import mittag_leffler, mittag_leffler_derivative

__version__ = "0.1.0"

__all__ = ["__version__", "solve", "mittag_leffler", "mittag_leffler_derivative", "CaputoStepper"]


def __getattr__(name: str) -> Any:
    # Lazy imports keep `fode --help` fast and let sub-packages import each other freely.
    if name == "solve":
        from fode.solvers.solve import solve

        return solve
    if name == "CaputoStepper":
        from fode.solvers.stepper import CaputoStepper

        return CaputoStepper
    if name in ("mittag_leffler", "mittag_leffler_derivative"):
        from fode.special import mittag_leffler as _ml

        return getattr(_ml, name)
    raise AttributeError(f"module 'fode' has no attribute {name!r}")
