"""Issue 17's adaptive targets, a base commit against the working tree in one run.

    python benchmarks/bench_adaptive_targets.py [--base a446996 | --base-dir DIR | --base none]
                                                [--parts step,rtol8,rebound,startup,stiff,small,catalogue]
                                                [--compiled] [--repeat 5] [--problems relax-a0.5,...]

Each part runs once per code root, in a subprocess with ``PYTHONPATH`` set to that root (the base
commit is extracted with ``git archive`` to a temporary folder), alternating base and now, so the
ratios come from one run under one load (printed). Times are CPU seconds of the run's process,
best of 3 (``time.process_time``), which a shared machine's load disturbs far less than wall time;
the catalogue part takes medians of runs in turns instead (below). The reference values are independent of fode's
float64 code: the catalogue's mpmath closed forms (:mod:`fode.verification.exact`) and the
Mittag-Leffler rebound of :func:`fode.contact.analytic.analytic_rebound`.

* ``step``: cost per accepted step of adaptive ``pece`` (rtol = 1e-8, atol = 1e-9) on
  ``D^0.5 y = -y``, ``[0, 1]``, against a uniform PECE step at N = 2^16 (target <= 3x); the two
  runs alternate, best of 9 each;
* ``rtol8``: the wall time of that adaptive run (target 1/5 of issue 17's 0.95 s);
* ``rebound``: ``rebound(Fractional(1e5, 10, a), 0.01, 1)`` at rtol = 1e-8 against the fixed default
  step, a = 0.2 and 0.3: wall times and the restitution's error (target: at most the fixed
  default's time, e within 1e-7);
* ``startup``: ``D^1.5 y = -2 y``, ``y(0) = 1``, ``y'(0) = 0`` on ``[0, 0.5]``, rtol = atol = 1e-6 .. 1e-10:
  max error over the grid / rtol (target <= 1);
* ``stiff``: ``D^0.7 y = -1e5 y``, pi-trap with jac, rtol = 1e-6, atol = 1e-12: steps (target <= 5000)
  and max |error| / (atol + rtol |y|) (target <= 10);
* ``small``: adaptive ``D^1e-4 y = -y``: status and message;
* ``catalogue``: every catalogue problem, adaptive ``pece`` at rtol = atol = 1e-4 .. 1e-8 against the
  uniform methods (pece, pi-trap, flmm-trap, flmm-bdf2) at N = 2^5 .. 2^13: for each adaptive run,
  the CPU time of the fastest uniform run reaching its max-norm error and its error at T (target:
  adaptive faster on the max norm, at most 1.5x at T). Every run is taken once (warm-up; its errors,
  steps and the compiled paths it took), then ``--repeat`` rounds per problem in which all its runs
  take turns (the uniform runs by N, an adaptive run after each fifth of them, backwards in
  alternate rounds): times are medians over the rounds, and each ratio is taken per round (the
  two runs seconds apart) and printed as median [min-max]; the VM this was written on drifted up
  to 2x within minutes, which best-of-3 blocks in sequence did not survive. A second table splits
  each ratio into steps (adaptive / the uniform run's N) and CPU per step. ``--compiled`` gives
  every problem's rhs as a numba function (``benchmarks/compiled_catalogue.py``, checked against
  the Python rhs), so that the compiled uniform kernels and the compiled adaptive loops run (the
  implicit methods then without ``jac``: their compiled kernels take their own finite
  differences); a third table counts the uniform runs that called a compiled kernel and the
  adaptive steps taken in a compiled loop. ``--base none`` skips the base tree.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PARTS = ("step", "rtol8", "rebound", "startup", "stiff", "small", "catalogue")


# ------------------------------------------------------------------------ worker side ---
def _best(fn, repeat=3):
    """Best of ``repeat`` runs in CPU seconds of this process (``time.process_time``: the runs are
    single-threaded, and on a shared machine their wall time measured 0.4-2.7 s for one 0.2 s run)."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return out, best


def _max_error(p, r, first=400, spread=1600):
    import numpy as np

    from fode.studies.work_precision import reference_sample

    idx = reference_sample(r.t.size, first, spread)
    Y = p.exact(r.t[idx])
    return float(np.max(np.abs(r.y[:, idx] - Y))), idx, Y


