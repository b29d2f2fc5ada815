"""``fode run SCENE``: simulate a multiparticle scene read from a TOML file.

Prints a summary: the contacts (named by the bodies' names in the file) with onset and
release times, the mechanical energy (kinetic + gravity + elastic) at start and end, the
work dissipated by the contacts and the energy-balance residual (see
:mod:`fode.scenes.summary`). ``--json`` prints the result as strict JSON instead; ``--out
DIR`` writes ``<name>.json``, ``<name>_contacts.csv`` and ``<name>_trajectories.csv`` there
(``--stream``: the trajectories go to the folder ``<name>_trajectory/`` in chunks while the
run goes, :mod:`fode.scenes.recording`, instead of the CSV at the end);
``--plot FILE`` a PNG of the trajectories. ``--sweep alpha=0.1,0.3,0.6`` runs the scene once
per fractional order of both laws (``--workers N`` processes or a Dask ``--scheduler
ADDRESS``) and writes ``<name>_sweep.csv/json``. ``--list`` names the shipped scenes, which
run by name (``fode run fig6_planar``); ``--keys`` prints every TOML key.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

HELP = "simulate a multiparticle scene read from a TOML file"

DATA_DIR = Path(__file__).resolve().parents[1] / "scenes" / "data"

SCOPE = """\
The model: particles are spheres (discs in 2-D, segments in 1-D) with normal, central
contact forces only: no friction, no tangential force, no rotation. Particles knocked
sideways on a floor therefore slide forever unless walls (more [[plates]]) stop them.
Plates are fixed half-spaces. Units are SI.

A minimal complete scene file (one bead dropped on a plate):

    name = "one bead"
    gravity = [-9.81]
    [simulation]
    t_end = 0.1
    [laws.particle]
    type = "linear"
    k = 5000.0
    c = 0.4
    [laws.plate]
    type = "fractional"
    k = 5000.0
    c = 0.4
    alpha = 0.3
    [[plates]]
    point = [0.0]
    normal = [1.0]
    [[particles]]
    position = [0.02]
    velocity = [0.0]
    radius = 0.01
    mass = 0.0042

Every TOML key, with its meaning: `fode run --keys` (the docstring of fode.scenes.toml_io).
Shipped scenes: `fode run --list`; run one by name: `fode run fig6_planar`.
The energy-balance residual is relative to the largest kinetic energy or absorbed work of
the run; above {warn:g} a warning says to decrease --h. Ctrl-C stops the run and keeps what
was computed (marked interrupted)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from fode.scenes.simulate import LOCAL_EVENTS_FROM
    from fode.scenes.summary import ENERGY_RESIDUAL_WARN
    from fode.scenes.sweep import add_executor_arguments

    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = SCOPE.format(warn=ENERGY_RESIDUAL_WARN)
    parser.add_argument(
        "scene",
        nargs="?",
        default=None,
        help="scene file (TOML), or the name of a shipped scene (see --list)",
    )
    parser.add_argument("--list", action="store_true", help="list the shipped scenes and exit")
    parser.add_argument("--keys", action="store_true", help="print every TOML key of a scene file and exit")
    parser.add_argument(
        "--t-end", type=float, default=None, help="end time [s] (default: the file's [simulation] t_end)"
    )
    parser.add_argument(
        "--h",
        type=float,
        default=None,
        help="step size [s] (default: the file's h, else t_c / steps_per_contact)",
    )
    parser.add_argument(
        "--rtol",
        type=float,
        default=None,
        help="error control instead of fixed steps: relative tolerance in (0, 1) "
        "(default: the file's rtol, else fixed steps; not with --h)",
    )
    parser.add_argument(
        "--atol",
        type=float,
        default=None,
        help="absolute tolerance >= 0 with --rtol (default: rtol times radius and speed scales)",
    )
    parser.add_argument(
        "--events",
        default=None,
        metavar="{auto,global,local}",
        help="how contact events are located: 'global' cuts and re-takes the whole step at each "
        "onset and release, 'local' corrects the pair that has it (fixed steps, method pece, "
        f"release overlap), 'auto' local for such scenes of more than {LOCAL_EVENTS_FROM} particles "
        "(default: the file's [simulation] events, else auto)",
    )
    parser.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="write <name>.json, <name>_contacts.csv and <name>_trajectories.csv (x(t), v(t) per body) here",
    )
    parser.add_argument(
        "--stream",
        action="store_true",
        help="with --out: stream the kept states to <name>_trajectory/ in chunks while the run goes "
        "(bounded memory; read back with fode.scenes.recording.read_trajectory) instead of "
        "writing <name>_trajectories.csv at the end",
    )
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument(
        "--yes",
        action="store_true",
        help="run even when the work estimate (steps x bodies and contacts) is beyond the limit",
    )
    parser.add_argument("--plot", default=None, metavar="FILE", help="PNG of the trajectories")
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar in simulated time on stderr (default: on when stderr is a terminal)",
    )
    parser.add_argument(
        "--sweep",
        default=None,
        metavar="alpha=V1,V2,...",
        help="run once per fractional order (both laws must be fractional)",
    )
    add_executor_arguments(parser)


