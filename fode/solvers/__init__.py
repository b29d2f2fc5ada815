"""fode.solvers: one solver core with two faces.

Layout (issue 17)::

    solve.py       fode.solve: validates, then the uniform loop or the adaptive loop
    stepper.py     fode.CaputoStepper: the same schemes step by step, components added/removed
    drive.py       the uniform loop of fode.solve (grid, steps, events, small-order warning);
                   start_value: f(t0, y0) and the non-finite-start result of both loops
    adaptive.py    the adaptive loop of fode.solve (non-uniform grid, SOE history)
    schemes/       base.py (UniformScheme and the protocol: attempt / accept / re-take shorter),
                   pi_rect.py, pece.py, pi_trap.py, flmm.py: one scheme a file, its formula once
                   (rectangle_value, correct, trapezoid_stage) for the uniform driver and stepper;
                   a step of any length: pece_stage, trapezoid_stage, rectangle_value and their
                   estimates pece_error, trapezoid_error, rectangle_error over interval.py
                   (interval coefficients, PreviousInterval, the finite test)
    history/       fft.py (uniform FFT splitting), soe.py (sum of exponentials),
                   memory.py (exact window + SOE, per-column lower terminals: the stepper's)
    events.py      the one event core: specification, detection, location, terminal rule
    control.py     error norm, the estimate constant a/Gamma(a+3), first-step guess, PI controller,
                   the per-unit-step weight (unit_step_weight, start_layer_law), MAX_CORRECTIONS, EPUS_CAP
    tolerances.py  the one tolerance rule set; result.py the one result vocabulary
    weights.py, starting_weights.py, newton.py, problem.py, arguments.py: shared building blocks

What moved where (from a446996): ``pi_methods.UniformScheme`` -> ``schemes.base``;
``pi_methods.PIRectangle``/``PECE``/``PITrapezoid`` -> ``schemes.pi_rect``/``pece``/``pi_trap``;
``flmm`` -> ``schemes.flmm``; ``history`` -> ``history.fft``; ``soe`` -> ``history.soe``;
``caputo_memory`` -> ``history.memory``; ``step_control`` -> ``control``; the uniform loop of
``solve`` (``_march_with_events``, ``_handle_events``, ``grid_times``, ``first_step_damping``,
``AccuracyWarning``, ``MAX_UNIFORM_VALUES``) -> ``drive`` (the public names are still
importable from ``solve``); the event locators ``solve._handle_events``,
``adaptive._events_in_step`` and ``CaputoStepper._locate`` -> ``events.find_crossings``,
``events.locate_in_step`` and ``events.record_events`` (each face keeps only how it re-takes a
step shorter); ``CaputoStepper``'s own non-uniform step (``_propose_pi``, ``_coefficients``,
``_more_corrections``, the estimates in ``_propose``, the weight of ``_unit_step_weight``) ->
``schemes.pece.pece_stage``/``pece_error``, ``schemes.pi_trap.trapezoid_error``,
``schemes.pi_rect.rectangle_error``, ``schemes.interval`` and ``control.unit_step_weight``
(which the adaptive loop calls too); the non-finite-start result of ``drive`` and ``adaptive``
-> ``drive.start_value``.
"""