#: the catalogue part's runs: uniform methods at N = 2^5 .. 2^13, adaptive pece at rtol = atol = 1e-4 .. 1e-8
UNIFORM_METHODS = ("pece", "pi-trap", "flmm-trap", "flmm-bdf2")
UNIFORM_N = tuple(2**k for k in range(5, 14))
ADAPTIVE_TOLS = tuple(10.0**-k for k in range(4, 9))
IMPLICIT = ("pi-trap", "flmm-trap", "flmm-bdf2")


class _CompiledCounters:
    """How much of each run the compiled paths took, counted by wrapping them in this process:
    calls of the uniform kernels' advance functions (``pece_advance``, ``implicit_advance``, as
    the schemes call them) and the steps the compiled adaptive loops took (``SmallPeceLoop.run``
    of :mod:`fode.solvers.kernels.adaptive_small`, and a one-component loop where the tree has one).
    A name the tree lacks (an older base) is skipped."""

    def __init__(self) -> None:
        import importlib

        self.uniform_calls = 0
        self.loop_steps = 0
        self._depth = 0
        for module, name in (
            ("fode.solvers.schemes.pece", "pece_advance"),
            ("fode.solvers.schemes.pi_trap", "implicit_advance"),
            ("fode.solvers.schemes.flmm", "implicit_advance"),
        ):
            try:
                mod = importlib.import_module(module)
                setattr(mod, name, self._count_calls(getattr(mod, name)))
            except (ImportError, AttributeError):
                pass
        for module, cls in (
            ("fode.solvers.kernels.adaptive_small", "SmallPeceLoop"),
            ("fode.solvers.kernels.adaptive_scalar", "ScalarPeceLoop"),
        ):
            try:
                klass = getattr(importlib.import_module(module), cls)
                klass.run = self._count_steps(klass.run)
            except (ImportError, AttributeError):
                pass

    def _count_calls(self, fn):
        def counted(*args, **kwargs):
            self.uniform_calls += 1
            return fn(*args, **kwargs)

        return counted

    def _count_steps(self, fn):
        def counted(loop, *args, **kwargs):
            # the outermost call counts (a subclass's run calls its base's, both wrapped)
            self._depth += 1
            try:
                out = fn(loop, *args, **kwargs)
            finally:
                self._depth -= 1
            if self._depth == 0:
                self.loop_steps += int(loop.steps)
            return out

        return counted

    def take(self) -> dict:
        """The counts since the last call, and reset."""
        out = dict(uniform_calls=self.uniform_calls, loop_steps=self.loop_steps)
        self.uniform_calls = self.loop_steps = 0
        return out

    @staticmethod
    def factor_share(fn) -> dict:
        """One more run of ``fn`` with the adaptive engine's factor computation in Python timed:
        ``absorb_factors`` as :mod:`fode.solvers.adaptive` calls it (the SOE factors of a step
        length; since 1320c6d off the lattice only) and the blocks of the run's lattice table
        (:class:`fode.solvers.history.lattice_table.LatticeTable`, where the tree has it): the
        calls and blocks, and their CPU seconds against the run's."""
        import fode.solvers.adaptive as adaptive

        inner = getattr(adaptive, "absorb_factors", None)
        if inner is None:
            return {}
        try:
            import fode.solvers.history.lattice_table as lattice
        except ImportError:  # (a tree before the table)
            lattice = None
        spent = [0, 0.0, 0]

        def timed(part, counts):
            def run(*args, **kwargs):
                t0 = time.process_time()
                try:
                    return part(*args, **kwargs)
                finally:
                    spent[counts] += 1
                    spent[1] += time.process_time() - t0

            return run

        adaptive.absorb_factors = timed(inner, 0)
        block = None if lattice is None else lattice._block
        if lattice is not None:
            lattice._block = timed(block, 2)
        try:
            t0 = time.process_time()
            fn()
            total = time.process_time() - t0
        finally:
            adaptive.absorb_factors = inner
            if lattice is not None:
                lattice._block = block
        return dict(factor_calls=spent[0], factor_blocks=spent[2], factor_s=spent[1], probe_s=total)