# --------------------------------------------------------------------------- scene files
def shipped_scenes() -> dict[str, tuple[Path, str]]:
    """``name -> (path, one-line description)`` of ``fode/scenes/data/*.toml``."""
    out = {}
    for path in sorted(DATA_DIR.glob("*.toml")):
        desc = ""
        for line in path.read_text().splitlines():
            if line.startswith("#"):
                desc = line.lstrip("# ").strip()
                break
        out[path.stem] = (path, desc)
    return out


def resolve_scene(name: str) -> Path:
    """A scene file path, or a shipped scene's name (with or without ``.toml``)."""
    path = Path(name)
    if path.exists():
        return path
    ships = shipped_scenes()
    stem = path.name[:-5] if path.name.endswith(".toml") else path.name
    if stem in ships and path.parent == Path("."):
        return ships[stem][0]
    raise ValueError(
        f"no scene file {name!r}; shipped scenes (run by name): {', '.join(ships)} (fode run --list)"
    )


def _options(args, scene) -> tuple[float, dict]:
    """``(t_end, simulate's keyword arguments)`` from the flags; the file's ``[simulation]``
    settings travel on the scene (``scene.settings``) and :func:`simulate` resolves both the
    same way for Python and for ``fode run``."""
    from fode.scenes.settings import SETTING_RULES, check_setting

    if args.h is not None and (args.rtol is not None or args.atol is not None):
        raise ValueError("give either --h (fixed steps) or --rtol/--atol (error control), not both")
    given = {
        "t_end": args.t_end,
        "h": args.h,
        "rtol": args.rtol,
        "atol": args.atol,
        "events": getattr(args, "events", None),
    }
    for key, value in given.items():
        if value is not None:
            try:
                check_setting(key, value)
            except ValueError:
                flag = "--" + key.replace("_", "-")
                raise ValueError(f"{flag} must be {SETTING_RULES[key]}, got {value!r}") from None
    from fode.scenes.simulate import plan_run

    kw = {key: value for key, value in given.items() if value is not None and key != "t_end"}
    if args.yes:
        kw["max_work"] = None
    run, _ = plan_run(scene, args.t_end, **kw)  # every refusal (work estimate too) before any output
    return run["t_end"], kw


# --------------------------------------------------------------------------- progress
class _Null:
    def write(self, s: str) -> int:
        return len(s)

    def flush(self) -> None:
        pass


@contextlib.contextmanager
def _progress(show: bool, tracker: dict):
    """Make the engine's tqdm bar count in readable simulated time (``t = 12.30 ms of 250.00
    ms``); hidden when ``show`` is False. ``tracker["t"]`` follows the simulated time reached
    (what an interrupted run reports when the engine cannot return a partial result)."""
    import tqdm as tqdm_module

    from fode.scenes.plot import format_time

    base = tqdm_module.tqdm

    class SimTimeBar(base):  # type: ignore[misc, valid-type]
        def __init__(self, *a, **kw):
            kw.setdefault(
                "bar_format",
                "{desc}: {percentage:3.0f}%|{bar}| t = {n_fmt} of "
                "{total_fmt} simulated [{elapsed} elapsed, {remaining} "
                "left]",
            )
            if not show:
                kw["file"] = _Null()
                kw["mininterval"] = 1e9
            super().__init__(*a, **kw)

        @property
        def format_dict(self):
            d = super().format_dict
            d["n_fmt"] = format_time(float(d["n"]), d["total"] or d["n"])
            d["total_fmt"] = format_time(float(d["total"] or 0.0), d["total"] or d["n"])
            return d

        def update(self, n=1):
            out = super().update(n)
            tracker["t"] = float(self.n) * getattr(self, "seconds_per_count", 1.0)
            return out

    tqdm_module.tqdm = SimTimeBar
    try:
        yield
    finally:
        tqdm_module.tqdm = base


