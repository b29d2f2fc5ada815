"""``fode rebound``: one contact of one law, numerical against analytic; or a parameter sweep.

    fode rebound --law fractional --k 5000 --c 0.4 --alpha 0.3 --mass 0.0042 --velocity 0.2 --json
    fode rebound --law fractional --k 5000 --c 0.4 --mass 0.0042 --velocity 0.2 \\
        --sweep alpha=0:0.6:61 --plot sweep.png
"""

from __future__ import annotations

import argparse
import json
import sys

HELP = "single-contact rebound analysis for one contact law"

_SWEEPABLE = ("alpha", "velocity", "k", "c", "k_unload", "mass", "gravity")

#: the axis label (with its unit) of each parameter
UNITS = {
    "alpha": "fractional order alpha [-]",
    "velocity": "impact speed [m/s]",
    "k": "stiffness k [N/m]",
    "c": "damping c [kg/s]",
    "k_unload": "unloading stiffness k_unload [N/m]",
    "mass": "mass [kg]",
    "gravity": "gravity (acceleration into the contact) [m/s^2]",
}

#: the parameters (flags) each law needs; any other law parameter given is an error
LAW_FLAGS = {
    "linear": ("c",),
    "kuwabara-kono": ("c",),
    "walton-braun": ("k_unload",),
    "fractional": ("c", "alpha"),
}


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def check_law_flags(law: str, params: dict, sweep: str | None = None) -> None:
    """Every flag the law needs is given (or swept) and no law parameter it ignores is."""
    swept = parse_sweep(sweep)[0] if sweep else None
    for name in LAW_FLAGS[law]:
        if params.get(name) is None and swept != name:
            raise ValueError(f"--law {law} needs {_flag(name)} (the parameter {name})")
    for name in ("c", "k_unload", "alpha"):
        if name not in LAW_FLAGS[law] and (params.get(name) is not None or swept == name):
            users = [f"--law {n}" for n, f in LAW_FLAGS.items() if name in f]
            how = f"--sweep {swept}=..." if swept == name else _flag(name)
            raise ValueError(
                f"{how} is not used by --law {law} (only by {', '.join(users)}); "
                f"drop it or choose another --law"
            )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from fode.contact.laws import LAW_NAMES, RELEASE_CRITERIA

    parser.add_argument("--law", required=True, choices=LAW_NAMES, help="contact law")
    parser.add_argument("--k", type=float, required=True, help="stiffness k (N/m; N/m^1.5 for Kuwabara-Kono)")
    parser.add_argument(
        "--c", type=float, default=None, help="damping c (kg/s; linear, kuwabara-kono, fractional)"
    )
    parser.add_argument(
        "--k-unload", type=float, default=None, help="unloading stiffness (N/m; --law walton-braun only)"
    )
    parser.add_argument(
        "--alpha", type=float, default=None, help="fractional order alpha in [0, 1] (--law fractional only)"
    )
    parser.add_argument("--mass", type=float, required=True, help="particle (or reduced) mass, kg")
    parser.add_argument("--velocity", type=float, required=True, help="impact speed > 0, m/s")
    parser.add_argument(
        "--gravity", type=float, default=0.0, help="acceleration into the contact (9.81 on a plate)"
    )
    parser.add_argument(
        "--release",
        default="overlap",
        choices=RELEASE_CRITERIA,
        help="the contact ends when the overlap (default) or the force reaches zero",
    )
    parser.add_argument("--method", default="pece", help="fode.solve method (default pece)")
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help="steps per contact-time scale (default 8000, with --sweep 2000)",
    )
    parser.add_argument(
        "--rtol",
        type=float,
        default=None,
        help="error control instead of fixed steps: relative tolerance (> 0; "
        "1e-8 gives e, t_c to about 1e-8; not with --steps)",
    )
    parser.add_argument(
        "--atol",
        type=float,
        default=None,
        help="absolute tolerance (>= 0; default rtol times each component's scale)",
    )
    parser.add_argument(
        "--sweep",
        default=None,
        metavar="NAME=START:STOP:COUNT",
        help=f"sweep one parameter ({', '.join(_SWEEPABLE)}) over a linspace; "
        "writes a plot of e and t_c (--plot FILE, default "
        "rebound-sweep-NAME.png)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object (a list for --sweep)")
    parser.add_argument(
        "--plot",
        default=None,
        metavar="FILE",
        help="PNG: force-overlap loop and overlap history (sweep: e and t_c vs the parameter)",
    )