def _catalogue(compiled: bool, repeat: int, names: list[str] | None) -> dict:
    """The catalogue part (module docstring): every run once (its errors, steps and the counts of
    the compiled paths), then ``repeat`` timed rounds per problem, the runs in turns."""
    import numpy as np

    import fode
    from fode.studies.work_precision import reference_sample
    from fode.verification import exact as ex

    problems = [p for p in ex.catalogue() if not names or any(p.name.startswith(q) for q in names)]
    twins = {}
    if compiled:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from compiled_catalogue import twin

        twins = {p.name: twin(p) for p in problems}
    counters = _CompiledCounters()
    rows = []
    for p in problems:
        fun = twins.get(p.name, p.fun)
        uniform = [("uniform", m, N) for N in UNIFORM_N for m in UNIFORM_METHODS]
        adaptive = [("adaptive", "pece", tol) for tol in ADAPTIVE_TOLS]

        def call(cfg, p=p, fun=fun):
            kind, method, x = cfg
            kw: dict = {"n_steps": x} if kind == "uniform" else {"rtol": x, "atol": x}
            # the compiled implicit kernels run without a jac (their own finite differences)
            if not compiled and method in IMPLICIT and p.jac is not None:
                kw["jac"] = p.jac
            return fode.solve(fun, p.t_span, p.y0, p.alpha, method=method, **kw)

        runs = {}
        for cfg in uniform + adaptive:  # once: warm-up, errors, steps, compiled counts
            counters.take()
            r = call(cfg)
            closed = getattr(p, "closed_form", None)
            t, y = r.t, r.y
            if closed is None:
                idx = reference_sample(t.size)
                t, y = t[idx], y[:, idx]
            ref = np.asarray((closed or p.exact)(t), dtype=float)
            err = np.abs(y[: ref.shape[0]] - ref)
            runs[cfg] = dict(
                method=cfg[1],
                x=cfg[2],
                N=int(r.t.size - 1),
                em=float(np.max(err)),
                ef=float(np.max(err[:, -1])),
                **counters.take(),
                **(counters.factor_share(lambda cfg=cfg: call(cfg)) if cfg[0] == "adaptive" else {}),
                times=[],
            )
        # in turns: the uniform runs by N, each fifth followed by one adaptive run (cheapest first),
        # forwards and backwards in alternate rounds
        order = []
        for chunk, a in zip(np.array_split(np.arange(len(uniform)), len(adaptive)), adaptive, strict=True):
            order += [uniform[i] for i in chunk] + [a]
        for k in range(repeat):
            for cfg in order if k % 2 == 0 else order[::-1]:
                t0 = time.process_time()
                call(cfg)
                runs[cfg]["times"].append(time.process_time() - t0)
        rows.append(
            dict(
                problem=p.name,
                uniform=[runs[c] for c in uniform],
                adaptive=[runs[c] for c in adaptive],
            )
        )
    return dict(rows=rows, compiled=compiled, repeat=repeat)


