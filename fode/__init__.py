"""fode: fractional differential equations for particle contacts.

Caputo solvers (product integration, fractional Adams-Bashforth-Moulton, FLMM),
Mittag-Leffler functions, the fractional contact law of Leszczynski
(``P = c^a k^(1-a) D^a z``) beside the classical laws, and multiparticle scenes.
"""
from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__", "solve", "mittag_leffler", "mittag_leffler_derivative", "CaputoStepper"]


def __getattr__(name: str):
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
