"""``fode rebound``: one contact of one law, numerical against analytic; or a parameter sweep.

    fode rebound --law fractional --k 5000 --c 0.4 --alpha 0.3 --mass 0.0042 --velocity 0.2 --json
    fode rebound --law fractional --k 5000 --c 0.4 --mass 0.0042 --velocity 0.2 \\
        --sweep alpha=0:0.6:61 --plot sweep.png
"""

from __future__ import annotations

import argparse
import json
import math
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


def check_point(law_name: str, params: dict) -> None:
    """Raise ValueError naming the parameter when one rebound's parameters are invalid (the
    law's, mass > 0, velocity > 0, gravity >= 0); a sweep checks every point before any runs."""
    from fode.contact.checks import check_positive
    from fode.contact.laws import law_from_name

    law_from_name(law_name, k=params["k"], c=params["c"], k_unload=params["k_unload"], alpha=params["alpha"])
    check_positive("mass", params["mass"])
    check_positive("velocity", params["velocity"])
    check_positive("gravity", params["gravity"], allow_zero=True)
    if not math.isfinite(0.5 * params["mass"] * params["velocity"] * params["velocity"]):
        raise ValueError(
            f"velocity = {params['velocity']:g} with mass = {params['mass']:g}: the kinetic energy "
            "m v^2 / 2 overflows double precision; give a smaller --velocity or --mass"
        )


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
    check_point(law_name, params)  # (before the step from the contact time scale)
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
    try:
        res = rebound(law, m, v, gravity=g, release=release, h=h, method=method, rtol=rtol, atol=atol)
    except ValueError as exc:
        if "uniform steps" not in str(exc):
            raise
        raise ValueError(
            f"--gravity {g:g} with --velocity {v:g}: the window solved, 4 (1 + g t_c / v) contact times "
            f"t_c, is too long for uniform steps (--steps); give a smaller --gravity or --rtol ({exc})"
        ) from None
    out = {
        "law": law_name,
        "release": release,
        **{k: val for k, val in params.items() if val is not None},
        "restitution": res.restitution if res.released else None,
        "restitution_reason": None if res.released else no_release_text(res.trapped, res.critical_order, law),
        "contact_time": res.contact_time if res.released else None,
        "max_overlap": res.max_overlap,
        "released": res.released,
        # W = int P dz: all dissipated once the contact has released; before, part of it is
        # stored (elastically, or in a fractional law's memory)
        "contact_work": res.energy_dissipated,
        "energy_dissipated": res.energy_dissipated if res.released else None,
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
            a["restitution"] = None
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


def never_releases(trapped: bool, critical_order: float | None, law) -> bool:
    """True when a contact that has not released provably never will: the run stopped it as
    trapped, or its order is above the critical order for its load."""
    alpha = getattr(law, "alpha", None)
    above = critical_order is not None and alpha is not None and float(alpha) > critical_order
    return bool(trapped or above)


def no_release_text(trapped: bool, critical_order: float | None, law) -> str:
    """``"none (trapped)"`` for a contact that never releases, else ``"none (no release by
    t_max)"``: what the table prints for e."""
    return "none (trapped)" if never_releases(trapped, critical_order, law) else "none (no release by t_max)"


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

    from fode.outputs import save_figure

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
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def plot_sweep(rows: list[dict], name: str, path: str, title: str = "") -> None:
    """PNG of e and t_c against the swept parameter: fode.solve's points, the analytic curve
    where one exists, trapped contacts marked as such and, for an order sweep, the critical
    order."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fode.outputs import save_figure

    rows = [r for r in rows if not r.get("error")]  # failed points have no e or t_c
    from fode.contact.rebound_plot import draw_critical_order, draw_sweep

    x = [r[name] for r in rows]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    if any("analytic" in r for r in rows):
        ra = [r for r in rows if "analytic" in r]
        draw_sweep(
            a1,
            a2,
            [r[name] for r in ra],
            [r["analytic"]["restitution"] for r in ra],
            [r["analytic"]["contact_time"] for r in ra],
            [r["analytic"]["released"] for r in ra],
            label="analytic",
            exact=True,
            color="tab:orange",
        )
    draw_sweep(
        a1,
        a2,
        x,
        [r["restitution"] for r in rows],
        [r["contact_time"] for r in rows],
        [r["released"] for r in rows],
        label="fode.solve",
        color="tab:blue",
    )
    crit = {r["critical_order"] for r in rows if r.get("critical_order") is not None}
    if name == "alpha" and len(crit) == 1 and min(x) <= min(crit) <= max(x):
        draw_critical_order((a1, a2), crit.pop())
    a1.set_xlabel(UNITS.get(name, name))
    a1.set_ylabel("restitution e [-]")
    a2.set_xlabel(UNITS.get(name, name))
    a2.set_ylabel("contact time (ms)")
    a1.legend(fontsize=8)
    a2.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from fode.outputs import announce, check_output_file, check_png_name

    try:
        params = _params(args)
        check_law_flags(args.law, params, args.sweep)
        if args.plot is not None:
            check_output_file(args.plot, "--plot")
            check_png_name(args.plot)
        if args.sweep is not None:
            if not args.sweep.strip():
                raise ValueError("--sweep needs NAME=START:STOP:COUNT, got an empty value")
            return _run_sweep(args, params)
        out, res = analyse(args.law, params, args.release, args.method, args.steps, args.rtol, args.atol)
    except ValueError as exc:
        print(f"fode rebound: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # the run itself failed (a non-finite solution, ...)
        print(f"fode rebound: error: the rebound run failed: {exc}", file=sys.stderr)
        return 1
    plot_error = None
    if args.plot:
        try:
            plot_loop(res, args.plot, law_title(args.law, params, args.release))
        except OSError as exc:
            plot_error = f"fode rebound: error: the plot {args.plot} was not written ({exc})"
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        a = out.get("analytic")
        d = out.get("difference", {})
        grid = f"rtol={res.rtol:.3g}" if res.rtol is not None else f"h={res.h:.4g} s"
        print(f"{args.law} law, release={args.release}, {grid}, {res.nsteps} steps ({res.method})")
        print(f"{'quantity':<14} {'numerical':>18} {'analytic':>18} {'difference':>12}")
        for key in ("restitution", "contact_time", "max_overlap", "released"):
            av = a.get(key) if a else None
            dv = d.get(key) if key != "released" else None
            dv = f"{dv:.3g}" if isinstance(dv, float) else "-"
            num = _fmt(out[key])
            if key == "restitution" and out[key] is None:
                num = out["restitution_reason"]
                if a and av is None:
                    av = num if a.get("released") is False else None
            print(f"{key:<14} {num:>18} {_fmt(av) if not isinstance(av, str) else av:>18} {dv:>12}")
        if res.released:
            lost = None
            if a and a.get("restitution") is not None and not args.gravity:
                lost = 0.5 * args.mass * args.velocity**2 * (1.0 - a["restitution"] ** 2)
            diff = f"{out['energy_dissipated'] - lost:.3g}" if lost is not None else "-"
            print(f"{'dissipated (J)':<14} {_fmt(out['energy_dissipated']):>18} {_fmt(lost):>18} {diff:>12}")
            print(
                "dissipated: the work of the contact force over the contact, lost for good at the "
                "release" + ("; analytic m v0^2 (1 - e^2) / 2" if lost is not None else "")
            )
        else:
            stored = "in the fractional memory" if args.law == "fractional" else "elastically"
            print(f"{'work (J)':<14} {_fmt(out['contact_work']):>18}")
            print(f"work: of the contact force so far (not released: dissipated + stored {stored})")
        if a:
            print(f"analytic reference: {a['source']}")
        if not res.released:
            print(f"not released: {res.reason or res.message}")
    if plot_error:
        print(plot_error, file=sys.stderr)
        return 1
    if args.plot:
        announce("fode rebound", [args.plot], args.json)
    return 0


#: steps per contact-time scale in a sweep unless --steps is given (e, t_c to about 1e-5)
SWEEP_STEPS = 2000


def _run_sweep(args, params: dict) -> int:
    from fode.outputs import announce, check_output_file, sigterm_as_sigint
    from fode.scenes.sweep import validate_points

    name, values = parse_sweep(args.sweep)
    path = args.plot or f"rebound-sweep-{name}.png"
    check_output_file(path, "--plot")
    tol = args.rtol is not None or args.atol is not None
    steps = SWEEP_STEPS if args.steps is None and not tol else args.steps
    points = [{**params, name: float(val)} for val in values]
    try:
        validate_points(lambda **t: check_point(args.law, {**params, **t}), [{name: p[name]} for p in points])
    except ValueError as exc:
        raise ValueError(f"--sweep {args.sweep}: {exc}") from None
    rows = []
    interrupted = False
    with sigterm_as_sigint():
        for p in points:
            try:
                if interrupted:
                    raise KeyboardInterrupt
                out, _ = analyse(args.law, p, args.release, args.method, steps, args.rtol, args.atol)
            except (ValueError, ArithmeticError, RuntimeError) as exc:  # one point fails, the others are kept
                out = {"law": args.law, name: p[name], "error": f"{type(exc).__name__}: {exc}"}
            except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the finished points are kept
                interrupted = True
                out = {"law": args.law, name: p[name], "error": "not run: interrupted"}
            rows.append(out)
    failed = [r for r in rows if r.get("error")]
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"{name:>10} {'e':>26} {'e analytic':>26} {'t_c (s)':>16} {'t_c analytic':>16} {'released':>9}")
        for r in rows:
            if r.get("error"):
                print(f"{r[name]:>10.4g} FAILED: {r['error']}")
                continue
            a = r.get("analytic", {})
            e = _fmt(r["restitution"]) if r["released"] else r["restitution_reason"]
            ea = _fmt(a.get("restitution"))
            if a and not a["released"]:
                ea = "none (trapped)"
            print(
                f"{r[name]:>10.4g} {e:>26} {ea:>26} "
                f"{_fmt(r['contact_time']):>16} {_fmt(a.get('contact_time')):>16} {str(r['released']):>9}"
            )
        crit = {r["critical_order"] for r in rows if r.get("critical_order") is not None}
        if len(crit) == 1:
            print(f"critical order {crit.pop():.6g}: above it the contact never releases (trapped)")
    title = law_title(args.law, {k: v for k, v in params.items() if k != name}, args.release)
    status = 0
    try:
        plot_sweep(rows, name, path, f"{title}; {name} swept")
        announce("fode rebound", [path], args.json)
    except OSError as exc:
        print(f"fode rebound: error: the plot {path} was not written ({exc})", file=sys.stderr)
        status = 1
    if interrupted:
        print("fode rebound: interrupted; the points not run are marked FAILED (not run)", file=sys.stderr)
        return 130
    if failed:
        print(
            f"fode rebound: {len(failed)} of {len(rows)} sweep points failed (marked FAILED)", file=sys.stderr
        )
        status = 1
    return status
