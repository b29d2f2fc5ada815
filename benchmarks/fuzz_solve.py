"""Seeded fuzzing of ``fode.solve`` calls: one bad argument per call, and count what happens.

    python benchmarks/fuzz_solve.py [--seed 20] [--n 320] [--time-limit 3] [--show 0]

Every case is the valid call ``fode.solve(lambda t, y: -y, (0, 1), [1.0], 0.8, **base)`` (with
``base`` one of a uniform ``pece``/``pi-rect``/``pi-trap``/``flmm-trap`` run of 100 steps or an
adaptive ``pece``/``pi-trap`` run) with one defect: a bad ``t_span``, ``y0``, ``alpha``, ``h``,
``n_steps``, ``method``, ``rtol``/``atol``, ``first_step``/``max_step``, ``block``, ``t_eval``,
``events``, method option (``jac``, ``newton_tol``, ``corrector_iterations``), or a ``fun``
that returns a wrong shape, ``None``, a complex value, a string or NaN (at the start or part
way through the run). The full list of defects is crossed with the bases and ``--n`` of them
are drawn with ``random.Random(seed)``.

Each call runs in this process under a wall-clock alarm and an address-space limit (so a huge
allocation is a ``MemoryError``, not a swapped machine), and is counted as:

* ``named error``: a ``ValueError`` (or ``TypeError``) whose message names the defective
  parameter (``fun`` for a bad return value, the option's name for options);
* ``vague error``: such an exception that does not name it;
* ``traceback``: any other exception (``ZeroDivisionError``, ``MemoryError``, ...);
* ``hang``: still running after ``--time-limit`` seconds;
* ``stopped``: a result with ``status = -1`` and a message (right for a NaN from ``fun``: a
  non-finite run stops with a status and keeps what it computed);
* ``silent``: a result with ``status >= 0`` (the defect accepted).

The cases whose defect is a NaN mid-run expect ``stopped``; every other case expects a named
error. ``--show N`` prints N cases of each outcome but the expected ones.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import resource
import signal
import warnings
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np


class Hang(BaseException):
    """Raised by the alarm: the call passed the time limit."""


BASES: dict[str, dict[str, Any]] = {
    "pece-uniform": {"method": "pece", "n_steps": 100},
    "pi-rect-uniform": {"method": "pi-rect", "n_steps": 100},
    "pi-trap-uniform": {"method": "pi-trap", "n_steps": 100},
    "flmm-trap-uniform": {"method": "flmm-trap", "n_steps": 100},
    "pece-adaptive": {"method": "pece"},
    "pi-trap-adaptive": {"method": "pi-trap"},
}


def _neg(t, y):
    return -y


def _late(bad: Callable[[np.ndarray], Any], t_bad: float = 0.5) -> Callable:
    """``fun`` that is ``-y`` until ``t_bad``, then returns ``bad(y)``."""
    return lambda t, y: -y if t < t_bad else bad(y)


def _event(value: Callable, **attrs) -> Callable:
    def g(t, y):
        return value(t, y)

    for k, v in attrs.items():
        setattr(g, k, v)
    return g


def _jac(value: Callable) -> Callable:
    return lambda t, y: value(y)


# (parameter named in the message, description, keyword changes; "fun"/"t_span"/"y0"/"alpha"
# replace the positional arguments); ``expect`` is "named error" unless given
DEFECTS: list[tuple[str, str, dict[str, Any]]] = []


def defect(param: str, desc: str, **kw: Any) -> None:
    """One defect: ``param`` is the parameter the message must name ("stopped": the run must
    stop with status -1; an option of another method may instead be refused by name)."""
    DEFECTS.append((param, desc, kw))


for v in [
    None,
    1.0,
    (0,),
    (0, 1, 2),
    (1, 0),
    (0, 0),
    (0, math.nan),
    (0, math.inf),
    (-math.inf, 1),
    ("0", "1"),
    (False, True),
    (0, 1j),
    "01",
    (0, [1]),
]:
    defect("t_span", f"t_span = {v!r}", t_span=v)
for v in [
    None,
    "1.0",
    [True],
    [1j],
    [],
    [[1.0], [2.0], [3.0]],
    [math.nan],
    [math.inf],
    [[1.0, 2.0], [3.0]],
    {"y": 1},
    np.zeros((1, 1, 1)),
    [1e400],
]:
    defect("y0", f"y0 = {v!r}", y0=v)
for v in [0, -1.0, 2.5, math.nan, math.inf, "0.8", True, [0.8, 0.8], [[0.8]], None, 0.8j, []]:
    defect("alpha", f"alpha = {v!r}", alpha=v)
defect("y0", "alpha = 1.5 without y'(t0)", alpha=1.5)
for v in [0, -0.1, math.nan, math.inf, "0.01", True, [0.01], 1e-300, 1e-12, 2.0 + 0j]:
    defect("h", f"h = {v!r}", h=v, n_steps=None)
defect("h", "h and n_steps both", h=0.01, n_steps=100)
for v in [0, -1, 2.5, "10", True, math.nan, math.inf, 10**13, 10.0 + 0j]:
    defect("n_steps", f"n_steps = {v!r}", n_steps=v)
for v in ["PECE", "rk45", 1, None, "", ["pece"]]:
    defect("method", f"method = {v!r}", method=v)
for v in [2.0, -1e-3, math.nan, math.inf, "1e-3", True, 1e-300, [1e-3]]:
    defect("rtol", f"rtol = {v!r}", rtol=v, n_steps=None)
for v in [-1.0, math.nan, [1e-9, 1e-9], "1e-9", True, [[1e-9]]]:
    defect("atol", f"atol = {v!r}", atol=v, n_steps=None)
defect("atol", "rtol = 0, atol = 0", rtol=0.0, atol=0.0, n_steps=None)
defect("rtol", "rtol with n_steps (a uniform run)", rtol=1e-3, n_steps=100)
for v in [0, -0.1, math.nan, math.inf, "0.1", True, 5.0]:
    defect("first_step", f"first_step = {v!r}", first_step=v, n_steps=None)
for v in [0, -0.1, math.nan, "0.1", True]:
    defect("max_step", f"max_step = {v!r}", max_step=v, n_steps=None)
for v in [0, 3, -1, "64", True, 10**9, 64.5]:
    defect("block", f"block = {v!r}", block=v)
for v in [[2.0], [-1.0], [0.5, 0.2], [math.nan], ["0.5"], [[0.5]], 0.5, [True]]:
    defect("t_eval", f"t_eval = {v!r}", t_eval=v, n_steps=None)
defect("t_eval", "t_eval with n_steps", t_eval=[0.5], n_steps=100)
for v in [1, "g", [1, 2], [None]]:
    defect("events", f"events = {v!r}", events=v)
defect("event", "event returning None", events=_event(lambda t, y: None))
defect("event", "event returning a string", events=_event(lambda t, y: "x"))
defect("event", "event returning complex", events=_event(lambda t, y: y[0] - 0.5 + 1j))
defect(
    "event", "event returning 2 values as a scalar event list", events=[_event(lambda t, y: [1.0, 2.0, 3.0])]
)
defect("terminal", "event terminal = 'yes'", events=_event(lambda t, y: y[0] - 0.5, terminal="yes"))

defect("direction", "event direction = 'up'", events=_event(lambda t, y: y[0] - 0.5, direction="up"))
defect("fun", "fun not callable", fun=3.0)
defect("fun", "fun returns None", fun=lambda t, y: None)
defect("fun", "fun returns shape (2,)", fun=lambda t, y: np.array([-y[0], 0.0]))
defect("fun", "fun returns shape (1, 1)", fun=lambda t, y: (-y).reshape(1, 1))
defect("fun", "fun returns complex", fun=lambda t, y: -y + 0j)
defect("fun", "fun returns a string", fun=lambda t, y: "1")
defect("fun", "fun returns a list of strings", fun=lambda t, y: ["1"])
defect("fun", "fun returns an object array", fun=lambda t, y: np.array([object()]))
defect("fun", "fun returns None at t >= 0.5", fun=_late(lambda y: None))
defect("fun", "fun returns shape (2,) at t >= 0.5", fun=_late(lambda y: np.array([-y[0], 0.0])))
defect("fun", "fun returns shape (0,) at t >= 0.5", fun=_late(lambda y: np.empty(0)))
defect("fun", "fun returns complex at t >= 0.5", fun=_late(lambda y: -y + 1j))
defect("fun", "fun returns a dict at t >= 0.5", fun=_late(lambda y: {"y": 1}))
defect("stopped", "fun returns NaN at t >= 0.5", fun=_late(lambda y: np.full_like(y, math.nan)))
defect("stopped", "fun returns inf at t >= 0.5", fun=_late(lambda y: np.full_like(y, math.inf)))
defect("stopped", "fun returns NaN at t0", fun=lambda t, y: np.full_like(y, math.nan))
for desc, v in [
    ("jac not callable", 3.0),
    ("jac returns None", _jac(lambda y: None)),
    ("jac returns shape (2, 2)", _jac(lambda y: -np.eye(2))),
    ("jac returns shape (3,)", _jac(lambda y: np.array([-1.0, 0.0, 0.0]))),
    ("jac returns complex", _jac(lambda y: np.array([[-1.0 + 1j]]))),
    ("jac returns a string", _jac(lambda y: "x")),
]:
    defect("jac", desc, jac=v)
defect("stopped", "jac returns NaN", jac=_jac(lambda y: np.array([[math.nan]])))
for v in [0, -1.0, math.nan, "1e-10", True]:
    defect("newton_tol", f"newton_tol = {v!r}", newton_tol=v)
for v in [0, -1, 2.5, "2", True, 10**6]:
    defect("corrector_iterations", f"corrector_iterations = {v!r}", corrector_iterations=v)
defect("foo", "unknown option foo = 1", foo=1)


def run_case(base: dict[str, Any], kw: dict[str, Any], time_limit: float) -> tuple[str, str, Any]:
    """``(outcome kind, message, result)`` of one call (outcomes as in the module doc)."""
    import fode

    args: dict[str, Any] = {"fun": _neg, "t_span": (0.0, 1.0), "y0": [1.0], "alpha": 0.8}
    call = {**base}
    for k, v in kw.items():
        if k in args:
            args[k] = v
        elif v is None and k in ("n_steps",):
            call.pop(k, None)
        else:
            call[k] = v

    def alarm(signum, frame):
        raise Hang()

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, time_limit)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = fode.solve(args["fun"], args["t_span"], args["y0"], args["alpha"], **call)
    except Hang:
        return "hang", f"still running after {time_limit:g} s", None
    except (ValueError, TypeError) as exc:
        return "error", f"{type(exc).__name__}: {exc}", None
    except BaseException as exc:  # noqa: BLE001 - counting every traceback is the point
        return "traceback", f"{type(exc).__name__}: {exc}"[:300], None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    if res.status < 0:
        return "stopped", res.message, res
    return "silent", f"status {res.status}: {res.message}"[:300], res


def classify(param: str, kind: str, msg: str) -> str:
    if kind != "error":
        return kind
    names = {"stopped": ("jac",)}.get(param, (param,))
    return "named error" if any(n in msg for n in names) else "vague error"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--n", type=int, default=320, help="cases drawn from defects x bases (0: all)")
    ap.add_argument("--time-limit", type=float, default=3.0, help="seconds before a call counts as a hang")
    ap.add_argument("--memory-gb", type=float, default=4.0, help="address-space limit of this process")
    ap.add_argument("--show", type=int, default=0, help="print N cases of each unexpected outcome")
    args = ap.parse_args()
    limit = int(args.memory_gb * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, resource.getrlimit(resource.RLIMIT_AS)[1]))
    rng = random.Random(args.seed)
    cases = [(d, b) for d in DEFECTS for b in BASES]
    if args.n and args.n < len(cases):
        cases = rng.sample(cases, args.n)
    print(
        f"load average {os.getloadavg()[0]:.2f}; seed {args.seed}; {len(cases)} bad fode.solve calls "
        f"({len(DEFECTS)} defects x {len(BASES)} bases, drawn)"
    )
    counts: Counter = Counter()
    unexpected: dict[str, list[str]] = {}
    ok = 0
    for (param, desc, kw), base_name in cases:
        kind, msg, _ = run_case(BASES[base_name], kw, args.time_limit)
        outcome = classify(param, kind, msg)
        counts[outcome] += 1
        expected = {"stopped"} if param == "stopped" else {"named error"}
        if param == "stopped" and "jac" in kw:  # (pece and pi-rect take no jac: refused by name)
            expected.add("named error")
        if outcome in expected:
            ok += 1
        else:
            unexpected.setdefault(outcome, []).append(f"  [{base_name}] {desc}\n      -> {msg[:240]}")
    for outcome in ("named error", "stopped", "vague error", "traceback", "hang", "silent"):
        print(f"  {outcome:<12} {counts[outcome]:>4}")
    print(f"  as expected (named error; stopped for NaN/inf mid-run): {ok} of {len(cases)}")
    for outcome, lines in unexpected.items():
        if args.show:
            print(f"{outcome}:")
            print("\n".join(lines[: args.show]))


if __name__ == "__main__":
    main()