def parse_sweep(text: str):
    """``NAME=START:STOP:COUNT`` -> (name, numpy linspace)."""
    import numpy as np

    try:
        name, rng = text.split("=")
        start, stop, count = rng.split(":")
        start, stop, count = float(start), float(stop), int(count)
    except ValueError:
        raise ValueError(f"--sweep must look like NAME=START:STOP:COUNT, got {text!r}") from None
    name = name.strip().replace("-", "_")
    if name not in _SWEEPABLE:
        raise ValueError(f"--sweep parameter must be one of {_SWEEPABLE}, got {name!r}")
    if count < 1:
        raise ValueError(f"--sweep COUNT must be >= 1, got {count}")
    return name, np.linspace(start, stop, count)


def _params(args) -> dict:
    return {
        "k": args.k,
        "c": args.c,
        "k_unload": args.k_unload,
        "alpha": args.alpha,
        "mass": args.mass,
        "velocity": args.velocity,
        "gravity": args.gravity,
    }


def analyse(
    law_name: str,
    params: dict,
    release: str = "overlap",
    method: str = "pece",
    steps: int | None = None,
    rtol: float | None = None,
    atol: float | None = None,
) -> tuple[dict, object]:
    """One rebound: a JSON-ready dict (numerical, ``analytic`` where one exists, ``difference``)
    and the :class:`~fode.contact.rebound.ReboundResult`."""
    from fode.contact.analytic import analytic_rebound
    from fode.contact.calibration import kuwabara_kono_rebound
    from fode.contact.laws import Fractional, KuwabaraKono, law_from_name
    from fode.contact.rebound import contact_time_scale, rebound

    law = law_from_name(
        law_name, k=params["k"], c=params["c"], k_unload=params["k_unload"], alpha=params["alpha"]
    )
    m, v, g = params["mass"], params["velocity"], params["gravity"]
    h = None
    if steps is not None and (rtol is not None or atol is not None):
        raise ValueError("give either --steps (fixed steps) or --rtol/--atol (error control), not both")
    if rtol is not None and not (rtol > 0 and rtol < 1):
        raise ValueError(f"--rtol must be in (0, 1), got {rtol}")
    if atol is not None and not (atol >= 0 and atol < float("inf")):
        raise ValueError(f"--atol must be a finite number >= 0, got {atol}")
    if steps is not None:
        if steps < 10:
            raise ValueError(f"--steps must be >= 10, got {steps}")
        h = contact_time_scale(law.at_onset(v, 1), m, v) / steps
    res = rebound(law, m, v, gravity=g, release=release, h=h, method=method, rtol=rtol, atol=atol)
    out = {
        "law": law_name,
        "release": release,
        **{k: val for k, val in params.items() if val is not None},
        "restitution": res.restitution,
        "contact_time": res.contact_time if res.released else None,
        "max_overlap": res.max_overlap,
        "released": res.released,
        "energy_dissipated": res.energy_dissipated,
        "h": res.h,
        "rtol": res.rtol,
        "method": res.method,
        "nsteps": res.nsteps,
        "message": res.message,
        "trapped": res.trapped,
        "reason": res.reason or None,
        "critical_order": res.critical_order,
    }
    ref = analytic_rebound(law, m, v, gravity=g, release=release)
    fractional = isinstance(law, Fractional) and 0.0 < float(law.alpha) < 1.0
    source = "Mittag-Leffler solution (mpmath)" if fractional else "closed form"
    if ref is None and isinstance(law, KuwabaraKono) and g == 0:
        ref, source = kuwabara_kono_rebound(law.k, law.c, m, v, release), "solve_ivp (DOP853)"
    if ref is not None:
        a = ref.as_dict()
        if not ref.released:
            a["contact_time"] = None
        a["source"] = source
        out["analytic"] = a
        diff = {"released": res.released == ref.released}
        if ref.released and res.released:
            diff.update(
                restitution=res.restitution - ref.restitution,
                contact_time=res.contact_time - ref.contact_time,
            )
            if ref.max_overlap:
                diff["max_overlap"] = res.max_overlap - ref.max_overlap
        out["difference"] = diff
    return out, res