# --------------------------------------------------------------------------- sweep
def _fractional_law_keys(scene) -> list[str]:
    """The scene's law slots to sweep; ValueError unless every law is fractional."""
    from fode.contact import Fractional

    keys = []
    for key in ("particle_law", "plate_law"):
        law = getattr(scene, key)
        if law is not None:
            if not isinstance(law, Fractional):
                raise ValueError(f"--sweep alpha needs fractional laws; {key} is {law.name}")
            keys.append(key)
    return keys


def _swept_scene(path: str, alpha: float):
    """The scene of ``path`` with every fractional law at order ``alpha`` (validated)."""
    import dataclasses

    from fode.contact import Fractional
    from fode.scenes.toml_io import load_scene_file

    scene, _ = load_scene_file(path)
    laws = {}
    for key in _fractional_law_keys(scene):
        law = getattr(scene, key)
        laws[key] = Fractional(law.k, law.c, alpha)
    return dataclasses.replace(scene, **laws)


def check_sweep_point(path: str, alpha: float, **_: object) -> None:
    """Raise ValueError when one ``--sweep`` point is invalid (checked before any is run)."""
    _swept_scene(path, alpha)


def sweep_point(path: str, alpha: float, t_end: float, options: dict) -> dict:
    """One run of a ``--sweep``: the scene of ``path`` with every fractional law at ``alpha``;
    returns the scalar entries of :func:`fode.scenes.summary.scene_summary`."""
    from fode.scenes.simulate import simulate
    from fode.scenes.summary import flat_summary, scene_summary

    res = simulate(_swept_scene(path, alpha), t_end, **options)
    return flat_summary(scene_summary(res))


def _g(x, fmt: str = ".4g") -> str:
    return "-" if x is None else format(x, fmt)


def _print_sweep(rows: list[dict]) -> None:
    print(
        f"{'alpha':>6} {'status':>6} {'E_mech(0) [J]':>14} {'E_mech(end) [J]':>16} "
        f"{'dissipated [J]':>15} {'frac. work [J]':>15} {'KE ratio':>9} {'residual':>9} {'contacts':>8} "
        f"{'active':>6} {'steps':>7} {'wall [s]':>8}"
    )
    for r in rows:
        if r.get("error"):
            print(f"{r['alpha']:>6g} {'FAILED':>6} {r['error']}")
            continue
        print(
            f"{r['alpha']:>6g} {r['status']:>6} {r['mechanical_start']:>14.6g} "
            f"{r['mechanical_end']:>16.6g} {r['dissipated']:>15.6g} {r['work_active_fractional']:>15.6g} "
            f"{_g(r['kinetic_ratio']):>9} {r['residual_relative']:>9.2g} "
            f"{r['n_contacts']:>8} {r['n_active_at_end']:>6} {r['nsteps']:>7} "
            f"{r['wall_time_s']:>8.2f}"
        )
    no_ratio = [r for r in rows if not r.get("error") and r["kinetic_ratio"] is None]
    if no_ratio:
        print(f"KE ratio -: {no_ratio[0]['kinetic_ratio_reason']}")
    print(
        "frac. work: work of the fractional contacts still active at the end (dissipated + "
        "stored in the fractional memory)"
    )
    print(
        "residual: largest |E_mech(t) + absorbed(t) - E_mech(0)| over the energy scale, absorbed = W - E_el"
    )


def parse_alpha_sweep(text: str) -> list[float]:
    """``alpha=V1,V2,...`` -> the orders (ValueError naming --sweep otherwise)."""
    name, _, values = text.partition("=")
    if name.strip() != "alpha" or not values:
        raise ValueError(f"--sweep must look like alpha=0.1,0.5, got {text!r}")
    try:
        return [float(v) for v in values.split(",")]
    except ValueError:
        raise ValueError(f"--sweep values must be numbers, got {values!r}") from None


