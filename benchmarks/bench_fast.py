"""The compiled kernels (the ``fast`` extra) against the numpy path and the peers, in one run.

Problem: ``D^0.5 y = -y``, y(0) = 1, T = 1, uniform steps; error at T against
``y(1) = erfcx(1)`` (closed form). Rows, all measured in this one run:

* fode ``pece``, ``flmm-trap`` and ``pi-trap`` (``pece`` and ``flmm-trap`` also on a
  two-component system of orders 0.5, 0.8, ``coupled``) on the numpy path (a plain Python ``fun``) and with the
  compiled kernels (the same ``fun`` compiled by ``numba.njit``): best of ``--repeats`` warm
  runs, wall and CPU seconds; the compiled path's first call is timed separately, in fresh
  processes: with an empty numba cache (the kernels compile) and with the cache this run left
  (the kernels load); both include compiling the user's ``fun`` (about 0.2-0.4 s) and
  importing numba.
* pycaputo's PECE (the ``bench`` extra) at N = 2^15, once (it is O(N^2)).
* Garrappa's FDE12 (PECE) and FLMM2 (trapezoidal, with starting weights) under GNU Octave at
  N = 2^14, best of 2, timed inside Octave with tic/toc (the solve alone; Octave's start-up is
  measured on its own and reported beside it). ``--garrappa DIR`` points at their .m files
  (default ``../shared/peers/garrappa`` next to this repository).

Ratios peer / fode use wall seconds of the same run; the load average before and after is
printed. Usage: ``python benchmarks/bench_fast.py [--repeats 5] [--no-pycaputo] [--no-octave]
[--json FILE]`` (about a minute, most of it pycaputo and Octave).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.special import erfcx

import fode

ALPHA = 0.5
EXACT = float(erfcx(1.0))  # y(1) of D^0.5 y = -y, y(0) = 1: E_0.5(-1) = exp(1) erfc(1)
ROOT = Path(__file__).resolve().parents[1]


def relax(t, y):
    return -y


def coupled(t, y):
    """A two-order system (orders 0.5, 0.8) with forcing, for the system rows (no exact value)."""
    return np.array([-y[0] + 0.5 * y[1], -0.3 * y[0] - y[1] + np.cos(t)])


def fode_row(fun, method: str, N: int, repeats: int, system: bool = False) -> dict:
    """Best wall and CPU seconds of ``repeats`` warm runs (after one untimed run)."""
    y0, alpha = ([1.0, 0.0], [0.5, 0.8]) if system else ([1.0], ALPHA)
    fode.solve(fun, (0.0, 1.0), y0, alpha, n_steps=256, method=method)
    wall, cpu = math.inf, math.inf
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        r = fode.solve(fun, (0.0, 1.0), y0, alpha, n_steps=N, method=method)
        wall, cpu = min(wall, time.perf_counter() - w0), min(cpu, time.process_time() - c0)
    assert r.status == 0, r.message
    error = math.nan if system else abs(float(r.y[0, -1]) - EXACT)
    return {"wall": wall, "cpu": cpu, "error": error, "y": r.y}


FIRST_CALL = """
import time
t0 = time.perf_counter()
import fode
fun = lambda t, y: -y
if {compiled}:
    import numba
    fun = numba.njit(fun)
t1 = time.perf_counter()
r = fode.solve(fun, (0.0, 1.0), [1.0], 0.5, n_steps={N}, method="{method}")
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def first_call(method: str, N: int, cache_dir: str | None, compiled: bool = True) -> tuple[float, float]:
    """(seconds to import fode (and numba), seconds of the first solve) in a fresh process;
    ``cache_dir``: an empty NUMBA_CACHE_DIR (the kernels compile), None: the default cache;
    ``compiled=False``: a plain Python fun (the numpy path's own first call)."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run(
        [sys.executable, "-c", FIRST_CALL.format(N=N, method=method, compiled=compiled)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    imp, solve = (float(x) for x in out.stdout.split())
    return imp, solve


OCTAVE = """
addpath('{dir}'); warning('off', 'all'); f = @(t, y) -y; J = @(t, y) -1; a = 0.5;
ex = exp(1) * erfc(1); h = 2^-{k};
bw = Inf; bc = Inf;
for r = 1:2, c = cputime; tic; [t, y] = fde12(a, f, 0, 1, 1, h); bw = min(bw, toc); bc = min(bc, cputime - c); end
printf('fde12 %.17g %.17g %.17g\\n', abs(y(end) - ex), bw, bc);
bw = Inf; bc = Inf;
for r = 1:2, c = cputime; tic; [t, y] = flmm2(a, f, J, 0, 1, 1, h, [], 1); bw = min(bw, toc); bc = min(bc, cputime - c); end
printf('flmm2 %.17g %.17g %.17g\\n', abs(real(y(end)) - ex), bw, bc);
"""


def octave_rows(garrappa: Path, k: int) -> dict:
    """FDE12 and FLMM2 at N = 2^k under Octave: {name: (error, best wall s, best CPU s)}, and
    Octave's start-up (an empty script, best of 2)."""
    octave = shutil.which("octave-cli")
    assert octave is not None
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "peers.m"
        script.write_text(OCTAVE.format(dir=garrappa, k=k))
        empty = Path(tmp) / "empty.m"
        empty.write_text("1;\n")
        startup = math.inf
        for _ in range(2):
            w0 = time.perf_counter()
            subprocess.run(
                [octave, "--no-window-system", "--quiet", str(empty)], check=True, capture_output=True
            )
            startup = min(startup, time.perf_counter() - w0)
        out = subprocess.run(
            [octave, "--no-window-system", "--quiet", str(script)], check=True, capture_output=True, text=True
        ).stdout
    rows: dict = {"startup": startup}
    for line in out.splitlines():
        name, err, wall, cpu = line.split()
        rows[name] = (float(err), float(wall), float(cpu))
    return rows


