"""Parameter checks shared by the contact laws and their analytic references.

Each returns the validated value or raises ValueError naming the parameter and its allowed
range. A module of its own so that :mod:`fode.contact.laws` and :mod:`fode.contact.analytic`
both use it without importing each other.
"""

from __future__ import annotations

import math

__all__ = ["RELEASE_CRITERIA", "check_positive", "check_release", "check_alpha"]

#: release criteria: the overlap returns to zero, or the normal force reaches zero
RELEASE_CRITERIA = ("overlap", "force")


def check_positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, or raise ValueError naming ``name`` and the allowed range."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        rng = "[0, inf)" if allow_zero else "(0, inf)"
        raise ValueError(f"{name} must be finite and in {rng}, got {value!r}")
    return v


def check_release(release: str) -> str:
    """Validate a release criterion name ('overlap' or 'force')."""
    if release not in RELEASE_CRITERIA:
        raise ValueError(f"release must be one of {RELEASE_CRITERIA}, got {release!r}")
    return release


def check_alpha(alpha: float, name: str = "alpha") -> float:
    """Validate a fractional order in [0, 1]."""
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number in [0, 1], got {alpha!r}") from None
    if not (0.0 <= a <= 1.0):  # also rejects NaN
        raise ValueError(f"{name} must be in [0, 1], got {alpha!r}")
    return a
