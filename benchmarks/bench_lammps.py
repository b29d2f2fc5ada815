"""fode against LAMMPS on the same scenes (not a test): per-step cost and the physics.

    pip install '.[lammps]'
    python benchmarks/bench_lammps.py [--np 10 50] [--box 100] [--box-t-end 0.05] [--events local global]

Each scene is run by fode (:func:`fode.scenes.simulate`) and by LAMMPS on the input
:func:`fode.scenes.lammps.export_lammps` writes (the same linear spring-dashpot laws, the same
step ``h`` and end time; LAMMPS's ``lmp`` binary of the ``lammps`` wheel, one process, one
thread), one after the other in this run. Cases: the Fig. 7 column of ``--np`` beads
(h = t_c / 50, t_end = 4 np t_c + 10 t_c) and, with ``--box N``, a poured 3-D packing of N
polydisperse beads settling in its box for ``--box-t-end`` s. Printed per case: the time per
step of length h of each (fode: its step loop's wall time over t_end / h, event re-takes
included; LAMMPS: its ``Loop time`` over its steps) and their ratio, the same in CPU time (fode:
the process time of the run; LAMMPS: its loop time times its reported CPU share), the kinetic
energy ratio E_kin(end)/E_kin(0) of each and their relative difference (the final kinetic
energies for the box, which starts at rest), and the final centre of mass height of each.
``--events``: fode's contact events, ``local`` (:mod:`fode.scenes.local_events`, default) and/or
``global`` (the whole step cut and re-taken at each event), each run against the same LAMMPS run.

With numba installed (``pip install '.[fast]'``; ``FODE_NO_NUMBA=1`` switches it off) the local
engine takes its quiet steps compiled (:mod:`fode.scenes.local_kernel`); without it, the
columns (scenes on a line) take theirs on Python floats (:mod:`fode.scenes.local_floats`) and
the box takes numpy steps. The process's first simulate call pays numba's import and the
kernel's load from its cache (or its compilation): a short warm-up run before the figures takes
it, and its CPU time is printed on its own.
"""

# ruff: noqa: E402  (the thread settings come before numpy is imported)
from __future__ import annotations

import os

# one thread, as LAMMPS runs here: a multi-threaded BLAS product (the fractional memory's
# known part at ~10^4 columns) on busy cores costs 2x the CPU time of one thread
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import importlib.util
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fode.scenes import simulate
from fode.scenes.lammps import export_lammps
from fode.scenes.packing import packing
from fode.scenes.paper import FIG7, column_scene, column_time


def lammps_binary() -> tuple[Path, dict]:
    """The ``lmp`` of the lammps wheel and the environment it needs (its MPI library)."""
    spec = importlib.util.find_spec("lammps")
    if spec is None or spec.origin is None:
        sys.exit("the lammps package is not installed: pip install '.[lammps]' (or 'lammps[mpi]')")
    lmp = Path(spec.origin).parent / "lmp"
    lib = Path(sys.prefix) / "lib"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    env["LD_LIBRARY_PATH"] = f"{lib}:{env['LD_LIBRARY_PATH']}" if env.get("LD_LIBRARY_PATH") else str(lib)
    return lmp, env


