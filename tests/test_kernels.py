"""fode.solvers.kernels: the compiled step kernels (the ``fast`` extra) agree with the numpy path.

Three runs of the same fixed-step problem are compared: the schemes' numpy path (a plain Python
``fun``), the kernels' source run as Python (the reference, no numba needed) and the
numba-compiled kernels (a ``numba.njit`` ``fun``; skipped when numba is not installed). They
must agree to 1e-13 relative, with the same status, message, step count and evaluation count;
every method gives the same result with a numba ``fun`` as with the plain one. Accuracy itself
is checked against closed forms (``erfcx``) so that a kernel that agrees with a wrong path
cannot pass.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import erfcx

import fode
import fode.solvers.kernels.flmm as kflmm
import fode.solvers.kernels.implicit as kimplicit
import fode.solvers.kernels.pece as kpece
import fode.solvers.kernels.pirect as kpirect
from fode.solvers.kernels import NO_NUMBA_VARIABLE, compiled_rhs, numba_enabled
from fode.solvers.schemes import flmm as flmm_module
from fode.solvers.schemes import pece as pece_module
from fode.solvers.schemes import pi_rect as pi_rect_module
from fode.solvers.schemes import pi_trap as pi_trap_module

METHODS = ["pi-rect", "pece", "pi-trap", "flmm-trap", "flmm-bdf2"]
KERNEL_METHODS = ["pi-rect", "pece", "pi-trap", "flmm-trap", "flmm-bdf2"]


def relax(t, y):
    return -y


def forced(t, y):
    return -y + np.sin(3.0 * t)


def cubic(t, y):
    return t - y**3


def rising(t, y):  # D^1.5 y = -y with y'(0) = 0: needs the initial slope term
    return -y


def coupled(t, y):  # a two-order linear system with forcing
    return np.array([-y[0] + 0.5 * y[1], -0.3 * y[0] - y[1] + np.cos(t)])


def three(t, y):  # nonlinear, three components of one order
    return np.array([-y[0] * y[1], y[0] - y[2], -(y[2] ** 3) + 0.1 * t])


# (fun, y0, alpha, T)
PROBLEMS = {
    "coupled-0.5-0.8": (coupled, [1.0, 0.0], [0.5, 0.8], 2.0),
    "three-0.7": (three, [1.0, 0.5, -0.2], 0.7, 1.5),
    "relax-0.5": (relax, [1.0], 0.5, 1.0),
    "relax-0.3": (relax, [1.0], 0.3, 2.0),
    "forced-0.8": (forced, [0.5], 0.8, 3.0),
    "cubic-0.6": (cubic, [1.2], 0.6, 1.5),
    "order-1.5": (rising, [[1.0], [0.0]], 1.5, 2.0),
}


def _run(fun, name, method, N, **options):
    _, y0, a, T = PROBLEMS[name]
    return fode.solve(fun, (0.0, T), y0, a, n_steps=N, method=method, **options)


@pytest.fixture
def reference_kernels(monkeypatch):
    """Route one-component pece/flmm runs through the kernels' source run as Python: the
    'compiled' fun is the plain one, the kernel functions their ``.py``."""
    plain = lambda fun, n=1: getattr(fun, "__wrapped__", fun)  # noqa: E731
    monkeypatch.setattr(pece_module, "compiled_rhs", plain)
    monkeypatch.setattr(flmm_module, "compiled_rhs", plain)
    monkeypatch.setattr(pi_trap_module, "compiled_rhs", plain)
    monkeypatch.setattr(pi_rect_module, "compiled_rhs", plain)
    monkeypatch.setattr(kpece, "pece_scalar_steps", kpece.pece_scalar_steps.py)
    monkeypatch.setattr(kpece, "pece_system_steps", kpece.pece_system_steps.py)
    monkeypatch.setattr(
        kimplicit, "implicit_steps", {k: (s.py, m.py) for k, (s, m) in kimplicit.implicit_steps.items()}
    )
    monkeypatch.setattr(kpirect, "pirect_steps", kpirect.pirect_steps.py)


def _same(r1, r2, tol=1e-13, upto=np.inf):
    """Same status, message and grid; values within ``tol`` relative (to max(1, |y|)) where
    ``|y| <= upto`` (a blow-up doubles the relative rounding at every step of its last stage:
    pi-rect on D^0.5 y = y^2 measured 7.8e-14 at y = 79, 1.3e-13 at 160, 2.3e-13 at 543)."""
    assert r1.status == r2.status and r1.message == r2.message
    assert r1.t.shape == r2.t.shape and r1.nsteps == r2.nsteps
    scale = np.maximum(1.0, np.abs(r1.y))
    keep = np.abs(r1.y) <= upto
    assert np.all((np.abs(r1.y - r2.y) <= tol * scale)[keep])


def _same_counts(r1, r2):
    """Equal evaluation counts; an implicit method may differ by a Newton iteration or two: its
    stopping test can flip within rounding of its threshold, and the kernels add the small
    history levels in another order than numpy's einsum/FFT (with every level left to numpy the
    counts are equal: measured on forced-0.8 and cubic-0.6)."""
    slack = 0 if r1.method in ("pece", "pi-rect") else max(2, r1.nfev // 1000)
    assert abs(r1.nfev - r2.nfev) <= slack, (r1.nfev, r2.nfev)
    assert abs(r1.njev - r2.njev) <= slack, (r1.njev, r2.njev)


@pytest.mark.parametrize("method", KERNEL_METHODS)
@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_reference_kernel_matches_numpy_path(reference_kernels, monkeypatch, method, name):
    fun = PROBLEMS[name][0]
    N = 1000  # not a multiple of the block: a partial last block, FFT levels up to 512
    with_kernel = _run(fun, name, method, N)
    monkeypatch.undo()
    plain = _run(fun, name, method, N)
    _same(plain, with_kernel)
    _same_counts(plain, with_kernel)


def _counted(steps):
    """``steps`` (a step kernel) wrapped to record the first step ``n`` of every call, and the
    record."""
    calls = []

    def counting(*args):
        calls.append(args[1])
        return steps(*args)

    return counting, calls


def test_reference_kernel_is_used(reference_kernels, monkeypatch):
    """The fixture really routes the run through the kernels (a test that cannot fail otherwise)."""
    counting, calls = _counted(kpece.pece_scalar_steps)
    monkeypatch.setattr(kpece, "pece_scalar_steps", counting)
    _run(relax, "relax-0.5", "pece", 1000, block=16)
    # one call, then one after each FFT level (more than DIRECT_MAX = 16384 products: s = 256
    # at q = 256 and 768, s = 512 at q = 512); the levels s <= 128 are summed inside
    assert calls == [1, 256, 512, 768]


@pytest.mark.parametrize("block", [4, 16, 256])
@pytest.mark.parametrize("method", KERNEL_METHODS)
def test_reference_kernel_blocks_and_accuracy(reference_kernels, monkeypatch, method, block):
    """Other block sizes (levels summed inside the loop or by FFT), against the closed form
    y(1) = erfcx(1) of D^0.5 y = -y as well as against the numpy path."""
    r = _run(relax, "relax-0.5", method, 2048, block=block)
    err = abs(r.y[0, -1] - erfcx(1.0))
    # measured on the numpy path: pi-rect 3.80e-5 (order 1), pece 2.88e-7, pi-trap 3.48e-7
    # (order 1.5), flmm-trap 1.42e-9,
    # flmm-bdf2 5.86e-9 (order 2)
    assert (
        err
        < {"pi-rect": 4e-5, "pece": 3e-7, "pi-trap": 3.6e-7, "flmm-trap": 1.5e-9, "flmm-bdf2": 6e-9}[method]
    ), err
    monkeypatch.undo()
    _same(_run(relax, "relax-0.5", method, 2048, block=block), r)


def test_reference_kernel_two_corrections(reference_kernels, monkeypatch):
    r = _run(forced, "forced-0.8", "pece", 700, corrector_iterations=3)
    monkeypatch.undo()
    plain = _run(forced, "forced-0.8", "pece", 700, corrector_iterations=3)
    _same(plain, r)
    _same_counts(plain, r)


def test_reference_kernel_blow_up_stop(reference_kernels, monkeypatch):
    """D^0.5 y = y^2, y(0) = 1 blows up before t = 1: the same non-finite stop and message."""
    for method in ("pi-rect", "pece", "pi-trap", "flmm-trap"):
        r = fode.solve(lambda t, y: y**2, (0, 1), [1.0], 0.5, n_steps=4000, method=method)
        assert r.status == -1 and r.t[-1] < 0.2
        with monkeypatch.context() as m:
            m.setattr(pece_module, "compiled_rhs", lambda fun, n=1: None)
            m.setattr(flmm_module, "compiled_rhs", lambda fun, n=1: None)
            m.setattr(pi_trap_module, "compiled_rhs", lambda fun, n=1: None)
            m.setattr(pi_rect_module, "compiled_rhs", lambda fun, n=1: None)
            plain = fode.solve(lambda t, y: y**2, (0, 1), [1.0], 0.5, n_steps=4000, method=method)
        _same(plain, r, upto=1e2)


def test_reference_kernel_growth_test_stop(reference_kernels, monkeypatch):
    """Explicit pece past its stability limit: the growth test's stop, same step and message
    (one component and a system)."""
    for name, method in ((n, m) for n in ("relax-0.5", "coupled-0.5-0.8") for m in ("pece", "pi-rect")):
        r = _run(lambda t, y: -3000.0 * y, name, method, 200)
        assert r.status == -1 and "unstable" in r.message
        with monkeypatch.context() as m:
            m.setattr(pece_module, "compiled_rhs", lambda fun, n=1: None)
            m.setattr(pi_rect_module, "compiled_rhs", lambda fun, n=1: None)
            _same(_run(lambda t, y: -3000.0 * y, name, method, 200), r)


# -- the compiled kernels (numba) -----------------------------------------------------------


def _njit(fun):
    numba = pytest.importorskip("numba")
    return numba.njit(fun)


needs_numba = pytest.mark.skipif(not numba_enabled(), reason="numba not installed (the fast extra)")


@needs_numba
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_compiled_matches_numpy_path(method, name):
    fun = PROBLEMS[name][0]
    plain = _run(fun, name, method, 1000)
    compiled = _run(_njit(fun), name, method, 1000)
    _same(plain, compiled)
    _same_counts(plain, compiled)


@needs_numba
@pytest.mark.parametrize("method", KERNEL_METHODS)
def test_compiled_matches_reference_kernel(reference_kernels, monkeypatch, method):
    """numba against the same source run as Python, on a nonlinear forced problem."""
    ref = _run(cubic, "cubic-0.6", method, 3000)
    monkeypatch.undo()
    compiled = _run(_njit(cubic), "cubic-0.6", method, 3000)
    _same(ref, compiled)
    assert ref.nfev == compiled.nfev and ref.njev == compiled.njev  # the same sums in the same order


@needs_numba
def test_compiled_kernel_is_used_and_switched_off(monkeypatch):
    fun = _njit(relax)
    calls = []
    advance = pece_module.pece_advance

    def counting(*args, **kwargs):
        calls.append(1)
        return advance(*args, **kwargs)

    monkeypatch.setattr(pece_module, "pece_advance", counting)
    r = fode.solve(fun, (0, 1), [1.0], 0.5, n_steps=4096)
    assert calls == [1]
    assert abs(r.y[0, -1] - erfcx(1.0)) < 1.2e-7  # 1.01e-7 on the numpy path (Garrappa's FDE12 too)
    assert compiled_rhs(fun) is not None and compiled_rhs(lambda t, y: -y) is None
    monkeypatch.setenv(NO_NUMBA_VARIABLE, "1")
    assert compiled_rhs(fun) is None
    fode.solve(fun, (0, 1), [1.0], 0.5, n_steps=4096)
    assert calls == [1]  # FODE_NO_NUMBA=1: the numpy path


@needs_numba
def test_compiled_fun_that_does_not_fit_falls_back():
    """A numba fun returning a float (not an array) cannot run in the kernels: numpy path."""
    scalar = _njit(lambda t, y: -y[0])
    assert compiled_rhs(scalar) is None
    r = fode.solve(scalar, (0, 1), [1.0], 0.5, n_steps=512)
    assert r.status == 0 and abs(r.y[0, -1] - erfcx(1.0)) < 2.5e-6  # 2.37e-6 (pece, N = 512)
    _same(fode.solve(lambda t, y: -y[0], (0, 1), [1.0], 0.5, n_steps=512), r)


@needs_numba
def test_compiled_fun_with_explicit_signatures():
    """A numba fun declared with signatures: used where one is float64[::1](float64, float64[::1]),
    otherwise (another layout, no compilation allowed) the numpy path, same results."""
    numba = pytest.importorskip("numba")
    fits = numba.njit("float64[::1](float64, float64[::1])")(relax)
    other = numba.njit("float64[:](float64, float64[:])")(relax)
    assert compiled_rhs(fits) is not None and compiled_rhs(other) is None
    plain = fode.solve(relax, (0, 1), [1.0], 0.5, n_steps=512)
    for fun in (fits, other):
        _same(plain, fode.solve(fun, (0, 1), [1.0], 0.5, n_steps=512))
    called = _njit(lambda t, y: -y[0])
    called(0.0, np.ones(1))  # compiled from Python first, returning a float
    assert compiled_rhs(called) is None


@needs_numba
def test_compiled_wrong_shape_raises():
    bad = _njit(lambda t, y: np.zeros(2) if t > 0.5 else -y)
    for method in KERNEL_METHODS:
        with pytest.raises(ValueError, match="t = 0.5"):
            fode.solve(bad, (0, 1), [1.0], 0.5, n_steps=1000, method=method)


@needs_numba
@pytest.mark.parametrize("grid", [{"rtol": 1e-6}, {"n_steps": 256}])
def test_compiled_fun_behind_a_users_decorator_is_not_unwrapped(grid):
    """A Python decorator (``functools.wraps``) around a numba function is the user's function:
    the run calls it (Python loop), never the numba function behind its ``__wrapped__``."""
    import functools

    inner = _njit(lambda t, y: -y)
    calls: list[float] = []

    @functools.wraps(inner)
    def counted(t, y):
        calls.append(t)
        return inner(t, y)

    r = fode.solve(counted, (0, 1), [1.0], 0.5, **grid)
    assert r.success and len(calls) >= r.nfev > 0
    assert compiled_rhs(counted) is None


def test_numba_blocked_in_sys_modules_reads_as_disabled(monkeypatch):
    """``sys.modules["numba"] = None`` blocks the import: numba is then not enabled, and runs
    take the numpy path."""
    import sys

    monkeypatch.delenv(NO_NUMBA_VARIABLE, raising=False)
    monkeypatch.setitem(sys.modules, "numba", None)
    assert not numba_enabled()
    r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.5, rtol=1e-6)
    assert r.success


@needs_numba
def test_compiled_with_events_uses_numpy_path_and_agrees():
    """Runs with events keep the Python loop (a numba fun is called from Python)."""
    fun = _njit(relax)

    def crossing(t, y):
        return y[0] - 0.5

    r1 = fode.solve(relax, (0, 2), [1.0], 0.5, n_steps=2000, events=crossing)
    r2 = fode.solve(fun, (0, 2), [1.0], 0.5, n_steps=2000, events=crossing)
    _same(r1, r2)
    assert r1.t_events[0].size == 1 and math.isclose(r1.t_events[0][0], r2.t_events[0][0], rel_tol=1e-13)


@needs_numba
def test_compiled_stops_like_numpy_path():
    for fun, method in ((lambda t, y: y**2, m) for m in ("pi-rect", "pece", "pi-trap", "flmm-trap")):
        _same(
            fode.solve(fun, (0, 1), [1.0], 0.5, n_steps=4000, method=method),
            fode.solve(_njit(fun), (0, 1), [1.0], 0.5, n_steps=4000, method=method),
            upto=1e2,
        )
    unstable = lambda t, y: -3000.0 * y  # noqa: E731
    for name, method in ((n, m) for n in ("relax-0.5", "coupled-0.5-0.8") for m in ("pece", "pi-rect")):
        _same(_run(unstable, name, method, 200), _run(_njit(unstable), name, method, 200))


def test_reference_system_kernel_is_used(reference_kernels, monkeypatch):
    counting, calls = _counted(kpece.pece_system_steps)
    monkeypatch.setattr(kpece, "pece_system_steps", counting)
    r = _run(coupled, "coupled-0.5-0.8", "pece", 1000, block=16)
    assert calls == [1, 256, 512, 768] and r.status == 0


def test_reference_flmm_system_kernel_is_used(reference_kernels, monkeypatch):
    scalar, steps = kimplicit.implicit_steps[True]
    counting, calls = _counted(steps)
    monkeypatch.setattr(kimplicit, "implicit_steps", {**kimplicit.implicit_steps, True: (scalar, counting)})
    r = _run(three, "three-0.7", "flmm-trap", 1000, block=16)
    # after the starting block (steps 1..s, Python), then after each FFT level
    assert len(calls) == 4 and calls[1:] == [256, 512, 768] and r.status == 0


def test_lu_kernels_against_scipy():
    """The kernels' LU (getrf layout) against scipy's, on a matrix that needs pivoting."""
    import scipy.linalg

    rng = np.random.default_rng(3)
    M = rng.standard_normal((5, 5))
    M[0, 0] = 1e-12
    A = M.copy()
    piv = np.zeros(5, dtype=np.int32)
    assert kflmm._lu_factor(A, piv)
    lu, piv_ref = scipy.linalg.lu_factor(M)
    assert np.array_equal(piv, piv_ref) and np.allclose(A, lu, rtol=1e-13, atol=1e-13)
    b = rng.standard_normal(5)
    x = b.copy()
    kflmm._lu_solve(A, piv, x)
    assert np.allclose(M @ x, b, rtol=0, atol=1e-12)
    assert not kflmm._lu_factor(np.zeros((2, 2)), np.zeros(2, dtype=np.int32))
