"""Local against global contact events on the paper's small scenes (not a test).

    python benchmarks/check_local_events.py [--np 2 5 10 20 50] [--laws linear fractional]

Fig. 7: the energy ratio of the column of np beads for each law (:func:`fode.scenes.paper.
fig7_point`, h = t_c / 50) with ``events="global"`` (the whole step cut and re-taken at each
event) and ``events="local"`` (:mod:`fode.scenes.local_events`), and their difference. Fig. 5:
the events of the order-switching scene (:func:`fode.scenes.paper.switching_scene`, default
step) with both, and the largest difference of their times. Then the orders of the event
times: the onset time from the step's cubic Hermite for an oblique 3-D approach (exact root in
closed form) and the release time of a linear head-on contact (exact ``t* + pi / omega_d``).
"""

from __future__ import annotations

import argparse
import math
import os

import numpy as np

from fode.contact.laws import LinearSpringDashpot
from fode.scenes.local_events import hermite_root
from fode.scenes.model import Particle, Scene
from fode.scenes.paper import FIG7_LAWS, fig7_point, switching_scene
from fode.scenes.simulate import simulate


def fig7(nps, laws) -> None:
    print("Fig. 7 energy ratio (h = t_c / 50): global, local, local - global")
    worst = 0.0
    for law in laws:
        for n in nps:
            g = fig7_point(law, n, events="global")
            lo = fig7_point(law, n, events="local")
            d = lo["energy_ratio"] - g["energy_ratio"]
            worst = max(worst, abs(d))
            print(
                f"  {law:<14} np = {n:3d}  {g['energy_ratio']:.8f}  {lo['energy_ratio']:.8f}  {d:+.2e}  ({lo['finality']})"
            )
    print(f"  largest |local - global|: {worst:.2e}")


def fig5() -> None:
    scene = switching_scene()
    g = simulate(scene, 0.15, events="global")
    lo = simulate(scene, 0.15, events="local")
    same = [e.kind for e in g.events] == [e.kind for e in lo.events]
    print(f"Fig. 5 (h = {g.h:.3g} s): {len(g.events)} events, same kinds and order: {same}")
    if same:
        dt = np.abs(np.array([e.t for e in g.events]) - np.array([e.t for e in lo.events]))
        for e, d in zip(g.events, dt, strict=True):
            print(f"  {e.kind:<13} t = {e.t:.9f} s  |local - global| = {d:.2e} s")


def orders() -> None:
    b, v, R = 0.6, 1.0, 1.0
    exact = -math.sqrt(R * R - b * b) / v

    def gap(t):
        d = math.sqrt(b * b + (v * t) ** 2)
        return d - R, v * v * t / d

    print("onset time from the step's cubic Hermite (oblique 3-D approach, root at 37 % of the step)")
    prev = None
    for k in range(6):
        h = 0.4 / 2**k
        t0 = exact - 0.37 * h
        (g0, d0), (g1, d1) = gap(t0), gap(t0 + h)
        s, _ = hermite_root(np.array([g0]), np.array([d0]), np.array([g1]), np.array([d1]), h)
        err = abs(t0 + s[0] - exact)
        print(f"  h = {h:<8.4g} error {err:.3e}" + (f"  order {math.log2(prev / err):.2f}" if prev else ""))
        prev = err
    m_red, k_, c_ = 0.0021, 5000.0, 0.4
    gam = c_ / (2 * m_red)
    t_off = 2e-4 + math.pi / math.sqrt(k_ / m_red - gam * gam)
    print("release time of a linear head-on contact (exact t* + pi / omega_d)")
    for mode in ("local", "global"):
        prev = None
        for h in (4e-5, 2e-5, 1e-5, 5e-6):
            parts = [Particle([0.0], [0.5], 0.01, 0.0042), Particle([0.0201], [0.0], 0.01, 0.0042)]
            res = simulate(Scene(parts, LinearSpringDashpot(k_, c_), gravity=[0.0]), 0.012, h=h, events=mode)
            err = abs(res.contacts[0].t_off - t_off)
            print(
                f"  {mode:<6} h = {h:.1e} error {err:.3e}"
                + (f"  order {math.log2(prev / err):.2f}" if prev else "")
            )
            prev = err


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--np", type=int, nargs="+", default=[2, 5, 10, 20, 50])
    ap.add_argument("--laws", nargs="+", choices=FIG7_LAWS, default=list(FIG7_LAWS))
    args = ap.parse_args()
    print(f"load: {os.getloadavg()[0]:.2f} (1-min average) on {os.cpu_count()} cores")
    fig7(args.np, args.laws)
    fig5()
    orders()


if __name__ == "__main__":
    main()
