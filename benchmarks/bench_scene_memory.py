"""Memory of a scene run against simulated time (not a test).

    python benchmarks/bench_scene_memory.py [--n 150] [--dim 3] [--t-end 0.02 0.05 0.1]
                                            [--record-every 1000000000] [--scene FILE]
    python benchmarks/bench_scene_memory.py --samples 20 --n 1000 --t-end 0.01
                                            [--stream] [--plot FILE.png] [--json FILE]

A poured packing of ``--n`` polydisperse beads (:func:`fode.scenes.packing.packing`, seed 1,
volume fraction 0.2) falls into its box; each ``--t-end`` is one run in a fresh process
(``record_every`` decimates the stored states). Per run: steps, located events, stored
states, their bytes (``x``, ``v`` and the energies of the result), the peak RSS of the
process and its growth over the RSS before the run (imports and scene loaded), and the wall
time. The scene goes to the child as a scene file, so that ``--python`` can point at another
checkout's interpreter (``--pythonpath OLD_CHECKOUT``) for a before/after comparison.

``--samples K``: one run to the (one) ``--t-end`` (``--steps-per-contact``: its step), its resident memory (RSS, from
``/proc/self/statm``) sampled at K + 1 evenly spaced simulated times (a ``stop_when`` callback
that never stops the run), printed as a table (simulated time, wall time, steps, contacts so
far and active, RSS and its growth over the RSS before the run), written as JSON (``--json``)
and drawn against simulated time (``--plot``). ``--stream``: the kept states stream to a
temporary folder (``simulate(..., trajectory_dir=...)``).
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
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
stored = res.x.nbytes + res.v.nbytes + sum(v.nbytes for v in res.energies.values())
print(json.dumps({"t_end": t_end, "status": res.status, "nsteps": res.nsteps,
                  "events": len(res.events), "stored_states": len(res.t),
                  "stored_MB": stored / 1e6, "peak_rss_MB": peak * 1024 / 1e6,
                  "rss_growth_MB": (peak - before) * 1024 / 1e6, "wall_s": wall,
                  "fode": fode.__file__}))
"""


SAMPLED = r"""
import json, os, resource, sys, tempfile, time
import fode
from fode.scenes import read_scene, simulate
scene = read_scene(sys.argv[1])
t_end, every, k, stream = float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5] == "1"
spc = int(sys.argv[6]) if sys.argv[6] != "None" else None
page = os.sysconf("SC_PAGE_SIZE")
def rss_mb():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * page / 1e6
rows, state = [], {"next": 0, "steps": 0}
before = rss_mb()
start = time.perf_counter()
def sample(t, x, v, n_active):
    state["steps"] += 1
    while state["next"] <= k and t >= state["next"] * t_end / k * (1 - 1e-12):
        rows.append({"t": t, "wall_s": time.perf_counter() - start, "steps": state["steps"],
                     "active": n_active, "rss_MB": rss_mb()})
        state["next"] += 1
    return None
rows.append({"t": 0.0, "wall_s": 0.0, "steps": 0, "active": 0, "rss_MB": before})
state["next"] = 1
with tempfile.TemporaryDirectory() as tmp:
    res = simulate(scene, t_end, record_every=every, max_work=None, stop_when=sample,
                   steps_per_contact=spc, trajectory_dir=os.path.join(tmp, "traj") if stream else None)
    for row in rows:  # contacts begun by then (the table holds every contact's onset)
        row["contacts"] = sum(c.t_on <= row["t"] for c in res.contacts)
print(json.dumps({"t_end": t_end, "status": res.status, "message": res.message, "nsteps": res.nsteps,
                  "contacts": len(res.contacts), "stored_states": len(res.t), "rss_before_MB": before,
                  "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e6,
                  "wall_s": time.perf_counter() - start, "rows": rows, "fode": fode.__file__,
                  "n": scene.n_particles, "dim": scene.dim, "record_every": every, "stream": stream,
                  "h": res.h, "steps_per_contact": spc}))
"""


