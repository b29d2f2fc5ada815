"""fode.solve refuses arguments that a plain float()/int() would coerce or crash on: each defect
found by benchmarks/fuzz_solve.py (seed 20) is a named ValueError, never a silent run, a
MemoryError/OverflowError or a hang."""

import math

import numpy as np
import pytest

import fode


def neg(t, y):
    return -y


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"t_span": ("0", "1")}, "t_span"),  # was accepted: float("1")
        ({"t_span": (False, True)}, "t_span"),  # was a run on (0, 1)
        ({"t_span": "01"}, "t_span"),  # was the span (0, 1) from the characters
        ({"y0": "1.0"}, "y0"),
        ({"y0": [True]}, "y0"),
        ({"y0": [1j]}, "y0"),  # was TypeError: float() argument ...
        ({"y0": [[1.0, 2.0], [3.0]]}, "y0"),  # was numpy's 'inhomogeneous shape'
        ({"y0": {"y": 1}}, "y0"),
        ({"alpha": "0.8"}, "alpha"),
        ({"alpha": True}, "alpha"),  # was a run of order 1
        ({"alpha": 0.8j}, "alpha"),
        ({"h": "0.01", "n_steps": None}, "h"),
        ({"h": True, "n_steps": None}, "h"),  # was one step of length 1
        ({"h": 1e-300, "n_steps": None}, "h"),  # was 'Maximum allowed dimension exceeded'
        ({"h": 1e-12, "n_steps": None}, "h"),  # was MemoryError (14.6 TiB)
        ({"n_steps": math.inf}, "n_steps"),  # was OverflowError
        ({"n_steps": math.nan}, "n_steps"),
        ({"n_steps": 10**13}, "n_steps"),  # was MemoryError
        ({"n_steps": 10.0 + 0j}, "n_steps"),
        ({"block": "64"}, "block"),
        ({"block": True}, "block"),
        ({"block": 64.5}, "block"),
        ({"corrector_iterations": 10**6}, "corrector_iterations"),  # ran for minutes
        ({"corrector_iterations": True}, "corrector_iterations"),
    ],
)
def test_uniform_run_refuses_coerced_or_huge_arguments(kwargs, name):
    args = {"t_span": (0.0, 1.0), "y0": [1.0], "alpha": 0.8, "n_steps": 100}
    args.update(kwargs)
    call = {k: v for k, v in args.items() if k not in ("t_span", "y0", "alpha") and v is not None}
    with pytest.raises(ValueError, match=name):
        fode.solve(neg, args["t_span"], args["y0"], args["alpha"], method="pece", **call)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"first_step": "0.1"}, "first_step"),  # were accepted by float()
        ({"first_step": True}, "first_step"),
        ({"max_step": "0.1"}, "max_step"),
        ({"max_step": True}, "max_step"),
        ({"t_eval": ["0.5"]}, "t_eval"),
        ({"t_eval": [True]}, "t_eval"),
        ({"newton_tol": "1e-10"}, "newton_tol"),
        ({"newton_tol": True}, "newton_tol"),
    ],
)
def test_adaptive_run_refuses_coerced_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        fode.solve(neg, (0.0, 1.0), [1.0], 0.8, method="pi-trap", **kwargs)


def test_event_direction_string_is_named():
    def g(t, y):
        return y[0] - 0.5

    g.direction = "up"
    with pytest.raises(ValueError, match=r"direction"):
        fode.solve(neg, (0.0, 1.0), [1.0], 0.8, n_steps=50, events=g)


@pytest.mark.parametrize(
    "jac",
    [
        lambda t, y: None,  # was 'Newton iteration did not converge' (status -1)
        lambda t, y: -np.eye(2),
        lambda t, y: np.array([[-1.0 + 1j]]),
        lambda t, y: "x",
    ],
)
@pytest.mark.parametrize("grid", [{"n_steps": 50}, {}])
def test_bad_jacobian_is_named(jac, grid):
    with pytest.raises(ValueError, match=r"jac\(t, y\)"):
        fode.solve(neg, (0.0, 1.0), [1.0], 0.8, method="pi-trap", jac=jac, **grid)


def test_valid_spellings_still_accepted():
    # numpy scalars, integer values and a numpy t_span are real numbers
    r = fode.solve(neg, np.array([0, 1]), np.float64(1.0), np.float32(0.5), h=np.float64(0.01))
    assert r.status == 0 and r.nsteps == 100
    r = fode.solve(neg, (0, 1), [1], 1, n_steps=np.int64(10), block=np.int64(8))
    assert r.status == 0 and r.nsteps == 10
    r = fode.solve(neg, (0, 1), [1.0], 0.8, method="pi-trap", n_steps=10, jac=lambda t, y: np.array([[-1.0]]))
    assert r.status == 0
