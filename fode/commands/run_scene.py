"""``fode run scene.toml``: simulate a multiparticle scene read from a TOML file.

Prints a summary (contacts with onset/release times, energies); ``--json`` prints the whole
result as JSON instead, ``--out DIR`` writes ``<name>.json`` and ``<name>_contacts.csv`` there,
``--plot FILE`` a PNG of the trajectories. ``--sweep alpha=0.1,0.3,0.6`` runs the scene once
per value of the fractional order of both laws (``--workers N`` processes or a Dask
``--scheduler ADDRESS``) and writes ``<name>_sweep.csv/json``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "simulate a multiparticle scene read from a TOML file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from fode.scenes.sweep import add_executor_arguments

    parser.add_argument("scene", help="scene file (TOML; see fode.scenes.toml_io)")
    parser.add_argument("--t-end", type=float, default=None, help="end time [s] (default: the "
                        "file's [simulation] t_end)")
    parser.add_argument("--h", type=float, default=None, help="step size [s] (default: t_c/50)")
    parser.add_argument("--out", default=None, metavar="DIR", help="write JSON/CSV results here")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--plot", default=None, metavar="FILE", help="PNG of the trajectories")
    parser.add_argument("--sweep", default=None, metavar="alpha=V1,V2,...",
                        help="run once per fractional order (both laws must be fractional)")
    add_executor_arguments(parser)


def _options(args, sim: dict) -> tuple[float, dict]:
    t_end = args.t_end if args.t_end is not None else sim.get("t_end")
    if t_end is None:
        raise ValueError("no end time: pass --t-end or set [simulation] t_end in the file")
    kw = {k: sim[k] for k in ("stop_when_separated", "steps_per_contact", "record_every")
          if k in sim}
    h = args.h if args.h is not None else sim.get("h")
    if h is not None:
        kw["h"] = h
    return float(t_end), kw


def sweep_point(path: str, alpha: float, t_end: float, options: dict) -> dict:
    """One run of a ``--sweep``: the scene of ``path`` with every fractional law at ``alpha``."""
    import dataclasses

    from fode.contact import Fractional
    from fode.scenes.simulate import simulate
    from fode.scenes.toml_io import load_scene_file

    scene, _ = load_scene_file(path)
    laws = {}
    for key in ("particle_law", "plate_law"):
        law = getattr(scene, key)
        if law is not None:
            if not isinstance(law, Fractional):
                raise ValueError(f"--sweep alpha needs fractional laws; {key} is {law.name}")
            laws[key] = Fractional(law.k, law.c, alpha)
    scene = dataclasses.replace(scene, **laws)
    res = simulate(scene, t_end, **options)
    return res.summary()


def _plot(res, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    if res.scene.dim == 1:
        for p in range(res.x.shape[1]):
            ax.plot(res.t, res.x[:, p, 0], lw=1, label=res.scene.label(p))
        ax.set_xlabel("t [s]")
        ax.set_ylabel("x [m]")
    else:
        for p in range(res.x.shape[1]):
            ax.plot(res.x[:, p, 0], res.x[:, p, 1], lw=1, label=res.scene.label(p))
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    ax.legend(fontsize=7)
    ax.set_title(res.scene.name, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from fode.scenes.simulate import simulate
    from fode.scenes.sweep import run_sweep, write_results
    from fode.scenes.toml_io import load_scene_file

    try:
        scene, sim = load_scene_file(args.scene)
        t_end, options = _options(args, sim)
        stem = Path(args.scene).stem
        if args.sweep:
            name, _, values = args.sweep.partition("=")
            if name.strip() != "alpha" or not values:
                raise ValueError(f"--sweep must look like alpha=0.1,0.5, got {args.sweep!r}")
            alphas = [float(v) for v in values.split(",")]
            rows = run_sweep(sweep_point, [{"path": args.scene, "alpha": a, "t_end": t_end,
                                            "options": options} for a in alphas],
                             workers=args.workers, scheduler=args.scheduler, desc=stem)
            for r in rows:
                r.pop("options", None)
            out = Path(args.out or ".")
            csv_path, json_path = write_results(rows, out, f"{stem}_sweep")
            if args.json:
                print(json.dumps(rows, indent=1, default=str))
            else:
                for r in rows:
                    print(f"alpha = {r['alpha']:<8g} energy ratio {r['energy_ratio']:.6g}  "
                          f"contacts {r['n_contacts']}  steps {r['n_steps']}  "
                          f"energy residual {r['energy_error']:.2g}  {r['wall_time_s']:.2f} s")
                print(f"written {csv_path} and {json_path}")
            return 0
        res = simulate(scene, t_end, **options)
    except (ValueError, RuntimeError) as exc:
        print(f"fode run: error: {exc}", file=sys.stderr)
        return 2
    data = res.as_dict()
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{stem}.json").write_text(json.dumps(data, indent=1, default=str))
        write_results([c.as_dict() for c in res.contacts], out, f"{stem}_contacts")
    if args.plot:
        _plot(res, args.plot)
    if args.json:
        print(json.dumps(data, indent=1, default=str))
    else:
        s = res.summary()
        print(f"{scene.name}: {scene.n_particles} particles, {len(scene.plates)} plates, "
              f"dim {scene.dim}, release on {scene.release}")
        print(f"{res.message}; {s['n_steps']} steps of h = {res.h:.3g} s, {s['nfev']} evaluations, "
              f"{s['wall_time_s']:.2f} s")
        print(f"{'contact':<14}{'t_on [s]':>12}{'t_off [s]':>12}{'v_imp [m/s]':>13}{'alpha':>8}"
              f"{'dissipated [J]':>16}")
        for c in res.contacts:
            t_off = "active" if c.t_off is None else f"{c.t_off:.6f}"
            order = "-" if c.order is None else f"{c.order:g}"
            print(f"{c.label:<14}{c.t_on:>12.6f}{t_off:>12}{c.impact_velocity:>13.4f}{order:>8}"
                  f"{c.dissipated:>16.4e}")
        e = res.energies
        print(f"kinetic energy {e['kinetic'][0]:.6g} J -> {e['kinetic'][-1]:.6g} J "
              f"(ratio {res.energy_ratio:.6g}); dissipated {e['dissipated'][-1]:.6g} J; "
              f"energy-balance residual {res.energy_error:.2g} (relative)")
    for w in res.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return 0 if res.success else 1