def run_lammps(scene, t_end: float, h: float, folder: Path) -> dict:
    """Export, run ``lmp`` in ``folder``; thermo rows (step, time, E_kin, centre of mass), loop time."""
    inp, _ = export_lammps(scene, folder / "scene.in", t_end=t_end, h=h)
    lmp, env = lammps_binary()
    out = subprocess.run(
        [str(lmp), "-in", inp.name, "-log", "none"], cwd=folder, env=env, capture_output=True, text=True
    )
    if out.returncode != 0:
        sys.exit(f"LAMMPS failed:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
    text = out.stdout
    block = re.split(r"Step\s+Time\s+c_ke_trans\s+v_com", text, maxsplit=1)[1].split("Loop time", 1)[0]
    rows = np.array([[float(v) for v in line.split()] for line in block.strip().splitlines()])
    loop = re.search(r"Loop time of ([0-9.eE+-]+) on 1 procs for (\d+) steps", text)
    assert loop is not None, text[-2000:]
    cpu = re.search(r"([0-9.]+)% CPU use", text)
    share = float(cpu.group(1)) / 100.0 if cpu else 1.0
    return {"rows": rows, "loop_s": float(loop.group(1)), "steps": int(loop.group(2)), "cpu_share": share}


def lammps_run_cpu(folder: Path, repeats: int = 3) -> float | None:
    """CPU seconds of the input's final ``run`` command (its set-up and loop), timed in this
    process with the lammps Python module (the smallest of ``repeats`` fresh instances), or
    None where the module does not load (it needs its MPI library: LD_LIBRARY_PATH=.venv/lib).

    LAMMPS's own ``% CPU use`` comes from a clock of 10 ms ticks: over a loop of a few ms (a
    short column) it reads 0 % or 300 %, so the column's figures take this one."""
    try:
        from lammps import lammps
    except (ImportError, OSError):
        return None
    lines = [ln for ln in (folder / "scene.in").read_text().splitlines() if ln.strip() and ln[0] != "#"]
    if not lines[-1].startswith("run "):
        return None
    here, best = os.getcwd(), float("inf")
    os.chdir(folder)  # (the input reads its data file from its folder)
    try:
        for _ in range(repeats):
            try:
                lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
            except Exception:  # noqa: BLE001 - the shared library is missing its MPI
                return None
            lmp.commands_list(lines[:-1])
            cpu = time.process_time()
            lmp.command(lines[-1])
            best = min(best, time.process_time() - cpu)
            lmp.close()
    finally:
        os.chdir(here)
    return best


def compare(
    label: str, scene, t_end: float, h: float, events: tuple[str, ...] = ("local",), inprocess: bool = False
) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        lmp = run_lammps(scene, t_end, h, Path(tmp))
        lmp["run_cpu"] = lammps_run_cpu(Path(tmp)) if inprocess else None
    for mode in events:
        cpu = time.process_time()
        res = simulate(scene, t_end, h=h, record_every=10**9, max_work=None, events=mode)
        cpu = time.process_time() - cpu
        assert res.status == 0, res.message
        report(f"{label} ({mode} events)", scene, res, lmp, t_end, h, cpu)


def report(label: str, scene, res, lmp: dict, t_end: float, h: float, cpu: float) -> None:
    m = scene.masses
    axis = scene.dim - 1
    fode_com = float(np.sum(m * res.x[-1, :, axis]) / np.sum(m))
    rows = lmp["rows"]
    ke = res.energies["kinetic"]
    if ke[0] > 0:  # Fig. 7's quantity
        fode_ratio, lmp_ratio = float(ke[-1] / ke[0]), float(rows[-1, 2] / rows[0, 2])
        energy = (
            f"E_kin(end)/E_kin(0): fode {fode_ratio:.8f}  LAMMPS {lmp_ratio:.8f}  rel. difference "
            f"{abs(fode_ratio - lmp_ratio) / abs(lmp_ratio):.2e}"
        )
    else:  # a packing that starts at rest
        energy = f"E_kin(end): fode {ke[-1]:.4g} J  LAMMPS {rows[-1, 2]:.4g} J (both start at rest)"
    fode_step = res.wall_time / lmp["steps"]  # per step of length h (fode re-takes steps at events)
    lmp_step = lmp["loop_s"] / lmp["steps"]
    # CPU time: fode's process time of the whole simulate call (set-up included), LAMMPS's loop
    # time times the CPU share it reports (on busy cores wall time counts the others' work)
    fode_cpu = cpu / lmp["steps"]
    lmp_cpu = lmp_step * lmp["cpu_share"]
    if lmp.get("run_cpu") is not None:
        in_process = lmp["run_cpu"] / lmp["steps"]
        own = (
            f"\n    CPU per step:  fode {1e6 * fode_cpu:9.1f} us  LAMMPS {1e6 * in_process:7.2f} us  ratio "
            f"{fode_cpu / in_process:8.1f}  (LAMMPS's run command in this process, best of 3)"
        )
    else:
        own = ""
    lmp_ratio = f"{fode_cpu / lmp_cpu:8.1f}" if lmp_cpu > 0 else "     n/a"
    print(
        f"{label:<40} h = {h:.3g} s, {res.nsteps} fode steps / {lmp['steps']} LAMMPS steps to "
        f"t = {t_end:.4g} s (LAMMPS to {rows[-1, 1]:.6g} s)\n"
        f"    wall per step: fode {1e6 * fode_step:9.1f} us  LAMMPS {1e6 * lmp_step:7.2f} us  ratio {fode_step / lmp_step:8.1f}\n"
        f"    CPU per step:  fode {1e6 * fode_cpu:9.1f} us  LAMMPS {1e6 * lmp_cpu:7.2f} us  ratio {lmp_ratio}"
        f"  (LAMMPS {100 * lmp['cpu_share']:.1f}% CPU use){own}\n"
        f"    {energy}\n"
        f"    centre of mass (axis {axis}): fode {fode_com:.8g} m  LAMMPS {rows[-1, 3]:.8g} m  rel. difference "
        f"{abs(fode_com - rows[-1, 3]) / abs(rows[-1, 3]):.2e}"
    )


def warm_up(events: tuple[str, ...], h: float) -> None:
    """One short run per engine (the first call's one-time costs), its CPU time printed."""
    from fode.solvers.kernels import numba_enabled

    used = (
        "compiled (fode.scenes.local_kernel)"
        if numba_enabled()
        else "not compiled (numba not installed, or FODE_NO_NUMBA set): on Python floats for the "
        "columns (fode.scenes.local_floats), numpy for the box"
    )
    cpu = time.process_time()
    for mode in events:
        simulate(column_scene(2, "linear"), 20 * h, h=h, record_every=10**9, max_work=None, events=mode)
    cpu = time.process_time() - cpu
    print(
        f"quiet steps of the local engine: {used}; first calls (warm-up, not in the figures below): {cpu:.3f} s CPU"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--np", type=int, nargs="+", default=[10])
    ap.add_argument("--box", type=int, default=0, help="beads of the 3-D box (0: none)")
    ap.add_argument("--box-t-end", type=float, default=0.05)
    ap.add_argument("--events", nargs="+", choices=("local", "global"), default=["local"])
    args = ap.parse_args()
    events = tuple(args.events)
    lammps_binary()
    print(f"load: {os.getloadavg()[0]:.2f} (1-min average) on {os.cpu_count()} cores")
    h = FIG7["contact_time"] / 50
    warm_up(events, h)
    for n in args.np:
        t_end = column_time(n)
        compare(f"column np = {n}", column_scene(n, "linear"), t_end, h, events, inprocess=True)
    if args.box:
        scene = packing(args.box, dim=3, method="poured", polydispersity=0.2, volume_fraction=0.2, seed=1)
        from fode.scenes.simulate import default_step

        compare(f"3-D box N = {args.box}", scene, args.box_t_end, default_step(scene), events)


if __name__ == "__main__":
    main()