def work(part: str) -> dict:
    import numpy as np

    import fode
    from fode.verification import exact as ex

    if part in ("step", "rtol8"):
        p = ex.relaxation(0.5)

        def adaptive():
            return fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=1e-8, atol=1e-9, method="pece")

        if part == "rtol8":
            ra, ta = _best(adaptive)
            return dict(steps=ra.nsteps, rejected=ra.nrejected, seconds=ta, error=_max_error(p, ra)[0])
        # the ratio: adaptive and uniform runs alternate (best of 9 each), so that both see the
        # same load (separate best-of-3 blocks measured ratios 2.5-3.8 for one tree in one hour)
        N = 2**16

        def uniform():
            return fode.solve(p.fun, p.t_span, p.y0, p.alpha, n_steps=N, method="pece")

        ta = tu = float("inf")
        ra = adaptive()
        uniform()
        for _ in range(9):
            ta = min(ta, _best(adaptive, 1)[1])
            tu = min(tu, _best(uniform, 1)[1])
        return dict(uniform_step=tu / N, adaptive_step=ta / ra.nsteps)
    if part == "rebound":
        from fode.contact import Fractional
        from fode.contact.analytic import analytic_rebound
        from fode.contact.rebound import rebound

        rows = []
        for a in (0.2, 0.3):
            law = Fractional(1.0e5, 10.0, a)
            ref = analytic_rebound(law, 0.01, 1.0)
            fx, tf = _best(lambda law=law: rebound(law, 0.01, 1.0))
            ad, ta = _best(lambda law=law: rebound(law, 0.01, 1.0, rtol=1e-8))
            rows.append(
                dict(
                    a=a,
                    fixed_s=tf,
                    fixed_steps=fx.nsteps,
                    fixed_e_err=abs(fx.restitution - ref.restitution),
                    rtol_s=ta,
                    rtol_steps=ad.nsteps,
                    rtol_e_err=abs(ad.restitution - ref.restitution),
                )
            )
        return dict(rows=rows)
    if part == "startup":
        p = ex.relaxation(1.5, lam=-2.0, T=0.5)
        rows = []
        for k in range(6, 11):
            tol = 10.0**-k
            r = fode.solve(p.fun, p.t_span, p.y0, p.alpha, rtol=tol, atol=tol, method="pece")
            e, idx, _ = _max_error(p, r)
            rows.append(dict(tol=tol, steps=r.nsteps, ratio=e / tol))
        return dict(rows=rows)
    if part == "stiff":
        p = ex.relaxation(0.7, lam=-1e5)
        r, t = _best(
            lambda: fode.solve(
                p.fun, p.t_span, p.y0, 0.7, rtol=1e-6, atol=1e-12, method="pi-trap", jac=p.jac
            ),
            1,
        )
        _, idx, Y = _max_error(p, r, 400, 600)
        err = float(np.max(np.abs(r.y[:, idx] - Y) / (1e-12 + 1e-6 * np.abs(Y))))
        return dict(steps=r.nsteps, rejected=r.nrejected, ratio=err, seconds=t, status=r.status)
    if part == "small":
        try:
            r = fode.solve(lambda t, y: -y, (0, 1), [1.0], 1e-4)
            return dict(status=r.status, steps=r.nsteps, message=r.message)
        except Exception as exc:  # the named error is the result
            return dict(status="raised", steps=0, message=f"{type(exc).__name__}: {exc}")
    if part.startswith("catalogue"):
        opts = json.loads(part.partition(":")[2] or "{}")
        return _catalogue(bool(opts.get("compiled")), int(opts.get("repeat", 5)), opts.get("problems"))
    raise ValueError(part)


# ------------------------------------------------------------------------ driver side ---
def run_in(root: str, part: str) -> dict:
    env = dict(os.environ, PYTHONPATH=root)
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", part]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        return dict(failed=out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "failed")
    return json.loads(out.stdout.strip().splitlines()[-1])


