"""Scene benchmarks (not a test): the Fig. 7 sweep on a process pool, and a long column.

    python benchmarks/bench_scenes.py [--workers 2] [--all-np] [--column 1000] [--steps 200]
                                      [--out DIR]

1. Fig. 7 sweep: every law of the figure (linear, Kuwabara-Kono, Walton-Braun, fractional
   alpha = 0.026) and the event-driven reference for np up to 50 (the report's grid by
   default, every np in 1..50 with --all-np) on ``--workers`` processes. Reports the wall
   time, the summed worker time (the serial cost: the ratio of the two is the parallel
   speed-up measured in the same run) and the cost per contact-step.
2. Column: ``--column`` touching beads pressed onto a plate (all contacts active from t = 0),
   ``--steps`` steps with the fractional law (one memory component per contact, SOE history)
   against the same column with the linear law (no memory) as the baseline of the same run;
   cost per contact-step and the ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from fode.contact import Fractional, LinearSpringDashpot
from fode.reproduce.scenes import FIG7_NPS
from fode.scenes import Particle, Plate, Scene, simulate
from fode.scenes.paper import FIG7, FIG7_LAWS, fig7_point
from fode.scenes.sweep import run_sweep, write_results


def fig7_sweep(nps, workers: int) -> dict:
    tasks = [
        {"law": law, "n_particles": n}
        for n in sorted(nps, reverse=True)
        for law in (*FIG7_LAWS, "event-driven")
    ]
    start = time.perf_counter()
    rows = run_sweep(fig7_point, tasks, workers=workers, desc="Fig. 7 sweep")
    wall = time.perf_counter() - start
    md = [r for r in rows if r["law"] != "event-driven"]
    ed = [r for r in rows if r["law"] == "event-driven"]
    worker = sum(r["wall_time_s"] for r in rows)
    csteps = sum(r["contact_steps"] for r in md)
    per_law = {}
    for law in FIG7_LAWS:
        sel = [r for r in md if r["law"] == law]
        t = sum(r["wall_time_s"] for r in sel)
        cs = sum(r["contact_steps"] for r in sel)
        per_law[law] = {
            "worker_s": t,
            "contact_steps": cs,
            "us_per_contact_step": 1e6 * t / cs,
            "max_energy_error": max(r["energy_error"] for r in sel),
        }
    return {
        "runs": len(rows),
        "np_max": max(nps),
        "n_np": len(nps),
        "workers": workers,
        "wall_s": wall,
        "worker_s": worker,
        "speedup": worker / wall,
        "contact_steps": csteps,
        "us_per_contact_step": 1e6 * sum(r["wall_time_s"] for r in md) / csteps,
        "event_driven_s": sum(r["wall_time_s"] for r in ed),
        "per_law": per_law,
        "rows": rows,
    }


def column(n: int, law, steps: int) -> dict:
    r, m = FIG7["radius"], FIG7["mass"]
    parts = [Particle([r * (2 * k + 1)], [-0.5], r, m) for k in range(n)]
    scene = Scene(parts, law, plates=[Plate([0.0], [1.0])], plate_law=law)
    h = FIG7["contact_time"] / 50
    res = simulate(scene, steps * h, h=h, record_every=10**9, max_work=None)  # a measured run
    return {
        "n": n,
        "law": law.name,
        "steps": res.nsteps,
        "contact_steps": res.contact_steps,
        "wall_s": res.wall_time,
        "us_per_contact_step": 1e6 * res.wall_time / res.contact_steps,
        "energy_error": res.energy_error,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--all-np", action="store_true", help="every np in 1..50 (slow)")
    ap.add_argument("--column", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--skip-sweep", action="store_true")
    ap.add_argument("--out", default="fode-bench")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report = {}
    if not args.skip_sweep:
        nps = list(range(1, 51)) if args.all_np else list(FIG7_NPS)
        sw = fig7_sweep(nps, args.workers)
        write_results(sw.pop("rows"), out, "bench_fig7_sweep")
        report["fig7_sweep"] = sw
        print(
            f"Fig. 7 sweep: {sw['runs']} runs (np up to {sw['np_max']}, {sw['n_np']} values, "
            f"4 laws + event-driven) on {sw['workers']} workers: {sw['wall_s']:.1f} s wall, "
            f"{sw['worker_s']:.1f} s summed worker time (speed-up {sw['speedup']:.2f}); "
            f"{sw['contact_steps']} contact-steps, {sw['us_per_contact_step']:.1f} us per "
            f"contact-step; event-driven total {sw['event_driven_s']:.3f} s"
        )
        for law, d in sw["per_law"].items():
            print(
                f"  {law:<14} {d['worker_s']:7.1f} s  {d['contact_steps']:>9} contact-steps  "
                f"{d['us_per_contact_step']:6.1f} us/contact-step  max energy residual "
                f"{d['max_energy_error']:.1e}"
            )
    base = column(args.column, LinearSpringDashpot(*_linear_kc()), args.steps)
    frac = column(args.column, Fractional(*_linear_kc(), 0.3), args.steps)
    report["column"] = {
        "linear": base,
        "fractional": frac,
        "ratio_fractional_over_linear": frac["us_per_contact_step"] / base["us_per_contact_step"],
    }
    for d in (base, frac):
        print(
            f"column of {d['n']} ({d['law']}): {d['steps']} steps, {d['contact_steps']} "
            f"contact-steps in {d['wall_s']:.2f} s = {d['us_per_contact_step']:.2f} us per "
            f"contact-step (energy residual {d['energy_error']:.1e})"
        )
    print(
        f"fractional / linear cost per contact-step: {report['column']['ratio_fractional_over_linear']:.2f}"
    )
    (out / "bench_scenes.json").write_text(json.dumps(report, indent=1, default=str))


def _linear_kc() -> tuple[float, float]:
    lin = LinearSpringDashpot.from_restitution(FIG7["e"], FIG7["contact_time"], FIG7["mass"] / 2)
    return lin.k, lin.c


if __name__ == "__main__":
    main()
