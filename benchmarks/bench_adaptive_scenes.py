"""Scenes: error-controlled stepping (rtol) against the fixed default (50 steps per binary
contact time), energy ratio, steps and wall time, in one run.

    python benchmarks/bench_adaptive_scenes.py [--rtol 1e-5 1e-6] [--np 20]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from fode.scenes.paper import column_scene, column_time
from fode.scenes.simulate import simulate
from fode.scenes.toml_io import load_scene_file

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtol", type=float, nargs="+", default=[1e-5, 1e-6])
    ap.add_argument("--np", type=int, default=10, help="particles of the Fig. 7 column")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    scene5, sim = load_scene_file(ROOT / "fode/scenes/data/fig5_switching.toml")
    cases = [
        ("fig5", scene5, float(sim.get("t_end", 0.12)) if isinstance(sim, dict) else 0.12),
        (f"fig7 column np={args.np}", column_scene(args.np, "fractional", alpha=0.2), column_time(args.np)),
    ]
    for name, scene, t_end in cases:
        ref = simulate(scene, t_end)
        print(
            f"{name}: t_end = {t_end:g}; fixed default: E ratio {ref.energy_ratio:.8f}, "
            f"{ref.n_steps} steps, {ref.wall_time:.2f} s"
        )
        for r in args.rtol:
            res = simulate(scene, t_end, rtol=r)
            print(
                f"  rtol {r:g}: E ratio {res.energy_ratio:.8f} (diff {res.energy_ratio - ref.energy_ratio:+.2e}), "
                f"{res.n_steps} steps ({res.n_steps / ref.n_steps:.2f}x), {res.wall_time:.2f} s "
                f"({res.wall_time / ref.wall_time:.2f}x), status {res.status}"
            )


if __name__ == "__main__":
    main()
