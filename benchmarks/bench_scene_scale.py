"""Cost per step of large scenes with local contact events (not a test).

    python benchmarks/bench_scene_scale.py [--n 300 1000 3000] [--big] [--steps 200] [--warm 100]

A 3-D box of N polydisperse beads (:func:`fode.scenes.packing.packing`: lattice with jitter,
spacing 1.02, polydispersity 0.2, every bead at 0.2 m/s in a random direction, seeded) under
gravity: a dense granular gas that collides and settles, so that onsets and releases happen in
every step. Each N runs twice at the same step h (the linear law's default step, within the
fractional law's stability limit): the linear spring-dashpot of the packing, and the fractional
law (alpha = 0.3, the same k and c). The engine is :class:`fode.scenes.local_events.
LocalEventEngine` (``simulate(..., events="local")``); ``--warm`` steps are run first (contacts
form), then ``--steps`` steps are timed (CPU time of this process), the two laws' runs taking
turns of ``--block`` steps (a change of the machine's load falls on both). Printed per N and
law: CPU per step, active contacts per step, onsets in the timed steps, neighbour-list rebuilds; then
the cost exponent between successive N (log cost ratio over log N ratio) and from the smallest
to the largest N, and the fractional/linear cost ratio per N. ``--big`` adds N = 10^4.
"""

# ruff: noqa: E402  (the thread settings come before numpy is imported)
from __future__ import annotations

import os

# one thread, as LAMMPS runs here: a multi-threaded BLAS product (the fractional memory's
# known part at ~10^4 columns) on busy cores costs 2x the CPU time of one thread
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import math
import time

import numpy as np

from fode.contact.laws import Fractional
from fode.scenes.local_events import LocalEventEngine
from fode.scenes.packing import packing
from fode.scenes.simulate import check_step_stability, default_step


def box(n: int, alpha: float | None):
    """The box of ``n`` beads; with ``alpha`` the fractional law on the packing's k, c."""
    scene = packing(
        n, dim=3, method="lattice", spacing=1.02, jitter=0.5, polydispersity=0.2, speed=0.2, seed=7
    )
    if alpha is None:
        return scene
    from dataclasses import replace

    pl, wl = scene.particle_law, scene.plate_law
    return replace(scene, particle_law=Fractional(pl.k, pl.c, alpha), plate_law=Fractional(wl.k, wl.c, alpha))


def measure(scenes, h: float, warm: int, steps: int, block: int) -> list[dict]:
    """Cost per step of each scene's run: ``warm`` steps, then ``steps`` timed steps, taken in
    turns of ``block`` steps per scene (a change of the machine's load falls on all)."""
    engines = [LocalEventEngine(scene, h, record_every=10**9) for scene in scenes]
    for engine in engines:
        engine.run(warm * h)
    start = [(len(e.records), e.contact_steps, e.n_builds, e.nsteps) for e in engines]
    cpu = [0.0] * len(engines)
    done = 0
    while done < steps:
        done = min(done + block, steps)
        for k, engine in enumerate(engines):
            t0 = time.process_time()
            engine.run((warm + done) * h)
            cpu[k] += time.process_time() - t0
    rows = []
    for engine, (n_rec, c0, b0, s0), t in zip(engines, start, cpu, strict=True):
        taken = engine.nsteps - s0
        rows.append(
            {
                "cpu_step": t / taken,
                "contacts": (engine.contact_steps - c0) / taken,
                "onsets": len(engine.records) - n_rec,
                "rebuilds": engine.n_builds - b0,
                "listed": engine.li.size + engine.qi.size,
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[300, 1000, 3000])
    ap.add_argument("--big", action="store_true", help="add N = 10^4")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--warm", type=int, default=100)
    ap.add_argument("--alpha", type=float, default=0.3)
    ap.add_argument("--block", type=int, default=20, help="steps per turn of the two laws")
    args = ap.parse_args()
    ns = sorted(set(args.n + ([10_000] if args.big else [])))
    print(f"load: {os.getloadavg()[0]:.2f} (1-min average) on {os.cpu_count()} cores")
    rows = {}
    for n in ns:
        lin, frac = box(n, None), box(n, args.alpha)
        h = min(default_step(lin), default_step(frac))
        check_step_stability(frac, h)
        labels = ("linear", f"fractional a={args.alpha:g}")
        for label, r in zip(labels, measure((lin, frac), h, args.warm, args.steps, args.block), strict=True):
            rows[(n, label)] = r
            print(
                f"N = {n:6d} {label:<18} h = {h:.3g} s  CPU/step {1e3 * r['cpu_step']:8.3f} ms  "
                f"active contacts {r['contacts']:8.1f}  onsets {r['onsets']:6d}  listed pairs {r['listed']:7d}  "
                f"rebuilds {r['rebuilds']}",
                flush=True,
            )
    labels = ["linear", f"fractional a={args.alpha:g}"]
    for label in labels:
        cost = np.array([rows[(n, label)]["cpu_step"] for n in ns])
        parts = [
            f"{ns[k]}->{ns[k + 1]}: {math.log(cost[k + 1] / cost[k]) / math.log(ns[k + 1] / ns[k]):.2f}"
            for k in range(len(ns) - 1)
        ]
        if len(ns) > 1:
            whole = math.log(cost[-1] / cost[0]) / math.log(ns[-1] / ns[0])
            print(f"cost exponent, {label}: {', '.join(parts)}; {ns[0]}->{ns[-1]}: {whole:.2f}")
    for n in ns:
        ratio = rows[(n, labels[1])]["cpu_step"] / rows[(n, labels[0])]["cpu_step"]
        print(f"N = {n:6d} fractional / linear cost per step: {ratio:.2f}")


if __name__ == "__main__":
    main()
