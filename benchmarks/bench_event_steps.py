"""Cost of the local engine's event steps in the small columns, old and new code in one process
(not a test).

    python benchmarks/bench_event_steps.py OLD_LOCAL_EVENTS_PY [--repeats 9] [--np 10 50]

The numpy steps that have events (an onset or a release: ``handle_events`` called) of Fig. 7's
column of np beads (:func:`fode.scenes.paper.column_scene`, h = t_c / 50, the float quiet
steps of :mod:`fode.scenes.local_floats` in between) are captured as copies of the engine
before the step (up to 60 per scene), then each is replayed with the current
:class:`fode.scenes.local_events.LocalEventEngine` and with the one of ``OLD_LOCAL_EVENTS_PY``
(another version of ``fode/scenes/local_events.py``, e.g. from ``git show REV:fode/scenes/
local_events.py > old.py``; the rest of the package is this one's), old and new in turns. Per
step the least wall time over the repeats; printed per scene: the mean over its event steps,
old and new, and new / old.
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import time

import numpy as np

from fode.scenes import local_events
from fode.scenes.paper import FIG7, column_scene, column_time

LAWS = ("linear", "kuwabara-kono", "walton-braun", "fractional")


def event_states(n: int, law: str, limit: int = 60) -> list:
    """Copies of the engine before each of the first ``limit`` steps with events of the column."""
    eng = local_events.LocalEventEngine(column_scene(n, law), FIG7["contact_time"] / 50, record_every=10**9)
    saved: list = []
    step, handle = eng.step, eng.handle_events
    had = [False]

    def capture() -> None:
        snap = copy.deepcopy(eng)
        step()
        if had[0] and len(saved) < limit:
            del snap.step, snap.handle_events  # (the copies step with the class's methods)
            saved.append(snap)
        had[0] = False

    def marked(*args) -> None:
        had[0] = True
        handle(*args)

    eng.step, eng.handle_events = capture, marked  # type: ignore[method-assign]
    eng.run(column_time(n))
    return saved


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old", help="another version of fode/scenes/local_events.py")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--np", type=int, nargs="+", default=[10, 50])
    ap.add_argument("--laws", nargs="+", default=list(LAWS), choices=LAWS)
    args = ap.parse_args()
    spec = importlib.util.spec_from_file_location("fode.scenes._local_events_old", args.old)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot load {args.old!r} as a module")
    old = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(old)
    engines = (("old", old.LocalEventEngine), ("new", local_events.LocalEventEngine))
    print(f"event steps replayed, least of {args.repeats} per step (wall time), old and new in turns")
    for n in args.np:
        for law in args.laws:
            saved = event_states(n, law)
            best = {name: np.full(len(saved), np.inf) for name, _ in engines}
            for _ in range(args.repeats):
                for k, state in enumerate(saved):
                    for name, cls in engines:
                        eng = copy.deepcopy(state)
                        eng.__class__ = cls
                        t0 = time.perf_counter()
                        eng.step()
                        best[name][k] = min(best[name][k], time.perf_counter() - t0)
            o, w = best["old"].mean() * 1e6, best["new"].mean() * 1e6
            print(
                f"  np = {n:3d} {law:<14} {len(saved):3d} event steps: old {o:7.1f} us  new {w:7.1f} us  new/old {w / o:.3f}"
            )


if __name__ == "__main__":
    main()
