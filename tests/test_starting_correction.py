"""The starting correction of adaptive runs (:mod:`fode.solvers.starting_correction`, issue 17):
fewer steps on a Mittag-Leffler relaxation at the same error (mpmath reference), exactness for
a forcing in the corrected span (closed form), the option's checks, and the Python array path."""

from __future__ import annotations

import math

import numpy as np
import pytest

import fode
from fode.solvers import adaptive as ad
from fode.solvers.starting_correction import correction_exponents
from fode.studies.work_precision import reference_sample
from fode.verification import exact as ex


def test_exponents_are_the_flmm_starting_set():
    assert correction_exponents(0.3).tolist() == [0.3, 0.6, 0.9, 1.0]
    assert correction_exponents(0.7).tolist() == [0.7, 1.0]


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_relaxation_fewer_steps_same_error(method):
    """relax-a0.3 (D^0.3 y = -y) at rtol = atol = 1e-6: the plain rule takes 350-400 steps
    (f'' ~ t^(a-2) everywhere), the corrected one 56-90, within the tolerance of E_0.3(-t^0.3)."""
    p = ex.get_problem("relax-a0.3")
    plain = fode.solve(p.fun, p.t_span, p.y0, p.alpha, method=method, rtol=1e-6, atol=1e-6)
    corr = fode.solve(
        p.fun, p.t_span, p.y0, p.alpha, method=method, rtol=1e-6, atol=1e-6, starting_correction=True
    )
    assert corr.success and plain.success
    assert plain.nsteps >= 300
    assert corr.nsteps <= 120
    idx = reference_sample(corr.t.size, 60, 60)
    err = np.max(np.abs(corr.y[0, idx] - p.exact(corr.t[idx])[0]))
    assert err <= 2e-6


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_exact_for_a_forcing_in_the_span(method):
    """D^0.3 y = t^0.3 + t, y(0) = 0: y = Gamma(1.3)/Gamma(1.6) t^0.6 + t^1.3/Gamma(2.3) (power
    rule). The fitted powers include t^0.3 and t, so r = 0 and the corrected rule is exact to
    rounding at every node; the plain rule is not (its error is of the tolerance's size)."""
    a = 0.3

    def fun(t, y):
        return np.array([t**a + t])

    def exact(t):
        return math.gamma(1 + a) / math.gamma(1 + 2 * a) * t ** (2 * a) + t ** (1 + a) / math.gamma(2 + a)

    kw = dict(method=method, rtol=1e-6, atol=1e-6)
    corr = fode.solve(fun, (0.0, 1.0), [0.0], a, starting_correction=True, **kw)
    plain = fode.solve(fun, (0.0, 1.0), [0.0], a, **kw)
    assert np.max(np.abs(corr.y[0] - exact(corr.t))) <= 1e-12
    assert np.max(np.abs(plain.y[0] - exact(plain.t))) >= 1e-8


def test_t_eval_lands_and_agrees():
    p = ex.get_problem("relax-a0.5")
    te = np.linspace(0.0, 1.0, 11)
    r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=1e-6, atol=1e-6, t_eval=te, starting_correction=True)
    assert np.array_equal(r.t, te)
    assert np.max(np.abs(r.y[0] - p.closed_form(te)[0])) <= 2e-6


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(method="pi-rect", rtol=1e-6), "unknown option"),
        (dict(method="pece", rtol=1e-6, alpha=1.5), "one order in \\(0, 1\\)"),
        (dict(method="pece", rtol=1e-6, alpha=[0.3, 0.6]), "one order in \\(0, 1\\)"),
        (dict(method="pece", rtol=1e-6, value=1), "True or False"),
        (dict(method="pece", n_steps=32), "adaptive runs only"),
        (dict(method="flmm-trap", n_steps=32), "unknown option"),
    ],
)
def test_option_checks(kwargs, match):
    alpha = kwargs.pop("alpha", 0.5)
    value = kwargs.pop("value", True)
    n = np.size(alpha)
    y0 = [[1.0] * n, [0.0] * n] if np.max(alpha) > 1 else [1.0] * n
    with pytest.raises(ValueError, match=match):
        fode.solve(lambda t, y: -y, (0.0, 1.0), y0, alpha, starting_correction=value, **kwargs)


