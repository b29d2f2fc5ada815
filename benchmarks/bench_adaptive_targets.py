"""Issue 17's adaptive targets, a base commit against the working tree in one run.

    python benchmarks/bench_adaptive_targets.py [--base a446996 | --base-dir DIR]
                                                [--parts step,rtol8,rebound,startup,stiff,small,catalogue]

Each part runs once per code root, in a subprocess with ``PYTHONPATH`` set to that root (the base
commit is extracted with ``git archive`` to a temporary folder), alternating base and now, so the
ratios come from one run under one load (printed). Times are CPU seconds of the run's process,
best of 3 (``time.process_time``), which a shared machine's load disturbs far less than wall time. The reference values are independent of fode's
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
  uniform methods (pece, pi-trap, flmm-trap, flmm-bdf2) at N = 2^5 .. 2^13: for each adaptive run, the wall time of the fastest uniform
  run reaching its max-norm error and its error at T (target: adaptive faster on the max norm,
  at most 1.5x at T).
"""

from __future__ import annotations

import argparse
import json
import os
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
    if part == "catalogue":
        from fode.studies.work_precision import reference_sample

        def run(p, method, **kw):
            jac = (
                {"jac": p.jac}
                if method in ("pi-trap", "flmm-trap", "flmm-bdf2") and p.jac is not None
                else {}
            )
            r, s = _best(lambda: fode.solve(p.fun, p.t_span, p.y0, p.alpha, method=method, **kw, **jac))
            closed = getattr(p, "closed_form", None)
            t, y = r.t, r.y
            if closed is None:
                idx = reference_sample(t.size)
                t, y = t[idx], y[:, idx]
            ref = np.asarray((closed or p.exact)(t), dtype=float)
            err = np.abs(y[: ref.shape[0]] - ref)
            return r.t.size - 1, float(np.max(err)), float(np.max(err[:, -1])), s

        rows = []
        for p in ex.catalogue():
            uni = []
            for method in ("pece", "pi-trap", "flmm-trap", "flmm-bdf2"):
                for k in range(5, 14):
                    N, em, ef, s = run(p, method, n_steps=2**k)
                    uni.append((method, N, em, ef, s))
            ada = []
            for k in range(4, 9):
                N, em, ef, s = run(p, "pece", rtol=10.0**-k, atol=10.0**-k)
                ada.append((10.0**-k, N, em, ef, s))
            rows.append(dict(problem=p.name, uniform=uni, adaptive=ada))
        return dict(rows=rows)
    raise ValueError(part)


# ------------------------------------------------------------------------ driver side ---
def run_in(root: str, part: str) -> dict:
    env = dict(os.environ, PYTHONPATH=root)
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", part]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        return dict(failed=out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "failed")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _fastest(uniform, col, target):
    """Wall time of the fastest uniform run whose error (column ``col``) is <= target."""
    ok = [u for u in uniform if u[col] <= target]
    return min(ok, key=lambda u: u[4]) if ok else None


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
    elif part == "catalogue":
        print("\n## Catalogue: adaptive pece against the fastest uniform run at its error\n")
        print(
            "| problem | rtol | code | steps | max err | err at T | CPU s | fastest uniform at max err | ratio | "
            "fastest uniform at err at T | ratio |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for rb, rn in zip(base["rows"], now["rows"], strict=True):
            for i in range(len(rn["adaptive"])):
                for name, r in (("base", rb), ("now", rn)):
                    tol, N, em, ef, s = r["adaptive"][i]
                    cells = []
                    for col, target in ((2, em), (3, ef)):
                        u = _fastest(r["uniform"], col, target)
                        cells.append(
                            "none reaches it | -"
                            if u is None
                            else f"{u[0]} N={u[1]} {u[4]:.4f} s | {s / u[4]:.2f}"
                        )
                    print(
                        f"| {r['problem']} | {tol:.0e} | {name} | {N} | {em:.1e} | {ef:.1e} | {s:.4f} | "
                        + " | ".join(cells)
                        + " |"
                    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--base", default="a446996", help="base commit (git archive of this repository)")
    ap.add_argument("--base-dir", default=None, help="an extracted base tree instead of --base")
    ap.add_argument("--parts", default="step,rtol8,rebound,startup,stiff,small")
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(work(args.worker)))
        return
    parts = [p for p in args.parts.split(",") if p]
    bad = [p for p in parts if p not in PARTS]
    if bad:
        raise SystemExit(f"--parts: unknown {', '.join(bad)}; choose from {', '.join(PARTS)}")
    with tempfile.TemporaryDirectory() as tmp:
        base_dir = args.base_dir
        if base_dir is None:
            archive = subprocess.run(
                ["git", "-C", HERE, "archive", args.base], capture_output=True, check=True
            )
            subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
            base_dir = tmp
        print(f"base {args.base_dir or args.base} against the working tree {HERE}")
        for part in parts:
            print(f"\n[{part}] load average {os.getloadavg()[0]:.2f}", flush=True)
            b = run_in(base_dir, part)
            n = run_in(HERE, part)
            report(part, b, n)
            sys.stdout.flush()
        print(f"\nload average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
