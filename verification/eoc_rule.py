r"""The EOC rule of ``fode verify``: which errors are judged and which orders are accepted.

Near ``T`` the error of a method of order ``p`` expands as

.. math:: e(h) = C_p h^p + C_q h^q + \dots, \qquad q > p,

and the EOC between ``h`` and ``h/2`` is :math:`p + \log_2\frac{1 + r h^{q-p}}{1 + r (h/2)^{q-p}}`,
:math:`r = C_q / C_p`. With ``r > 0`` the EOC approaches ``p`` from above (pre-asymptotic
superconvergence), with ``r < 0`` from below; when ``|r| h^{q-p}`` is near 1 the two terms cancel,
the error changes sign at some ``h`` and the local EOC there takes any value. For fractional
problems ``q - p`` is often a fraction of the order (``q = p + a``), so the terms separate
slowly and the pre-asymptotic range covers every grid above rounding.

The rule:

* **Floor.** Errors at most :data:`ERROR_FLOOR` ``* max(1, |y(T)|)`` are not judged: the
  accumulated rounding of ``N = 8192`` steps is about ``N eps = 9e-13``.
* **Judged EOC.** The EOC between the two finest grids whose errors are above the floor (fewer
  than two such grids: the row fails, there is nothing to judge).
* **Band.** ``theory - LOWER_BAND <= EOC <= theory + UPPER_BAND[method]``. The upper band is
  wider than the lower one where a method's next error term has the same sign as its leading
  one on the catalogue, so its EOC reaches theory from above: :data:`UPPER_BAND`.
* **Cancellation exemption.** A problem may state, per method, that the two leading error terms
  of that method have opposite signs and cancel inside the studied range (the signed error
  changes sign at or near the finest grids). There the local EOC is no estimate of the order,
  and the row is judged instead by the *grid-average* EOC between the coarsest and the finest
  grid above the floor, :math:`\log(e_\mathrm{first}/e_\mathrm{last}) / \log(N_\mathrm{last}/N_\mathrm{first})`,
  which must be at least ``theory - LOWER_BAND`` (a lost order still fails it). No upper band
  applies: before a crossing the error falls faster than any power.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

__all__ = ["ERROR_FLOOR", "LOWER_BAND", "UPPER_BAND", "DEFAULT_UPPER_BAND", "upper_band", "judge_eoc"]

#: errors at most this times ``max(1, |y(T)|)`` are at rounding level and are not judged
ERROR_FLOOR = 1e-12
#: an EOC more than this below theory fails
LOWER_BAND = 0.1
#: per method, how far above theory an EOC may be (pre-asymptotic superconvergence: the next
#: error term has the sign of the leading one). PECE approaches ``1 + a`` from above on the
#: relaxation problems at small ``a``, whose next terms are only ``h^a`` apart; the FLMMs'
#: next terms ``h^(2+a)`` and ``h^(1 + gamma*)`` (``gamma*`` the smallest exponent of the
#: solution left out of the starting weights) are as close; the measured EOCs are in the
#: report
UPPER_BAND: dict[str, float] = {
    "pi-rect": 0.1,
    "pece": 0.2,
    "pi-trap": 0.1,
    "flmm-trap": 0.3,
    "flmm-bdf2": 0.3,
}
#: upper band of a method not listed in :data:`UPPER_BAND`
DEFAULT_UPPER_BAND = 0.1


def upper_band(method: str) -> float:
    """How far above theory the EOC of ``method`` may be (:data:`UPPER_BAND`)."""
    return UPPER_BAND.get(method, DEFAULT_UPPER_BAND)


def judge_eoc(
    n_steps: Sequence[int],
    errors: Sequence[float],
    expected: float,
    method: str,
    *,
    scale: float = 1.0,
    exemption: str | None = None,
    upper: float | None = None,
) -> dict[str, Any]:
    """Judge one convergence row by the rule of this module.

    Parameters
    ----------
    n_steps, errors : sequence
        Step counts (increasing) and the errors at ``T`` of one method on one problem.
    expected : float
        The theoretical order.
    method : str
        The method (selects :data:`UPPER_BAND`).
    scale : float, optional
        ``|y(T)|`` (the floor is ``ERROR_FLOOR * max(1, scale)``).
    exemption : str, optional
        The problem's stated reason for judging this method by the grid-average EOC.
    upper : float, optional
        An upper band that replaces the method's (a problem's own, stated reason).

    Returns
    -------
    dict
        ``floor``, ``judged`` (indices of the grids above the floor), ``eoc`` (the judged EOC,
        None where fewer than two grids are above the floor), ``rule`` (``"finest pair"`` or
        ``"grid average"``), ``band`` (``[low, high]``, ``high`` None without an upper band),
        ``exemption`` and ``passed``.

    Examples
    --------
    The last error is below the floor, so the EOC is taken from the two before it:

    >>> r = judge_eoc([64, 128, 256, 512], [1.6e-8, 4e-9, 1e-9, 3e-13], 2.0, "flmm-trap")
    >>> print(r["judged"], f"{r['eoc']:.2f}", r["passed"], r["floor"])
    [0, 1, 2] 2.00 True 1e-12
    """
    floor = ERROR_FLOOR * max(1.0, float(scale))
    judged = [i for i, e in enumerate(errors) if e is not None and math.isfinite(e) and e > floor]
    low = float(expected) - LOWER_BAND
    high: float | None = float(expected) + (upper_band(method) if upper is None else float(upper))
    eoc: float | None = None
    if exemption is not None:
        rule, high = "grid average", None
        if len(judged) >= 2:
            i, j = judged[0], judged[-1]
            eoc = math.log(errors[i] / errors[j]) / math.log(n_steps[j] / n_steps[i])
    else:
        rule = "finest pair"
        if len(judged) >= 2:
            i, j = judged[-2], judged[-1]
            eoc = math.log(errors[i] / errors[j]) / math.log(n_steps[j] / n_steps[i])
    passed = eoc is not None and math.isfinite(eoc) and low <= eoc and (high is None or eoc <= high)
    return {
        "floor": floor,
        "judged": judged,
        "eoc": eoc,
        "rule": rule,
        "band": [low, high],
        "exemption": exemption,
        "passed": bool(passed),
    }
