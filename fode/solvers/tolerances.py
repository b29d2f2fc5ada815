"""The one rule set for ``rtol``/``atol`` of every error-controlled run in fode.

Used by :func:`fode.solve` (adaptive runs), :meth:`fode.CaputoStepper.advance` and
:meth:`~fode.CaputoStepper.adaptive_step`, :func:`fode.contact.rebound` and
:func:`fode.scenes.simulate` (and through it a scene file's ``[simulation]`` table), so the
same tolerances are accepted or refused with the same message everywhere. The rules follow
``scipy.integrate.solve_ivp`` where they can:

* ``rtol`` is a real number with ``RTOL_MIN <= rtol < RTOL_MAX`` (``1e-12 <= rtol < 1``), or
  exactly 0 (pure absolute control, then every ``atol`` must be positive). ``rtol >= 1`` asks
  for no accuracy at all (``rtol = 2`` took two steps with a 5x error); ``rtol`` below 1e-12 is
  below what the history can carry (the exponential-sum kernel of the adaptive history is
  accurate to a relative 1e-12) and only costs time (``rtol = atol = 1e-300`` ran for minutes).
  solve_ivp warns and raises ``rtol`` to ``100 eps``; fode refuses instead, since the run that
  follows would not meet the tolerance asked for anyway.
* ``atol`` is a finite real number ``>= 0``, or one per component (shape ``(n,)``) where the
  face has a fixed set of components (a scene's components come and go with its contacts:
  there it is a scalar).
* With ``rtol = 0`` the absolute tolerance must also be resolvable: ``atol_i`` at least
  ``RTOL_MIN |y0_i|`` for the initial values the face knows (``y_scale``).
* Booleans and strings are refused, never read as numbers.

Every refusal is a :class:`ToleranceError` (a ``ValueError``) that names the parameter, the
value and the allowed range.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import numpy.typing as npt

__all__ = [
    "RTOL_MIN",
    "RTOL_MAX",
    "ToleranceError",
    "validate_tolerances",
    "validate_rtol",
    "MAX_ADAPTIVE_SPAN",
    "check_adaptive_span",
]

#: smallest nonzero ``rtol`` accepted (the adaptive history's kernel accuracy)
RTOL_MIN = 1e-12
#: ``rtol`` must be below this
RTOL_MAX = 1.0
#: longest ``t_end - t0`` of an adaptive run: the exponential-sum history represents lags up to
#: about 1e290 before its nodes' exponentials leave the double range
MAX_ADAPTIVE_SPAN = 1e250


class ToleranceError(ValueError):
    """An ``rtol``/``atol`` outside the rules of :mod:`fode.solvers.tolerances`."""


def validate_rtol(rtol: object) -> float:
    """``rtol`` as a float, by the rules of the module docstring (``ToleranceError`` if not)."""
    if rtol.__class__ is float and RTOL_MIN <= rtol < RTOL_MAX:  # type: ignore[operator]
        return rtol  # type: ignore[return-value]  # (the usual: the checks below pass it unchanged)
    allowed = f"0 or a number in [{RTOL_MIN:g}, {RTOL_MAX:g})"
    if isinstance(rtol, (bool, np.bool_)) or not isinstance(rtol, (numbers.Real, np.floating, np.integer)):
        raise ToleranceError(f"rtol must be {allowed}, got {rtol!r} of type {type(rtol).__name__}")
    r = float(rtol)
    if not math.isfinite(r) or r < 0 or r >= RTOL_MAX:
        raise ToleranceError(f"rtol must be {allowed}, got {rtol!r}")
    if 0 < r < RTOL_MIN:
        raise ToleranceError(
            f"rtol must be {allowed}, got {rtol!r}: below {RTOL_MIN:g} the history's accuracy "
            f"(relative {RTOL_MIN:g}) cannot meet it and the run only takes longer; use rtol = {RTOL_MIN:g}"
        )
    return r


def _atol_array(atol: object, n: int, per_component: bool) -> np.ndarray:
    if atol.__class__ is float and atol >= 0.0 and atol < math.inf:  # type: ignore[operator]
        return np.full(n, atol)  # (the usual scalar: the checks below pass it unchanged)
    shape = f" or an array of shape ({n},)" if per_component else ""
    allowed = f"a finite number >= 0{shape}"
    if isinstance(atol, (bool, np.bool_, str, bytes)) or atol is None:
        raise ToleranceError(f"atol must be {allowed}, got {atol!r}")
    try:
        arr = np.asarray(atol)
    except Exception:  # (ragged lists and other non-arrays)
        raise ToleranceError(f"atol must be {allowed}, got {atol!r}") from None
    if arr.dtype.kind not in "iuf":
        raise ToleranceError(f"atol must be {allowed}, got {atol!r}")
    if arr.ndim > 1 or (arr.ndim == 1 and (not per_component or arr.size != n)):
        raise ToleranceError(f"atol must be {allowed}, got an array of shape {arr.shape}")
    a = arr.astype(float)
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ToleranceError(f"atol must be {allowed}, got {np.asarray(atol).tolist()!r}")
    return np.broadcast_to(a, (n,)).copy()


def validate_tolerances(
    rtol: object,
    atol: npt.ArrayLike,
    n: int,
    *,
    y_scale: npt.ArrayLike | None = None,
    per_component: bool = True,
) -> tuple[float, np.ndarray]:
    """``(rtol, atol)`` as a float and an ``(n,)`` array, by the rules of the module docstring.

    Parameters
    ----------
    rtol, atol : the tolerances as the user gave them.
    n : number of components.
    y_scale : the initial values (shape ``(n,)``), for the check of a pure absolute tolerance.
    per_component : whether ``atol`` may be one value per component.

    Raises
    ------
    ToleranceError
        Naming the parameter, its value and the allowed range.

    Examples
    --------
    >>> from fode.solvers.tolerances import validate_tolerances
    >>> r, a = validate_tolerances(1e-6, [1e-9, 1e-3], 2)
    >>> r, a.tolist()
    (1e-06, [1e-09, 0.001])
    >>> validate_tolerances(2, 1e-9, 1)
    Traceback (most recent call last):
    ...
    fode.solvers.tolerances.ToleranceError: rtol must be 0 or a number in [1e-12, 1), got 2
    """
    r = validate_rtol(rtol)
    a = _atol_array(atol, n, per_component)
    if r == 0:
        if np.any(a == 0):
            zero = np.flatnonzero(a == 0).tolist() if a.size > 1 else []
            which = f" (component{'s' if len(zero) > 1 else ''} {', '.join(map(str, zero))})" if zero else ""
            raise ToleranceError(
                f"rtol and atol must not both be zero{which}: a zero tolerance cannot be met; "
                "give rtol > 0 or atol > 0"
            )
        if y_scale is not None:
            y = np.abs(np.broadcast_to(np.asarray(y_scale, dtype=float), (n,)))
            low = np.flatnonzero(a < RTOL_MIN * y)
            if low.size:
                i = int(low[0])
                raise ToleranceError(
                    f"atol = {a[i]:g} with rtol = 0 is below the relative floor {RTOL_MIN:g} of "
                    f"|y0| = {y[i]:g} (component {i}); give rtol >= {RTOL_MIN:g} or a larger atol"
                )
    return r, a


def check_adaptive_span(t0: float, t_end: float) -> None:
    """ValueError when ``t_end - t0`` is beyond :data:`MAX_ADAPTIVE_SPAN` (an adaptive run's
    exponential-sum history cannot represent such lags; rescale time)."""
    span = t_end - t0
    if not span <= MAX_ADAPTIVE_SPAN:
        raise ValueError(
            f"t_span: an adaptive run needs t_end - t0 <= {MAX_ADAPTIVE_SPAN:g} (its history "
            f"represents lags up to about 1e290), got t_span = ({t0:g}, {t_end:g}); "
            "rescale time, or give h or n_steps for a uniform grid"
        )