def _run_sweep(args, scene, scene_path: Path, t_end: float, options: dict, stem: str, out: Path) -> int:
    from fode.outputs import OutputSet, announce, signals_held
    from fode.scenes.summary import json_safe
    from fode.scenes.sweep import SweepInterrupted, run_sweep, validate_points, write_results

    alphas = parse_alpha_sweep(args.sweep)
    tasks = [{"path": str(scene_path), "alpha": a, "t_end": t_end, "options": options} for a in alphas]
    name = f"{stem}_sweep"
    outputs = OutputSet(out, name, expected=[f"{name}.csv", f"{name}.json"])
    _fractional_law_keys(scene)
    # every point before any is run
    validate_points(lambda alpha: check_sweep_point(str(scene_path), alpha), [{"alpha": a} for a in alphas])
    outputs.begin()  # an earlier sweep's table is gone before this one starts
    interrupted = False
    try:
        rows = run_sweep(
            sweep_point,
            tasks,
            workers=args.workers,
            scheduler=args.scheduler,
            desc=stem,
            progress=_show_progress(args),
            on_error="record",
        )
    except (ValueError, RuntimeError) as exc:  # e.g. an unreachable --scheduler
        _finish_quietly(outputs, False, "failed", str(exc))
        raise
    except SweepInterrupted as stop:  # keep the finished points, mark the set partial
        rows, interrupted = stop.rows, True
    for r in rows:
        r.pop("options", None)
    rows = [json_safe(r) for r in rows]
    failed = [r for r in rows if r.get("error")]
    if args.json:
        print(json.dumps(rows, indent=1, allow_nan=False))
    else:
        _print_sweep(rows)
    with signals_held():  # the table is written whole, manifest last, even on a second Ctrl-C
        try:
            with outputs:
                paths = write_results(rows, out, name)
        except OSError as exc:
            print(f"fode run: error: the sweep table was not written ({exc})", file=sys.stderr)
            _finish_quietly(outputs, False, "write-failed", str(exc))
            return 1
        if interrupted:
            manifest = outputs.finish(
                False, "interrupted", "interrupted (Ctrl-C or SIGTERM) during the sweep"
            )
        else:
            reason = f"{len(failed)} of {len(rows)} points failed" if failed else None
            manifest = outputs.finish(complete=True, status="complete", reason=reason)
    announce("fode run", [*paths, manifest], args.json)
    if interrupted:
        print("fode run: sweep interrupted; the points not run are marked in the table", file=sys.stderr)
        return 130
    if failed:
        print(
            f"fode run: {len(failed)} of {len(rows)} sweep points failed (their rows carry the error); "
            "the others are kept",
            file=sys.stderr,
        )
        return 1
    return 0


