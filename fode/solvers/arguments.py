"""Strict reading of numeric arguments: booleans, strings and complex values never become numbers.

``float(True)`` is 1.0 and ``float("0.1")`` is 0.1, so a plain conversion accepts ``h = True``
(one step) or ``alpha = "0.8"`` without a word. These helpers refuse them with a
``ValueError`` that names the parameter and what it must be.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

__all__ = ["real_number", "whole_number", "real_array"]


def _is_real(value: Any) -> bool:
    return isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(
        value, (bool, np.bool_)
    )


def real_number(value: Any, name: str, allowed: str = "a real number") -> float:
    """``value`` as a float when it is a real number (not a bool, string or complex).

    Examples
    --------
    >>> real_number(0.5, "h")
    0.5
    >>> real_number(True, "h", "a positive finite number")
    Traceback (most recent call last):
    ...
    ValueError: h must be a positive finite number, got True of type bool
    """
    if value.__class__ is float or value.__class__ is int:  # (the usual: no ABC checks; bool is not int)
        return float(value)
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf":
        value = value.item()
    if not _is_real(value):
        raise ValueError(f"{name} must be {allowed}, got {value!r} of type {type(value).__name__}")
    return float(value)


def whole_number(value: Any, name: str, allowed: str = "an integer") -> int:
    """``value`` as an int when it is an integer (or a float with an integral, finite value)."""
    v = real_number(value, name, allowed)
    if not math.isfinite(v) or v != int(v):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return int(v)


def real_array(value: Any, name: str, allowed: str = "real numbers") -> np.ndarray:
    """``value`` as a float array when it holds real numbers only (no bools, strings, complex
    values or ragged nesting)."""
    if isinstance(value, (str, bytes, dict, set)) or value is None:
        raise ValueError(f"{name} must be {allowed}, got {value!r} of type {type(value).__name__}")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be {allowed} (a regular array, not a ragged list), got {value!r}"
        ) from None
    if arr.dtype.kind not in "iuf":
        what = {"b": "booleans", "c": "complex values", "U": "strings", "S": "strings", "O": "objects"}
        kind = what.get(arr.dtype.kind, f"dtype {arr.dtype}")
        raise ValueError(f"{name} must be {allowed}, got {kind}: {value!r}"[:300])
    return arr.astype(float)