def report(part: str, base: dict, now: dict) -> None:
    if "failed" in base or "failed" in now:
        print(f"\n{part}: base {base.get('failed', 'ok')}; now {now.get('failed', 'ok')}")
        return
    if part == "step":
        print(
            "\n## Cost per accepted step: adaptive pece (rtol 1e-8) / uniform PECE (N = 2^16), D^0.5 y = -y\n"
        )
        print("| code | adaptive us/step | uniform us/step | ratio (target <= 3) |")
        print("|---|---|---|---|")
        for name, r in (("base", base), ("now", now)):
            print(
                f"| {name} | {r['adaptive_step'] * 1e6:.1f} | {r['uniform_step'] * 1e6:.2f} | "
                f"{r['adaptive_step'] / r['uniform_step']:.1f} |"
            )
    elif part == "rtol8":
        print("\n## Adaptive pece, rtol 1e-8, atol 1e-9, D^0.5 y = -y on [0, 1]\n")
        print("| code | steps | rejected | max error | CPU s |")
        print("|---|---|---|---|---|")
        for name, r in (("base", base), ("now", now)):
            print(f"| {name} | {r['steps']} | {r['rejected']} | {r['error']:.2e} | {r['seconds']:.3f} |")
        print(
            f"\nnow / base time: {now['seconds'] / base['seconds']:.3f} (issue 17's target: 1/5 of the time "
            "of the code it measured, 0.95 s, where a446996 took 0.26-0.43 of that time)"
        )
    elif part == "rebound":
        print("\n## Rebound Fractional(1e5, 10, a), m = 0.01, v = 1: rtol 1e-8 against the fixed default\n")
        print(
            "| a | code | fixed CPU s | fixed steps | fixed e err | rtol CPU s | rtol steps | rtol e err | rtol / fixed |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
        for rb, rn in zip(base["rows"], now["rows"], strict=True):
            for name, r in (("base", rb), ("now", rn)):
                print(
                    f"| {r['a']} | {name} | {r['fixed_s']:.3f} | {r['fixed_steps']} | {r['fixed_e_err']:.1e} | "
                    f"{r['rtol_s']:.3f} | {r['rtol_steps']} | {r['rtol_e_err']:.1e} | "
                    f"{r['rtol_s'] / r['fixed_s']:.2f} |"
                )
    elif part == "startup":
        print(
            "\n## Start-up layer D^1.5 y = -2y, y(0) = 1, y'(0) = 0 on [0, 0.5]: max error / rtol (rtol = atol)\n"
        )
        print("| code | " + " | ".join(f"{r['tol']:.0e}" for r in now["rows"]) + " |")
        print("|---|" + "---|" * len(now["rows"]))
        for name, r in (("base", base), ("now", now)):
            print(f"| {name} | " + " | ".join(f"{x['ratio']:.2f} ({x['steps']})" for x in r["rows"]) + " |")
    elif part == "stiff":
        print("\n## Stiff D^0.7 y = -1e5 y, pi-trap, rtol 1e-6, atol 1e-12 on [0, 1]\n")
        print("| code | status | steps | rejected | max err / tol | CPU s |")
        print("|---|---|---|---|---|---|")
        for name, r in (("base", base), ("now", now)):
            print(
                f"| {name} | {r['status']} | {r['steps']} | {r['rejected']} | {r['ratio']:.2f} | {r['seconds']:.2f} |"
            )
    elif part == "small":
        print("\n## Adaptive D^1e-4 y = -y\n")
        for name, r in (("base", base), ("now", now)):
            print(f"- {name}: status {r['status']}, {r['steps']} steps: {r['message']}")


def _median(xs: list[float]) -> float:
    return statistics.median(xs)


def _fastest(uniform: list[dict], key: str, target: float) -> dict | None:
    """The uniform run of least median CPU time whose error ``key`` (``em`` max norm, ``ef`` at T)
    is <= target."""
    ok = [u for u in uniform if u[key] <= target]
    return min(ok, key=lambda u: _median(u["times"])) if ok else None


def _ratios(a: dict, u: dict) -> list[float]:
    """Adaptive / uniform CPU time per round (the two ran in the same round)."""
    return [x / y for x, y in zip(a["times"], u["times"], strict=True)]


def _line(x: list[float], y: list[float]) -> tuple[float, float]:
    """Least-squares ``(slope, intercept)`` of ``y`` against ``x``."""
    mx, my = sum(x) / len(x), sum(y) / len(y)
    sxx = sum((a - mx) ** 2 for a in x)
    slope = sum((a - mx) * (b - my) for a, b in zip(x, y, strict=True)) / sxx
    return slope, my - slope * mx


def _at_error(uniform: list[dict], target: float) -> tuple[str, float, list[float]] | None:
    """The uniform method that reaches max-norm error ``target`` in the least CPU time, its N and
    CPU times per round interpolated on its log-log curve between the last N above the target and
    the first at or below it (the first N of the sweep where that one already reaches it), or
    None where no method reaches it: the uniform cost at EQUAL error, free of the N = 2^k grid."""
    best = None
    for m in UNIFORM_METHODS:
        pts = sorted((u for u in uniform if u["method"] == m), key=lambda u: u["N"])
        i = next((k for k, u in enumerate(pts) if u["em"] <= target), None)
        if i is None:
            continue
        if i == 0:
            n, times = float(pts[0]["N"]), list(pts[0]["times"])
        else:
            lo, hi = pts[i - 1], pts[i]
            w = math.log(target / lo["em"]) / math.log(hi["em"] / lo["em"])

            def between(x: float, y: float, w: float = w) -> float:
                return math.exp(math.log(x) + w * (math.log(y) - math.log(x)))

            n = between(lo["N"], hi["N"])
            times = [between(x, y) for x, y in zip(lo["times"], hi["times"], strict=True)]
        if best is None or _median(times) < _median(best[2]):
            best = (m, n, times)
    return best


def report_catalogue(base: dict | None, now: dict) -> None:
    codes = [("base", base), ("now", now)] if base is not None else [("now", now)]
    mode = "compiled rhs (numba)" if now.get("compiled") else "Python rhs"
    print(
        f"\n## Catalogue ({mode}): adaptive pece against the fastest uniform run at its error\n\n"
        f"CPU s: median of {now.get('repeat')} rounds (runs in turns within each round); ratio: adaptive / "
        "that uniform run per round, median [min-max]\n"
    )
    print(
        "| problem | rtol | code | steps | max err | err at T | CPU s | fastest uniform at max err | ratio | "
        "fastest uniform at err at T | ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    rows_by_code = {name: r["rows"] for name, r in codes}
    names = [r["problem"] for r in now["rows"]]
    for j, problem in enumerate(names):
        for i in range(len(ADAPTIVE_TOLS)):
            for name, _ in codes:
                r = rows_by_code[name][j]
                a = r["adaptive"][i]
                cells = []
                for key in ("em", "ef"):
                    u = _fastest(r["uniform"], key, a[key])
                    if u is None:
                        cells.append("none reaches it | -")
                        continue
                    q = _ratios(a, u)
                    cells.append(
                        f"{u['method']} N={u['N']} {_median(u['times']):.4f} s | "
                        f"{_median(q):.2f} [{min(q):.2f}-{max(q):.2f}]"
                    )
                print(
                    f"| {problem} | {a['x']:.0e} | {name} | {a['N']} | {a['em']:.1e} | {a['ef']:.1e} | "
                    f"{_median(a['times']):.4f} | " + " | ".join(cells) + " |"
                )
    print(
        "\n## Steps against cost per step at equal max-norm error (now): adaptive steps / the fastest "
        "uniform run's, and CPU per step (median time / steps); then the uniform cost interpolated to "
        "the adaptive run's error (log-log between N and N/2 of each method, the cheapest method)\n"
    )
    print(
        "| problem | rtol | adaptive steps | fastest uniform | steps ratio | adaptive us/step | "
        "uniform us/step | per-step ratio | time ratio | interpolated: method, N | steps ratio | time ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in now["rows"]:
        for a in r["adaptive"]:
            u = _fastest(r["uniform"], "em", a["em"])
            if u is None:
                print(
                    f"| {r['problem']} | {a['x']:.0e} | {a['N']} | none reaches it | - | - | - | - | - | - | - | - |"
                )
                continue
            sa, su = _median(a["times"]) / a["N"], _median(u["times"]) / u["N"]
            m, n, times = _at_error(r["uniform"], a["em"]) or ("-", math.nan, [math.nan])
            q = [x / y for x, y in zip(a["times"], times, strict=True)]
            print(
                f"| {r['problem']} | {a['x']:.0e} | {a['N']} | {u['method']} N={u['N']} | {a['N'] / u['N']:.2f} | "
                f"{sa * 1e6:.1f} | {su * 1e6:.2f} | {sa / su:.1f} | {_median(_ratios(a, u)):.2f} | "
                f"{m}, {n:.0f} | {a['N'] / n:.2f} | {_median(q):.2f} [{min(q):.2f}-{max(q):.2f}] |"
            )
    print(
        "\n## CPU = fixed + marginal x steps, least squares over each sweep's medians (now): fixed ms, "
        "marginal us/step\n"
    )
    print("| problem | adaptive pece | " + " | ".join(UNIFORM_METHODS) + " |")
    print("|---|---|" + "---|" * len(UNIFORM_METHODS))
    for r in now["rows"]:
        cells = []
        for runs in [r["adaptive"]] + [
            [u for u in r["uniform"] if u["method"] == m] for m in UNIFORM_METHODS
        ]:
            n = [float(u["N"]) for u in runs]
            t = [_median(u["times"]) for u in runs]
            slope, fixed = _line(n, t)
            cells.append(f"{fixed * 1e3:.2f} + {slope * 1e6:.2f}")
        print(f"| {r['problem']} | " + " | ".join(cells) + " |")
    print(
        "\n## Compiled paths that ran: uniform runs whose scheme called a compiled kernel, the "
        "adaptive runs' steps taken in a compiled loop, and the calls and CPU share of the adaptive "
        "engine's factor computation in Python (absorb_factors calls + lattice-table blocks filled, "
        "one extra run each, timed)\n"
    )
    print(
        "| problem | code | "
        + " | ".join(UNIFORM_METHODS)
        + " | adaptive: compiled-loop steps / steps | adaptive: absorb_factors calls + table blocks, share of CPU |"
    )
    print("|---|---|" + "---|" * len(UNIFORM_METHODS) + "---|---|")
    for j, problem in enumerate(names):
        for name, _ in codes:
            r = rows_by_code[name][j]
            cells = []
            for m in UNIFORM_METHODS:
                mine = [u for u in r["uniform"] if u["method"] == m]
                cells.append(f"{sum(1 for u in mine if u['uniform_calls'] > 0)}/{len(mine)}")
            loops = ", ".join(f"{a['loop_steps']}/{a['N']}" for a in r["adaptive"])
            factors = ", ".join(
                f"{a['factor_calls']}+{a.get('factor_blocks', 0)} {a['factor_s'] / a['probe_s']:.0%}"
                if a.get("probe_s")
                else "-"
                for a in r["adaptive"]
            )
            print(f"| {problem} | {name} | " + " | ".join(cells) + f" | {loops} | {factors} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--base", default="a446996", help="base commit (git archive of this repository)")
    ap.add_argument("--base-dir", default=None, help="an extracted base tree instead of --base")
    ap.add_argument("--parts", default="step,rtol8,rebound,startup,stiff,small")
    ap.add_argument(
        "--compiled",
        action="store_true",
        help="catalogue: each rhs compiled with numba (benchmarks/compiled_catalogue.py)",
    )
    ap.add_argument("--repeat", type=int, default=5, help="catalogue: timed rounds per problem (default 5)")
    ap.add_argument(
        "--problems",
        default=None,
        help="catalogue: some problems only (comma-separated names or their starts: relax-a0.5,multi-order)",
    )
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(work(args.worker)))
        return
    parts = [p for p in args.parts.split(",") if p]
    bad = [p for p in parts if p not in PARTS]
    if bad:
        raise SystemExit(f"--parts: unknown {', '.join(bad)}; choose from {', '.join(PARTS)}")
    if args.repeat < 1:
        raise SystemExit(f"--repeat must be >= 1, got {args.repeat}")
    no_base = args.base_dir is None and args.base.lower() == "none"
    if no_base and parts != ["catalogue"]:
        raise SystemExit("--base none: only with --parts catalogue (the other parts compare two trees)")
    problems = [q for q in (args.problems or "").split(",") if q] or None
    catalogue = "catalogue:" + json.dumps(dict(compiled=args.compiled, repeat=args.repeat, problems=problems))
    with tempfile.TemporaryDirectory() as tmp:
        base_dir = args.base_dir
        if base_dir is None and not no_base:
            archive = subprocess.run(
                ["git", "-C", HERE, "archive", args.base], capture_output=True, check=True
            )
            subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
            base_dir = tmp
        print(f"base {'none' if no_base else args.base_dir or args.base} against the working tree {HERE}")
        for part in parts:
            print(f"\n[{part}] load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
            job = catalogue if part == "catalogue" else part
            b = None if base_dir is None else run_in(base_dir, job)
            n = run_in(HERE, job)
            if part == "catalogue":
                if "failed" in n or (b is not None and "failed" in b):
                    print(
                        f"\ncatalogue: base {'-' if b is None else b.get('failed', 'ok')}; now {n.get('failed', 'ok')}"
                    )
                else:
                    report_catalogue(b, n)
            else:
                assert b is not None
                report(part, b, n)
            sys.stdout.flush()
        print(f"\nload average at the end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