# --------------------------------------------------------------------------- output
def write_trajectories(res, path: Path) -> Path:
    """CSV: ``t`` then ``x``, (``y``, ``z``), ``vx``... of every body, one row per recorded
    time (every ``record_every``-th step and the last); written atomically."""
    import csv

    from fode.outputs import atomic_write
    from fode.scenes.summary import body_label

    scene = res.scene
    axes = "xyz"[: scene.dim]
    head = ["t"]
    for p in range(scene.n_particles):
        name = body_label(scene, p)
        head += [f"{a}[{name}]" for a in axes] + [f"v{a}[{name}]" for a in axes]
    with atomic_write(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for k in range(len(res.t)):
            row = [repr(float(res.t[k]))]
            for p in range(scene.n_particles):
                row += [repr(float(v)) for v in res.x[k, p]] + [repr(float(v)) for v in res.v[k, p]]
            w.writerow(row)
    return Path(path)


def result_dict(res) -> dict:
    """The result as strict JSON data (:meth:`SceneResult.as_dict`): the summary of
    ``res.summary()``, the contacts named by the bodies' names, the events, the final state."""
    from fode.scenes.summary import json_safe

    return json_safe(res.as_dict())


def output_names(stem: str, stream: bool = False) -> list[str]:
    """The files ``fode run --out DIR`` writes for the scene file ``<stem>.toml`` (the manifest
    ``<stem>.manifest.json`` comes last); with ``--stream`` the trajectory folder's manifest
    (:func:`stream_dir`) instead of the trajectories' CSV."""
    last = f"{stem}_trajectory/trajectory.manifest.json" if stream else f"{stem}_trajectories.csv"
    return [f"{stem}.json", f"{stem}_contacts.csv", f"{stem}_contacts.json", last]


def stream_dir(out: Path, stem: str) -> Path:
    """The folder ``fode run --out DIR --stream`` streams the trajectories of ``<stem>`` to."""
    return out / f"{stem}_trajectory"


def _write_jobs(res, data: dict, out: Path | None, stem: str, plot: Path | None) -> list:
    """``(path, write)`` for every file of this run, in writing order."""
    from fode.outputs import write_json
    from fode.scenes.plot import plot_scene
    from fode.scenes.sweep import write_results

    jobs: list = []
    if out is not None:
        jobs.append(
            (out / f"{stem}.json", lambda: write_json(out / f"{stem}.json", data, indent=1, allow_nan=False))
        )
        if res is not None:
            jobs.append(
                (
                    out / f"{stem}_contacts.csv",
                    lambda: write_results(data["contacts"], out, f"{stem}_contacts"),
                )
            )
            if "trajectory_dir" not in res.extra:  # (--stream: written during the run)
                jobs.append(
                    (
                        out / f"{stem}_trajectories.csv",
                        lambda: write_trajectories(res, out / f"{stem}_trajectories.csv"),
                    )
                )
    if plot is not None and res is not None:
        # (plot_scene reads a --stream run's states back from its folder)
        jobs.append((plot, lambda: plot_scene(res, str(plot))))
    return jobs


def _finish_quietly(outputs, complete: bool, status: str, reason: str | None) -> Path | None:
    """Write the manifest; None (and a line on stderr) when even that fails (a full disk)."""
    try:
        return outputs.finish(complete=complete, status=status, reason=reason)
    except OSError as exc:
        print(
            f"fode run: the manifest {outputs.manifest} could not be updated ({exc}); it still says "
            "the run is running, so no reader takes these files for a complete set",
            file=sys.stderr,
        )
        return None


def _write_all(jobs: list) -> tuple[list[Path], list[str], bool]:
    """Run the write jobs; ``(written, failures, interrupted)``. A failed file (a full disk) is
    named and the others are still tried; Ctrl-C/SIGTERM stops the writing (each file is
    atomic: none is left half written)."""
    written: list[Path] = []
    failures: list[str] = []
    for k, (path, job) in enumerate(jobs):
        try:
            got = job()
        except KeyboardInterrupt:
            failures += [f"{p} (interrupted)" for p, _ in jobs[k:]]
            return written, failures, True
        except OSError as exc:
            failures.append(f"{path} ({exc.strerror or exc})")
            continue
        written += list(got) if isinstance(got, tuple) else [path]
    return written, failures, False


def print_summary(res, data: dict) -> None:
    """The summary of :func:`result_dict` as text (the same fields as ``--json``)."""
    scene = res.scene
    s = data["summary"]
    plates = ", ".join(pl.name or f"plates[{j}]" for j, pl in enumerate(scene.plates))
    print(
        f"{scene.name}: {scene.n_particles} particles, {len(scene.plates)} plates"
        + (f" ({plates})" if plates else "")
        + f", {scene.dim}-D, release on {scene.release}"
    )
    state = "INTERRUPTED (Ctrl-C): partial result; " if s["interrupted"] else ""
    print(
        f"{state}{res.message}; {s['nsteps']} steps of h = {res.h:.3g} s, {s['nfev']} "
        f"evaluations, {s['wall_time_s']:.2f} s wall"
    )
    width = max([14] + [len(c["pair"]) + 2 for c in data["contacts"]])
    print(
        f"{'contact':<{width}}{'t_on [s]':>12}{'t_off [s]':>12}{'v_imp [m/s]':>13}"
        f"{'alpha':>8}{'W - E_el [J]':>16}"
    )
    for c in data["contacts"]:
        t_off = "active" if c["t_off"] is None else f"{c['t_off']:.6f}"
        order = "-" if c["order"] is None else f"{c['order']:g}"
        mark = " *" if c["dissipated"] is None else ""
        print(
            f"{c['pair']:<{width}}{c['t_on']:>12.6f}{t_off:>12}{c['impact_velocity']:>13.4f}"
            f"{order:>8}{c['absorbed']:>16.4e}{mark}"
        )
    if data["contacts"]:
        print(
            "W - E_el: work of the contact force less the elastic energy it holds; dissipated"
            + (
                "; * active fractional contact: dissipated + stored in the fractional memory"
                if s["work_active_fractional"]
                else ""
            )
        )
    print(f"{'energy [J]':<22}{'start':>14}{'end':>14}")
    rows = [("kinetic", "kinetic")]
    if any(scene.gravity):  # without gravity the potential is 0 throughout: no row
        rows.append(("gravity", "gravity potential"))
    rows += [("elastic", "elastic (in contacts)"), ("mechanical", "mechanical (sum)")]
    for key, label in rows:
        print(f"{label:<22}{s[key + '_start']:>14.6g}{s[key + '_end']:>14.6g}")
    print(f"dissipated by the contacts {s['dissipated']:.6g} J")
    if s["n_active_fractional_at_end"]:
        print(
            f"work of the {s['n_active_fractional_at_end']} fractional contact(s) still active "
            f"{s['work_active_fractional']:.6g} J (dissipated + stored in the fractional memory)"
        )
    print(
        f"energy-balance residual {s['residual_max_abs']:.3g} J = {s['residual_relative']:.2g} of "
        f"the energy scale {s['energy_scale']:.3g} J (warning above {s['residual_warn_threshold']:g})"
    )
    if s["kinetic_ratio"] is None:
        print(f"kinetic-energy ratio: none; {s['kinetic_ratio_reason']}")
    else:
        print(f"kinetic-energy ratio E_kin(end)/E_kin(0) = {s['kinetic_ratio']:.6g}")
    for note in s["notes"]:
        print(f"note: {note}")


def _show_progress(args) -> bool:
    if args.progress is not None:
        return bool(args.progress)
    return bool(getattr(sys.stderr, "isatty", lambda: False)())


def _interrupted_stub(scene, stem: str, t_reached: float | None, t_end: float) -> dict:
    from fode.scenes.plot import format_time

    where = "an unknown time" if t_reached is None else format_time(t_reached, t_end)
    return {
        "summary": {
            "scene": scene.name,
            "interrupted": True,
            "status": -1,
            "t_reached": t_reached,
            "t_end_requested": t_end,
            "message": f"interrupted (Ctrl-C or SIGTERM) at t = {where} of "
            f"{format_time(t_end, t_end)}; this engine version did not "
            "return the partial trajectories",
        }
    }


def run(args: argparse.Namespace) -> int:
    if args.list:
        for name, (_, desc) in shipped_scenes().items():
            print(f"{name:<22}{desc}")
        print("run one with: fode run NAME (e.g. fode run fig6_planar)")
        return 0
    if args.keys:
        import fode.scenes.toml_io as toml_io

        print(toml_io.__doc__)
        return 0
    if args.scene is None:
        print(
            "fode run: error: give a scene file or a shipped scene's name (fode run --list)", file=sys.stderr
        )
        return 2
    from fode.outputs import check_output_dir, check_output_file, check_png_name, sigterm_as_sigint
    from fode.scenes.toml_io import load_scene_file

    with sigterm_as_sigint():  # SIGTERM stops the run as Ctrl-C does
        try:
            scene_path = resolve_scene(args.scene)
            scene, _ = load_scene_file(scene_path)
            t_end, options = _options(args, scene)
            stem = scene_path.stem
            out = check_output_dir(args.out, "--out") if args.out is not None else None
            plot = check_output_file(args.plot, "--plot") if args.plot is not None else None
            if plot is not None:
                check_png_name(args.plot)
            if args.sweep is not None and not args.sweep.strip():
                raise ValueError("--sweep needs alpha=V1,V2,..., got an empty value")
            if not args.sweep and (args.scheduler is not None or args.workers is not None):
                raise ValueError(
                    "--workers and --scheduler apply to --sweep runs only; drop them or add --sweep"
                )
            if args.stream and (out is None or args.sweep):
                raise ValueError("--stream needs --out DIR (the trajectory goes there) and no --sweep")
            if args.sweep:
                if args.plot:
                    raise ValueError("--plot is not used with --sweep (it draws one run); drop one")
                return _run_sweep(args, scene, scene_path, t_end, options, stem, out or Path("."))
        except (ValueError, RuntimeError) as exc:
            print(f"fode run: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print("fode run: interrupted before the run started; nothing was written", file=sys.stderr)
            return 130
        return _run_one(args, scene, t_end, options, stem, out, plot)


def _run_one(args, scene, t_end: float, options: dict, stem: str, out: Path | None, plot: Path | None) -> int:
    """Simulate, write the files (manifest last), print the summary and the paths written."""
    from fode.outputs import OutputSet
    from fode.scenes.plot import format_time
    from fode.scenes.simulate import simulate

    stream = bool(getattr(args, "stream", False)) and out is not None
    outputs = OutputSet(out, stem, expected=output_names(stem, stream)) if out is not None else None
    tracker: dict = {"t": None}
    res = None
    try:
        if outputs is not None:
            outputs.begin()  # an earlier run's files are gone before this one starts
        if stream:
            assert out is not None
            options = {**options, "trajectory_dir": stream_dir(out, stem)}
        print(
            f"fode run: simulating {scene.name} to t = {format_time(t_end)} "
            "(Ctrl-C or SIGTERM stops and keeps what was computed)",
            file=sys.stderr,
            flush=True,
        )
        try:
            with _progress(_show_progress(args), tracker):
                res = simulate(scene, t_end, progress=True, **options)
        except KeyboardInterrupt:  # a third Ctrl-C/SIGTERM: the engine gave nothing back
            res = None
    except (ValueError, RuntimeError, OSError) as exc:
        print(f"fode run: error: {exc}", file=sys.stderr)
        if outputs is not None:
            _finish_quietly(outputs, False, "failed", str(exc))
        return 2
    except KeyboardInterrupt:
        print("fode run: interrupted before the run started", file=sys.stderr)
        if outputs is not None:
            _finish_quietly(outputs, False, "interrupted", "interrupted before the run started")
        return 130
    try:
        return _report(args, res, scene, t_end, stem, out, plot, outputs, tracker)
    except KeyboardInterrupt:  # yet another Ctrl-C while printing: the manifest still says so
        if outputs is not None:
            _finish_quietly(outputs, False, "interrupted", "interrupted (Ctrl-C) while writing the output")
        print("fode run: interrupted while writing; the manifest marks the output partial", file=sys.stderr)
        return 130


def _report(args, res, scene, t_end, stem, out, plot, outputs, tracker) -> int:
    from fode.outputs import announce

    if res is None:  # the engine gave nothing back: say how far it got
        data = _interrupted_stub(scene, stem, tracker["t"], t_end)
        interrupted = True
    else:
        data = result_dict(res)
        interrupted = bool(data["summary"]["interrupted"])
    written, failures, stopped = [], [], False
    jobs = _write_jobs(res, data, out, stem, plot)
    if outputs is not None:
        with outputs:
            written, failures, stopped = _write_all(jobs)
        if res is not None and "trajectory_dir" in res.extra:  # --stream: its manifest joins the set
            written.append(Path(res.extra["trajectory_dir"]) / "trajectory.manifest.json")
            outputs.record(written[-1])
        if stopped:  # name the files actually missing (a job may write two files)
            stream = "trajectory_dir" in (res.extra if res is not None else {})
            failures = [str(out / n) for n in output_names(stem, stream) if out / n not in outputs.files]
            failures += [str(plot)] if plot is not None and plot not in written else []
    else:
        written, failures, stopped = _write_all(jobs)
    manifest = None
    if outputs is not None:
        if stopped or interrupted:
            status = "interrupted"
            where = {
                (True, False): "while writing the output",
                (False, True): "before the end time",
                (True, True): "before the end time, and again while writing the output",
            }[(stopped, interrupted)]
            reason = f"interrupted (Ctrl-C or SIGTERM) {where}; " + (data["summary"].get("message") or "")
            if failures:
                reason += "; not written: " + ", ".join(failures)
        elif failures:
            status, reason = "write-failed", "not written: " + ", ".join(failures)
        else:
            status, reason = "complete", None
        manifest = _finish_quietly(outputs, status == "complete", status, reason)
    if res is None:
        print(json.dumps(data, indent=1) if args.json else data["summary"]["message"])
        print(f"fode run: {data['summary']['message']}", file=sys.stderr)
    elif args.json:
        print(json.dumps(data, indent=1, allow_nan=False))
    else:
        print_summary(res, data)
    announce("fode run", written + ([manifest] if manifest else []), args.json)
    if res is not None:
        for w in data["summary"]["warnings"]:
            print(f"warning: {w}", file=sys.stderr)
    if failures:
        print(f"fode run: error: not written: {', '.join(failures)}", file=sys.stderr)
    if interrupted or stopped:
        print(
            "fode run: interrupted (Ctrl-C or SIGTERM); the output holds the partial result"
            + (f", marked partial in {manifest}" if manifest else ""),
            file=sys.stderr,
        )
        return 130
    if failures:
        return 1
    return 0 if res.success else 1
