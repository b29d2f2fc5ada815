"""The integration schemes of fode, one file each, behind one small protocol (:mod:`.base`).

* :mod:`.pi_rect` -- ``pi-rect``, the explicit product rectangle rule;
* :mod:`.pece` -- ``pece``, the fractional Adams-Bashforth-Moulton predictor-corrector;
* :mod:`.pi_trap` -- ``pi-trap``, the implicit product trapezoid rule;
* :mod:`.flmm` -- ``flmm-trap`` and ``flmm-bdf2``, convolution quadratures with starting weights.

Each module holds its scheme's formula once (``rectangle_value``, ``correct``,
``trapezoid_stage``), called by the uniform driver (:mod:`..drive`) and by
:class:`fode.CaputoStepper`. A step of any length (the stepper, the adaptive loop) is the
scheme's non-uniform stage (``rectangle_value``, ``pece_stage``, ``trapezoid_stage``) and its
local error estimate (``rectangle_error``, ``pece_error``, ``trapezoid_error``), over what
:mod:`.interval` holds: the interval coefficients (Heun's for order-1 components), the
previous interval the estimates read (``PreviousInterval``) and the finite test.
"""
