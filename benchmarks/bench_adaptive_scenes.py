"""Scenes: error-controlled stepping (rtol) against fixed steps at equal accuracy of the energy
ratio, in one run.

    python benchmarks/bench_adaptive_scenes.py [--np 10] [--quick]

For each scene (Fig. 5, and the Fig. 7 column with the linear, Walton-Braun and fractional
laws) the reference ratio is an error-controlled run at ``rtol = 1e-9``; fixed steps at 50
(the default), 100 and 200 steps per binary contact time and error-controlled runs at
``rtol = 1e-3 .. 1e-6`` are measured against it (steps, steps per contact time, wall time).
The reference run is printed first (its ratio and steps; a failed reference stops the
benchmark). The last line of each scene names the cheapest error-controlled run that is at
least as accurate as the fixed default, with its ratio of steps and of wall time.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from fode.scenes.paper import column_scene, column_time
from fode.scenes.simulate import default_step, simulate
from fode.scenes.toml_io import load_scene_file

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--np", type=int, default=10, help="particles of the Fig. 7 column")
    ap.add_argument("--quick", action="store_true", help="Fig. 5 and the fractional column only")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    scene5, sim = load_scene_file(ROOT / "fode/scenes/data/fig5_switching.toml")
    t5 = float(sim.get("t_end", 0.12)) if isinstance(sim, dict) else 0.12
    cases = [("Fig. 5", scene5, t5)]
    laws = (
        [("fractional", 0.026)]
        if args.quick
        else [("linear", None), ("walton-braun", None), ("fractional", 0.026), ("fractional", 0.2)]
    )
    for law, a in laws:
        name = f"Fig. 7 column np={args.np} {law}" + (f" a={a}" if a is not None else "")
        cases.append((name, column_scene(args.np, law, alpha=a), column_time(args.np)))
    print("| scene | run | E ratio error | steps | steps per t_c | wall s |")
    print("|---|---|---|---|---|---|")
    for name, scene, t_end in cases:
        t_c = 50 * default_step(scene, 50)
        ref_run = simulate(scene, t_end, rtol=1e-9, max_work=None)
        ref = ref_run.energy_ratio
        if ref_run.status < 0 or not np.isfinite(ref):
            sys.exit(f"{name}: the reference run (rtol = 1e-9) failed: {ref_run.message}")
        print(
            f"| {name} | reference rtol 1e-9: E ratio {ref:.10f} | | {ref_run.nsteps} | | {ref_run.wall_time:.2f} |"
        )
        rows = []
        for spc in (50, 100, 200):
            r = simulate(scene, t_end, steps_per_contact=spc, max_work=None)
            rows.append((f"fixed {spc}/t_c", abs(r.energy_ratio - ref), r.nsteps, r.wall_time, r.status))
        for rt in (1e-3, 1e-4, 1e-5, 1e-6):
            r = simulate(scene, t_end, rtol=rt, max_work=None)
            rows.append((f"rtol {rt:.0e}", abs(r.energy_ratio - ref), r.nsteps, r.wall_time, r.status))
        for run, err, n, wall, status in rows:
            flag = "" if status >= 0 else f" (status {status})"
            print(
                f"| {name} | {run}{flag} | {err:.2e} | {n} | {n * t_c / t_end:.1f} | {wall:.2f} |", flush=True
            )
        fixed = rows[0]
        good = [r for r in rows[3:] if r[1] <= fixed[1] and r[4] >= 0]
        if good:
            best = min(good, key=lambda r: r[2])
            print(
                f"| {name} | **{best[0]} as accurate as fixed 50/t_c** | {best[1]:.2e} vs {fixed[1]:.2e} | "
                f"{best[2] / fixed[2]:.2f}x steps | | {best[3] / fixed[3]:.2f}x wall |",
                flush=True,
            )
        else:
            print(f"| {name} | no rtol down to 1e-6 as accurate as fixed 50/t_c | | | | |", flush=True)


if __name__ == "__main__":
    main()