def soe_absorb_cost(ncols: int, repeats: int = 2000) -> dict:
    """Microseconds per call of the SOE absorb (:mod:`fode.solvers.kernels.soe`): numpy
    reference and compiled, 42 nodes (a kernel of the adaptive loop's size), ``ncols`` columns."""
    from fode.solvers.kernels.soe import soe_absorb, soe_absorb_numpy

    rng = np.random.default_rng(1)
    lam = np.sort(np.concatenate([[0.0, 1e-5], np.exp(rng.uniform(-3.0, 12.0, 40))]))
    U, fl, fr = rng.random((lam.size, ncols)), rng.random(ncols), rng.random(ncols)
    out = {}
    for name, f in (("numpy", soe_absorb_numpy), ("numba", soe_absorb)):
        f(U, lam, 0.01, fl, fr)
        best = math.inf
        for _ in range(3):
            c0 = time.process_time()
            for _ in range(repeats):
                f(U, lam, 0.01, fl, fr)
            best = min(best, time.process_time() - c0)
        out[name] = 1e6 * best / repeats
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-pycaputo", action="store_true")
    parser.add_argument("--no-octave", action="store_true")
    parser.add_argument("--garrappa", type=Path, default=ROOT.parent / "shared" / "peers" / "garrappa")
    parser.add_argument(
        "--baseline-rev",
        default="a446996",
        help="git revision whose fode/solvers gives the 'before' numpy-path rows ('' to skip)",
    )
    parser.add_argument("--json", default=None, metavar="FILE")
    args = parser.parse_args(argv)

    import numba

    from fode.solvers.kernels import NO_NUMBA_VARIABLE

    if os.environ.get(NO_NUMBA_VARIABLE, "") not in ("", "0"):
        parser.error(f"{NO_NUMBA_VARIABLE} is set: the compiled rows would measure the numpy path")
    load_before = os.getloadavg()
    compiled = numba.njit(relax)
    rows: dict = {}
    for method, N in (("pece", 2**15), ("pece", 2**14), ("flmm-trap", 2**14), ("pi-trap", 2**14)):
        numpy_row = fode_row(relax, method, N, args.repeats)
        numba_row = fode_row(compiled, method, N, args.repeats)
        d = float(np.max(np.abs(numpy_row.pop("y") - numba_row.pop("y"))))
        rows[f"{method} {N}"] = {"numpy": numpy_row, "numba": numba_row, "max_difference": d}
    for method in ("pece", "flmm-trap"):
        numpy_row = fode_row(coupled, method, 2**14, args.repeats, system=True)
        numba_row = fode_row(numba.njit(coupled), method, 2**14, args.repeats, system=True)
        d = float(np.max(np.abs(numpy_row.pop("y") - numba_row.pop("y"))))
        rows[f"{method}-system 16384"] = {"numpy": numpy_row, "numba": numba_row, "max_difference": d}
    before: dict = {}
    if args.baseline_rev:  # the numpy path against the code before the kernels, interleaved
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from bench_solvers import load_baseline

        with tempfile.TemporaryDirectory() as tmp:
            solve_old = load_baseline(args.baseline_rev, tmp)
            for method, N in (("pece", 2**15), ("flmm-trap", 2**14)):
                best = {"old": math.inf, "new": math.inf}
                for s in (solve_old, fode.solve):
                    s(relax, (0.0, 1.0), [1.0], ALPHA, n_steps=256, method=method)
                for _ in range(args.repeats):
                    for name, s in (("old", solve_old), ("new", fode.solve)):
                        c0 = time.process_time()
                        s(relax, (0.0, 1.0), [1.0], ALPHA, n_steps=N, method=method)
                        best[name] = min(best[name], time.process_time() - c0)
                before[f"{method} {N}"] = best
    soe = {nc: soe_absorb_cost(nc) for nc in (1, 50)}
    with tempfile.TemporaryDirectory() as empty_cache:
        first = {
            "compile": first_call("pece", 2**15, empty_cache),
            "cached": first_call("pece", 2**15, None),
            "numpy": first_call("pece", 2**15, None, compiled=False),
        }
    peers: dict = {}
    if not args.no_pycaputo:
        from fode.studies.peers import pycaputo_available, solve_pycaputo
        from fode.verification.exact import relaxation

        if pycaputo_available():
            c0 = time.process_time()
            sol = solve_pycaputo(relaxation(ALPHA), 2**15)
            peers["pycaputo pece 32768"] = {
                "wall": sol.seconds,
                "cpu": time.process_time() - c0,
                "error": abs(float(sol.y_final[0]) - EXACT),
            }
    octave = None
    if not args.no_octave and shutil.which("octave-cli") and (args.garrappa / "fde12.m").exists():
        octave = octave_rows(args.garrappa.resolve(), 14)
        for name in ("fde12", "flmm2"):
            err, wall, cpu = octave[name]
            peers[f"octave {name} 16384"] = {"wall": wall, "cpu": cpu, "error": err}
    load_after = os.getloadavg()

    print("# fode with and without the compiled kernels (D^0.5 y = -y, T = 1, error at T)\n")
    print("| solver | N | error at T | wall s | CPU s |\n|---|---:|---:|---:|---:|")
    for key, r in rows.items():
        method, N = key.split()
        for path in ("numpy", "numba"):
            x = r[path]
            label = f"fode {method} ({'numpy path' if path == 'numpy' else 'compiled, numba fun'})"
            if method.endswith("-system"):
                label = label.replace("-system", ", 2-component system (orders 0.5, 0.8)")
            err = "" if math.isnan(x["error"]) else f"{x['error']:.3e}"
            print(f"| {label} | {N} | {err} | {x['wall']:.4f} | {x['cpu']:.4f} |")
    for key, x in peers.items():
        name, N = key.rsplit(" ", 1)
        cpu = "" if x["cpu"] is None else f"{x['cpu']:.3f}"
        print(f"| {name} | {N} | {x['error']:.3e} | {x['wall']:.3f} | {cpu} |")
    print()
    for key, r in rows.items():
        print(f"{key}: max |y_numpy - y_numba| over the grid = {r['max_difference']:.1e}")
    c, h, p = first["compile"], first["cached"], first["numpy"]
    print(
        f"\nFirst call of pece at N = 2^15 in a fresh process (wall): compiled {c[1]:.2f} s with an empty "
        f"numba cache (the kernels compile), {h[1]:.2f} s with the cache (they load), both with the "
        f"user's fun compiled by numba; the numpy path's first call {p[1]:.2f} s (fode's own first-run "
        f"set-up). Imports before it: fode and numba {c[0]:.2f} s / {h[0]:.2f} s, fode alone {p[0]:.2f} s. "
        f"Warm: compiled {rows['pece 32768']['numba']['wall']:.4f} s, numpy path {rows['pece 32768']['numpy']['wall']:.4f} s."
    )
    if before:
        print(
            f"\nNumpy path (plain fun), best CPU s of {args.repeats} interleaved runs, this tree against {args.baseline_rev}:\n"
        )
        print(f"| run | {args.baseline_rev} | this tree | before / after |\n|---|---:|---:|---:|")
        for key, b in before.items():
            print(f"| {key} | {b['old']:.4f} | {b['new']:.4f} | {b['old'] / b['new']:.2f} |")
    print("\nSOE absorb of one interval (42 nodes; us per call, CPU, best of 3 x 2000):\n")
    print("| columns | numpy | compiled | ratio |\n|---:|---:|---:|---:|")
    for nc, d in soe.items():
        print(f"| {nc} | {d['numpy']:.2f} | {d['numba']:.2f} | {d['numpy'] / d['numba']:.1f}x |")
    ratios = []

    def ratio(peer: str, row: str, what: str) -> None:
        if peer in peers:
            for path in ("numpy", "numba"):
                q = peers[peer]["wall"] / rows[row][path]["wall"]
                qc = peers[peer]["cpu"] / rows[row][path]["cpu"] if peers[peer]["cpu"] else math.nan
                ratios.append((f"{peer} / fode {row} ({path})", q, qc, what))

    ratio("pycaputo pece 32768", "pece 32768", "target >= 300 compiled")
    ratio("octave fde12 16384", "pece 16384", "target >= 100 compiled")
    ratio("octave flmm2 16384", "flmm-trap 16384", "target >= 50 compiled, at FLMM2's error")
    if ratios:
        print("\n| ratio (this run) | wall | CPU | note |\n|---|---:|---:|---|")
        for name, q, qc, what in ratios:
            print(f"| {name} | {q:.1f}x | {qc:.1f}x | {what} |")
    if octave is not None:
        print(f"\nOctave start-up (empty script, not in the times above): {octave['startup']:.2f} s")
    print(f"\nLoad average (1, 5, 15 min) before {load_before}, after {load_after} ({os.cpu_count()} CPUs).")
    if args.json:
        out = {"rows": rows, "peers": peers, "first_call": first, "ratios": ratios, "octave": octave}
        out["numpy_path_before_after"] = before
        out["soe_absorb_us"] = soe
        out["load_before"], out["load_after"] = load_before, load_after
        tmp = Path(args.json).with_suffix(".tmp")
        tmp.write_text(json.dumps(out, indent=1))
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