def test_paths_of_a_corrected_run(monkeypatch):
    """A one-component pece run carries the correction on the float path (the engine's
    ``_s_corr``), which the compiled loop declines; pi-trap takes the array path."""
    seen = []
    import fode.solvers.kernels.adaptive_scalar as scalar_kernels
    import fode.solvers.kernels.adaptive_small as small_kernels

    for mod, name in ((scalar_kernels, "scalar_pece_loop"), (small_kernels, "small_pece_loop")):
        real = getattr(mod, name)

        def spy(eng, specs, *args, _real=real, **kw):
            loop = _real(eng, specs, *args, **kw)
            seen.append((eng.scalar, eng._s_corr is not None, eng.correction is not None, loop))
            return loop

        monkeypatch.setattr(mod, name, spy)
    p = ex.get_problem("relax-a0.5")
    for method in ("pece", "pi-trap"):
        fode.solve(
            p.fun, p.t_span, p.y0, p.alpha, method=method, rtol=1e-4, atol=1e-4, starting_correction=True
        )
    assert seen == [(True, True, False, None), (False, False, True, None)]
    assert scalar_kernels.scalar_pece_loop.__name__ == "spy"  # (the spy saw the loop asked for)


def test_float_path_is_the_array_paths_rule(monkeypatch):
    """The float path's correction (the powers' moments in the run's own history, the fit by
    Gaussian elimination) takes the array path's steps (its second engine on the powers,
    numpy's solve) on relax-a0.5, where one power is corrected, with the same values to
    rounding; both within the tolerance of E_0.5(-t^0.5)."""
    p = ex.get_problem("relax-a0.5")
    kw = dict(rtol=1e-6, atol=1e-6, starting_correction=True)
    flt = fode.solve(p.fun, p.t_span, p.y0, p.alpha, **kw)

    class ArrayEngine(ad._Engine):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.scalar = False

    monkeypatch.setattr(ad, "_Engine", ArrayEngine)
    arr = fode.solve(p.fun, p.t_span, p.y0, p.alpha, **kw)
    assert flt.nsteps == arr.nsteps and np.array_equal(flt.t, arr.t)
    assert np.max(np.abs(flt.y - arr.y)) <= 1e-13
    assert np.max(np.abs(flt.y[0] - p.exact(flt.t)[0])) <= 1e-6


@pytest.mark.parametrize("method", ["pece", "pi-trap"])
def test_no_harm_where_f_has_no_low_powers(method):
    """dff-a0.5 (Diethelm-Ford-Freed: f(t, y(t)) = 9/4 Gamma(1.5) plus powers t^3.75, t^7.5; y in
    closed form) at rtol = atol = 1e-7: the fitted c is not zero, and a fit whose nodes kept
    growing with T kept changing it, moving r on the early steps after they were taken (max
    error 1.0e-6 against the plain run's 1.6e-7, pece). With the fit's nodes capped
    (FIT_NODES K) c settles and the corrected run is no worse than the plain one."""
    p = ex.get_problem("dff-a0.5")
    kw = dict(method=method, rtol=1e-7, atol=1e-7)
    corr = fode.solve(p.fun, p.t_span, p.y0, p.alpha, starting_correction=True, **kw)
    plain = fode.solve(p.fun, p.t_span, p.y0, p.alpha, **kw)
    err = [np.max(np.abs(r.y[0] - p.exact(r.t)[0])) for r in (corr, plain)]
    assert err[0] <= 1.05 * err[1]
    assert corr.nsteps <= 1.01 * plain.nsteps