def _sampled(args, path: Path, env: dict) -> None:
    """``--samples``: one run, RSS against simulated time (table, JSON, figure)."""
    out = subprocess.run(
        [
            args.python,
            "-c",
            SAMPLED,
            str(path),
            repr(args.t_end[0]),
            str(args.record_every),
            str(args.samples),
            "1" if args.stream else "0",
            str(args.steps_per_contact),
        ],
        capture_output=True,
        text=True,
        check=True,
        cwd=path.parent,
        env=env,
    )
    run = json.loads(out.stdout.strip().splitlines()[-1])
    print(
        f"{run['n']} beads, {run['dim']}-D, t_end = {run['t_end']:g} s, record_every = {run['record_every']}, "
        f"stream = {run['stream']}, h = {run['h']:.3g} s; status {run['status']} ({run['message']}); "
        f"fode from {run['fode']}"
    )
    print(
        f"{'t [s]':>10} {'wall [s]':>9} {'steps':>7} {'contacts':>9} {'active':>7} {'RSS [MB]':>9} "
        f"{'growth [MB]':>12} {'per contact [kB]':>17}"
    )
    for r in run["rows"]:
        print(
            f"{r['t']:>10.4g} {r['wall_s']:>9.1f} {r['steps']:>7} {r['contacts']:>9} {r['active']:>7} "
            f"{r['rss_MB']:>9.1f} {r['rss_MB'] - run['rss_before_MB']:>12.1f} "
            + (
                f"{(r['rss_MB'] - run['rss_before_MB']) * 1e3 / r['contacts']:>17.2f}"
                if r["contacts"] >= 1000
                else f"{'-':>17}"
            )
        )
    print(
        f"peak RSS {run['peak_rss_MB']:.1f} MB (before the run {run['rss_before_MB']:.1f} MB); "
        f"{run['nsteps']} steps, {run['contacts']} contacts, {run['stored_states']} stored states, "
        f"{run['wall_s']:.1f} s wall"
    )
    if args.json:
        from fode.outputs import write_json

        write_json(args.json, run, indent=1)
        print(f"wrote {args.json}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from fode.outputs import save_figure

        t = [r["t"] * 1e3 for r in run["rows"]]
        fig, ax = plt.subplots(figsize=(6.4, 4.0), layout="constrained")
        ax.plot(t, [r["rss_MB"] for r in run["rows"]], "o-", color="C0", label="resident memory (RSS)")
        ax.axhline(run["rss_before_MB"], color="0.5", ls=":", label="RSS before the run")
        ax.set_xlabel("simulated time [ms]")
        ax.set_ylabel("RSS [MB]")
        ax.set_ylim(bottom=0)
        ax2 = ax.twinx()
        ax2.plot(t, [r["contacts"] for r in run["rows"]], "s--", color="C1", ms=3, label="contacts so far")
        ax2.set_ylabel("contacts begun so far", color="C1")
        ax2.set_ylim(bottom=0)
        lines = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
        ax.legend(lines, [h.get_label() for h in lines], loc="lower right")
        ax.set_title(
            f"{run['n']} beads ({run['dim']}-D poured packing), h = {run['h']:.3g} s, "
            f"record_every = {run['record_every']:g}" + (", streamed" if run["stream"] else ""),
            fontsize=10,
        )
        save_figure(fig, args.plot, dpi=120)
        print(f"wrote {args.plot}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=150)
    ap.add_argument("--dim", type=int, default=3)
    ap.add_argument("--t-end", type=float, nargs="+", default=[0.02, 0.05, 0.1])
    ap.add_argument("--record-every", type=int, default=10**9)
    ap.add_argument("--scene", help="a scene file to run instead of the packing")
    ap.add_argument("--python", default=sys.executable, help="interpreter of the runs")
    ap.add_argument("--pythonpath", help="PYTHONPATH of the runs (another checkout's fode)")
    ap.add_argument("--samples", type=int, help="one run, its RSS sampled at this many simulated times")
    ap.add_argument("--stream", action="store_true", help="with --samples: stream the kept states to disk")
    ap.add_argument(
        "--steps-per-contact", type=int, help="with --samples: h = t_c / this (default: the scene's, 50)"
    )
    ap.add_argument("--plot", help="with --samples: PNG of RSS against simulated time")
    ap.add_argument("--json", help="with --samples: the samples as JSON")
    args = ap.parse_args()
    if args.samples is not None and (args.samples < 1 or len(args.t_end) != 1):
        ap.error("--samples needs an integer >= 1 and one --t-end")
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
        env = {**os.environ, **({"PYTHONPATH": args.pythonpath} if args.pythonpath else {})}
        if args.samples is not None:
            _sampled(args, path, env)
            return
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
