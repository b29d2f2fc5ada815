"""Memory of a scene run against simulated time (not a test).

    python benchmarks/bench_scene_memory.py [--n 150] [--dim 3] [--t-end 0.02 0.05 0.1]
                                            [--record-every 1000000000] [--scene FILE]

A poured packing of ``--n`` polydisperse beads (:func:`fode.scenes.packing.packing`, seed 1,
volume fraction 0.2) falls into its box; each ``--t-end`` is one run in a fresh process
(``record_every`` decimates the stored states). Per run: steps, located events, stored
states, their bytes (``x``, ``v`` and the energies of the result), the peak RSS of the
process and its growth over the RSS before the run (imports and scene loaded), and the wall
time. The scene goes to the child as a scene file, so that ``--python`` can point at another
checkout's interpreter (``--pythonpath OLD_CHECKOUT``) for a before/after comparison.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
import fode
from fode.scenes import read_scene, simulate
scene = read_scene(sys.argv[1])
t_end, every = float(sys.argv[2]), int(sys.argv[3])
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
start = time.perf_counter()
res = simulate(scene, t_end, record_every=every, max_work=None)
wall = time.perf_counter() - start
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kB on Linux
stored = res.x.nbytes + res.v.nbytes + sum(v.nbytes for v in res.energies.values())
print(json.dumps({"t_end": t_end, "status": res.status, "nsteps": res.nsteps,
                  "events": len(res.events), "stored_states": len(res.t),
                  "stored_MB": stored / 1e6, "peak_rss_MB": peak / 1e3,
                  "rss_growth_MB": (peak - before) / 1e3, "wall_s": wall,
                  "fode": fode.__file__}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=150)
    ap.add_argument("--dim", type=int, default=3)
    ap.add_argument("--t-end", type=float, nargs="+", default=[0.02, 0.05, 0.1])
    ap.add_argument("--record-every", type=int, default=10**9)
    ap.add_argument("--scene", help="a scene file to run instead of the packing")
    ap.add_argument("--python", default=sys.executable, help="interpreter of the runs")
    ap.add_argument("--pythonpath", help="PYTHONPATH of the runs (another checkout's fode)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.scene:
            path = Path(args.scene)
        else:
            from fode.scenes.packing import packing
            from fode.scenes.toml_write import write_scene

            scene = packing(
                args.n, dim=args.dim, method="poured", polydispersity=0.2, volume_fraction=0.2, seed=1
            )
            path = write_scene(scene, Path(tmp) / "packing.toml")
        print(f"scene {path.name}: record_every = {args.record_every}, interpreter {args.python}")
        print(
            f"{'t_end [s]':>10} {'steps':>7} {'events':>7} {'stored':>7} {'stored MB':>10} "
            f"{'peak RSS MB':>12} {'RSS growth MB':>14} {'wall s':>7}"
        )
        for t_end in args.t_end:
            out = subprocess.run(
                [args.python, "-c", CHILD, str(path), repr(t_end), str(args.record_every)],
                capture_output=True,
                text=True,
                check=True,
                cwd=tmp,  # (not a checkout's folder: sys.path[0] of `python -c` is the cwd)
                env={**os.environ, **({"PYTHONPATH": args.pythonpath} if args.pythonpath else {})},
            )
            row = json.loads(out.stdout.strip().splitlines()[-1])
            if t_end == args.t_end[0]:
                print(f"(fode from {row['fode']})")
            print(
                f"{row['t_end']:>10g} {row['nsteps']:>7} {row['events']:>7} {row['stored_states']:>7} "
                f"{row['stored_MB']:>10.2f} {row['peak_rss_MB']:>12.1f} {row['rss_growth_MB']:>14.1f} "
                f"{row['wall_s']:>7.1f}"
            )


if __name__ == "__main__":
    main()