def _fmt(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return str(x)
    return f"{x:.10g}"


def law_title(law: str, params: dict, release: str) -> str:
    """``fractional law: alpha = 0.3, k = 5000 N/m, c = 0.4 kg/s; m = ..., v0 = ...``."""
    units = {"k": "N/m", "c": "kg/s", "k_unload": "N/m", "alpha": ""}
    if law == "kuwabara-kono":
        units["k"] = "N/m^1.5"
    parts = [
        f"{n} = {params[n]:g}" + (f" {u}" if u else "")
        for n, u in (("alpha", ""), ("k", units["k"]), ("c", "kg/s"), ("k_unload", "N/m"))
        if params.get(n) is not None
    ]
    rest = [
        f"{lab} = {params[n]:g} {u}"
        for n, lab, u in (("mass", "m", "kg"), ("velocity", "v0", "m/s"), ("gravity", "g", "m/s^2"))
        if params.get(n) is not None and (n != "gravity" or params[n])
    ]
    return f"{law} law: {', '.join(parts)}; {', '.join(rest)}; release on {release}"


def plot_loop(res, path: str, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    a1.plot(res.overlap * 1e3, res.force)
    a1.set_xlabel("overlap z (mm)")
    a1.set_ylabel("normal force P (N)")
    a1.set_title("force-overlap loop")
    a1.axhline(0, color="0.7", lw=0.8)
    a2.plot(res.t * 1e3, res.overlap * 1e3)
    a2.set_xlabel("t - t* (ms)")
    a2.set_ylabel("overlap z (mm)")
    a2.axhline(0, color="0.7", lw=0.8)
    if not res.released:
        a2.set_title(
            "no release: " + ("stopped once trapped" if res.trapped else "t_max reached"), fontsize=9
        )
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sweep(rows: list[dict], name: str, path: str, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [r[name] for r in rows]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    a1.plot(x, [r["restitution"] for r in rows], "o", ms=3, label="fode.solve")
    a2.plot(
        x,
        [r["contact_time"] * 1e3 if r["contact_time"] else float("nan") for r in rows],
        "o",
        ms=3,
        label="fode.solve",
    )
    if any("analytic" in r for r in rows):
        ra = [r for r in rows if "analytic" in r]
        a1.plot([r[name] for r in ra], [r["analytic"]["restitution"] for r in ra], "-", label="analytic")
        a2.plot(
            [r[name] for r in ra],
            [
                r["analytic"]["contact_time"] * 1e3 if r["analytic"]["contact_time"] else float("nan")
                for r in ra
            ],
            "-",
            label="analytic",
        )
    a1.set_xlabel(UNITS.get(name, name))
    a1.set_ylabel("restitution e [-]")
    a2.set_xlabel(UNITS.get(name, name))
    a2.set_ylabel("contact time (ms)")
    a1.legend()
    a2.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    try:
        params = _params(args)
        check_law_flags(args.law, params, args.sweep)
        if args.sweep:
            return _run_sweep(args, params)
        out, res = analyse(args.law, params, args.release, args.method, args.steps, args.rtol, args.atol)
    except ValueError as exc:
        print(f"fode rebound: error: {exc}", file=sys.stderr)
        return 2
    if args.plot:
        plot_loop(res, args.plot, law_title(args.law, params, args.release))
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    a = out.get("analytic")
    d = out.get("difference", {})
    grid = f"rtol={res.rtol:.3g}" if res.rtol is not None else f"h={res.h:.4g} s"
    print(f"{args.law} law, release={args.release}, {grid}, {res.nsteps} steps ({res.method})")
    print(f"{'quantity':<14} {'numerical':>18} {'analytic':>18} {'difference':>12}")
    for key in ("restitution", "contact_time", "max_overlap", "released"):
        av = a.get(key) if a else None
        dv = d.get(key) if key != "released" else None
        dv = f"{dv:.3g}" if isinstance(dv, float) else "-"
        print(f"{key:<14} {_fmt(out[key]):>18} {_fmt(av):>18} {dv:>12}")
    print(f"{'energy (J)':<14} {_fmt(out['energy_dissipated']):>18}   (work of the contact force)")
    if a:
        print(f"analytic reference: {a['source']}")
    if not res.released:
        print(f"not released: {res.reason or res.message}")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0


#: steps per contact-time scale in a sweep unless --steps is given (e, t_c to about 1e-5)
SWEEP_STEPS = 2000


def _run_sweep(args, params: dict) -> int:
    name, values = parse_sweep(args.sweep)
    tol = args.rtol is not None or args.atol is not None
    steps = SWEEP_STEPS if args.steps is None and not tol else args.steps
    rows = []
    for val in values:
        p = dict(params)
        p[name] = float(val)
        out, _ = analyse(args.law, p, args.release, args.method, steps, args.rtol, args.atol)
        rows.append(out)
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"{name:>10} {'e':>16} {'e analytic':>16} {'t_c (s)':>16} {'t_c analytic':>16} {'released':>9}")
        for r in rows:
            a = r.get("analytic", {})
            print(
                f"{r[name]:>10.4g} {_fmt(r['restitution']):>16} {_fmt(a.get('restitution')):>16} "
                f"{_fmt(r['contact_time']):>16} {_fmt(a.get('contact_time')):>16} {str(r['released']):>9}"
            )
    path = args.plot or f"rebound-sweep-{name}.png"
    title = law_title(args.law, {k: v for k, v in params.items() if k != name}, args.release)
    plot_sweep(rows, name, path, f"{title}; {name} swept")
    if not args.json:
        print(f"plot written to {path}")
    return 0
