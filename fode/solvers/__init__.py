"""fode.solvers: one solver core with two faces.

Layout (issue 17)::

    solve.py       fode.solve: validates, then the uniform loop or the adaptive loop
    stepper.py     fode.CaputoStepper: the same schemes step by step, components added/removed
    drive.py       the uniform loop of fode.solve (grid, steps, events, small-order warning)
    adaptive.py    the adaptive loop of fode.solve (non-uniform grid, SOE history)
    schemes/       base.py (UniformScheme and the protocol: attempt / accept / re-take shorter),
                   pi_rect.py, pece.py, pi_trap.py, flmm.py: one scheme a file, its formula once
                   (rectangle_value, correct, trapezoid_stage) for the uniform driver and stepper
    history/       fft.py (uniform FFT splitting), soe.py (sum of exponentials),
                   memory.py (exact window + SOE, per-column lower terminals: the stepper's)
    events.py      the one event core: specification, detection, location, terminal rule
    control.py     error norm, the estimate constant a/Gamma(a+3), first-step guess, PI controller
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
step shorter).
"""
