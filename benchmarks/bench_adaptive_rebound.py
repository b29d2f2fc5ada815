"""Rebound: error-controlled (rtol) against the fixed-step default (contact-time scale / 8000),
accuracy against the Mittag-Leffler / closed-form values and CPU time, in one run.

    python benchmarks/bench_adaptive_rebound.py [--rtol 1e-8] [--repeat 5] [--base 7f1edd2 | --base-dir DIR]

Issue 17's target: at rtol = 1e-8, e within 1e-7 of the Mittag-Leffler value (mpmath,
:func:`fode.contact.analytic.analytic_rebound`) in at most the fixed default's time. The
cases are ``Fractional(1e5, 10, a)`` (a = 0.2, 0.3, 0.4), m = 0.01 kg, v = 1 m/s, without and with
gravity, and the linear law. Times are CPU seconds (``time.process_time``: the runs are
single-threaded, and a shared machine's load disturbs them far less than wall time), the best of
``--repeat`` runs with the fixed and the error-controlled run alternating, so that both see the
same load. ``e err`` is ``|e - e_ref|``; ``tc err`` the relative error of the contact time;
``E err`` is the work's error against the energy balance
``m v^2 (1 - e_ref^2) / 2`` (without gravity). ``zd max`` and ``z max`` (fractional law) are
the largest errors along the run of the overlap rate and the overlap, over ``v`` and ``v T``
(``T`` the contact-time scale), against the Mittag-Leffler trajectory
(:func:`fode.contact.analytic.fractional_trajectory`, mpmath) at ``--points`` of the run's
nodes evenly spread (0: not computed): the error control holds these, not e, at the tolerance,
while the fixed default's e is far nearer than its trajectory (its errors cancel at the
release). With ``--base`` (a commit, extracted by ``git archive``) or ``--base-dir`` (an
extracted tree) each case runs once more under that code, in a subprocess, right after this
tree's, and the table gains its ratios.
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
K, C, M, V = 1.0e5, 10.0, 0.01, 1.0


def cases() -> list[tuple[str, float | None, float]]:
    out: list[tuple[str, float | None, float]] = [
        ("fractional", a, g) for a in (0.2, 0.3, 0.4) for g in (0.0, 9.81)
    ]
    return out + [("linear", None, 0.0), ("linear", None, 9.81)]


def trajectory_errors(law, g: float, res, points: int) -> tuple[float | None, float | None]:
    """``(max |zdot - zdot_ref| / v, max |z - z_ref| / (v T))`` at ``points`` of the run's nodes
    (the Mittag-Leffler trajectory, mpmath; ``T`` the contact-time scale); None without a
    reference (not a fractional law, or ``points`` 0)."""
    import numpy as np

    from fode.contact import Fractional
    from fode.contact.analytic import fractional_trajectory
    from fode.contact.rebound import contact_time_scale

    if not (isinstance(law, Fractional) and points > 0):
        return None, None
    nodes = np.unique(np.linspace(0, res.t.size - 1, points).round().astype(int))
    z, zd, _ = fractional_trajectory(law.k, law.c, law.alpha, M, V, res.t[nodes], gravity=g)
    scale = contact_time_scale(law, M, V)
    zd_err = float(np.max(np.abs(res.overlap_rate[nodes] - zd))) / V
    z_err = float(np.max(np.abs(res.overlap[nodes] - z))) / (V * scale)
    return zd_err, z_err


def work(name: str, alpha: float | None, g: float, rtol: float, repeat: int, points: int = 0) -> dict:
    from fode.contact import Fractional, LinearSpringDashpot
    from fode.contact.analytic import analytic_rebound
    from fode.contact.rebound import rebound

    law = Fractional(K, C, alpha) if name == "fractional" else LinearSpringDashpot(K, C)
    ref = analytic_rebound(law, M, V, gravity=g)
    runs = {
        "fixed": lambda: rebound(law, M, V, gravity=g),
        "rtol": lambda: rebound(law, M, V, gravity=g, rtol=rtol),
    }
    best = {key: float("inf") for key in runs}
    res = {}
    for _ in range(repeat):
        for key, fn in runs.items():
            t0 = time.process_time()
            res[key] = fn()
            best[key] = min(best[key], time.process_time() - t0)
    out = {}
    for key, r in res.items():
        e_work = None
        if g == 0.0:
            e_work = abs(r.energy_dissipated - 0.5 * M * V * V * (1.0 - ref.restitution**2))
        released = bool(r.released and ref.released)
        zd_max, z_max = trajectory_errors(law, g, r, points)
        out[key] = dict(
            zd_max=zd_max,
            z_max=z_max,
            released=released,
            agree=r.released == ref.released,
            e_err=abs(r.restitution - ref.restitution),
            tc_err=abs(r.contact_time / ref.contact_time - 1.0) if released else None,
            E_err=e_work,
            steps=r.nsteps,
            nfev=r.nfev,
            seconds=best[key],
        )
    return out


def _fmt(x: float | None) -> str:
    return f"{x:8.1e}" if x is not None else f"{'-':>8}"


def run_under(root: str, case: tuple, rtol: float, repeat: int, points: int) -> dict:
    env = dict(os.environ, PYTHONPATH=root)
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", json.dumps([*case, rtol, repeat, points])]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tempfile.gettempdir())
    if done.returncode:
        return {"failed": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "failed"}
    return json.loads(done.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--base", default=None, help="a base commit to compare with (git archive)")
    ap.add_argument("--base-dir", default=None, help="an extracted base tree instead of --base")
    ap.add_argument("--points", type=int, default=200, help="nodes of the trajectory errors (0: none)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        name, alpha, g, rtol, repeat, points = json.loads(args.worker)
        print(json.dumps(work(name, alpha, g, rtol, repeat, points)))
        return
    base_dir = args.base_dir
    tmp = None
    if base_dir is None and args.base:
        tmp = tempfile.TemporaryDirectory()
        base_dir = tmp.name
        archive = subprocess.run(["git", "-C", HERE, "archive", args.base], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", base_dir], input=archive.stdout, check=True)
    print(f"load average {os.getloadavg()[0]:.2f}; rtol = {args.rtol:g}; CPU s, best of {args.repeat}")
    print(
        f"{'law':>15} {'g':>5} {'code':>5} | {'fixed: e err':>12} {'E err':>8} {'zd max':>8} {'z max':>8} "
        f"{'steps':>6} {'s':>6} | {'rtol: e err':>12} {'E err':>8} {'tc err':>8} {'zd max':>8} {'z max':>8} "
        f"{'steps':>6} {'nfev':>6} {'s':>6} | rtol/fixed"
    )
    roots = [("now", HERE)] + ([("base", base_dir)] if base_dir else [])
    for case in cases():
        name, alpha, g = case
        label = name + (f" a={alpha:g}" if alpha is not None else "")
        times = {}
        for code, root in roots:
            r = run_under(root, case, args.rtol, args.repeat, args.points)
            if "failed" in r:
                print(f"{label:>15} {g:>5g} {code:>5} | failed: {r['failed']}")
                continue
            fx, ad = r["fixed"], r["rtol"]
            times[code] = ad["seconds"]
            if not (fx["agree"] and ad["agree"]):
                print(f"{label:>15} {g:>5g} {code:>5} | released or not, unlike the reference")
            shown = label if fx["released"] else "no release: " + label
            print(
                f"{shown:>15} {g:>5g} {code:>5} | {fx['e_err']:12.2e} {_fmt(fx['E_err'])} "
                f"{_fmt(fx.get('zd_max'))} {_fmt(fx.get('z_max'))} {fx['steps']:6d} {fx['seconds']:6.3f} | "
                f"{ad['e_err']:12.2e} {_fmt(ad['E_err'])} {_fmt(ad['tc_err'])} {_fmt(ad.get('zd_max'))} "
                f"{_fmt(ad.get('z_max'))} {ad['steps']:6d} {ad['nfev']:6d} {ad['seconds']:6.3f} | "
                f"{ad['seconds'] / fx['seconds']:.2f}"
            )
        if len(times) == 2:
            print(f"{'':>15} {'':>5} {'':>5}   rtol run, now / base: {times['now'] / times['base']:.2f}")
    print(f"load average {os.getloadavg()[0]:.2f}")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
