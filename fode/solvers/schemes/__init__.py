"""The integration schemes of fode, one file each, behind one small protocol (:mod:`.base`).

* :mod:`.pi_rect` -- ``pi-rect``, the explicit product rectangle rule;
* :mod:`.pece` -- ``pece``, the fractional Adams-Bashforth-Moulton predictor-corrector;
* :mod:`.pi_trap` -- ``pi-trap``, the implicit product trapezoid rule;
* :mod:`.flmm` -- ``flmm-trap`` and ``flmm-bdf2``, convolution quadratures with starting weights.

Each module holds its scheme's formula once (``rectangle_value``, ``correct``,
``trapezoid_stage``), called by the uniform driver (:mod:`..drive`) and by
:class:`fode.CaputoStepper`.
"""
