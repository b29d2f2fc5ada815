"""``fode report`` section: single-contact rebounds and the paper's Fig. 2.

Writes into ``out_dir``: ``rebound_alpha.csv`` / ``rebound_alpha.png`` (e and t_c against the
fractional order, numerical against the Mittag-Leffler reference, both release criteria),
``rebound_loops.png`` (force-overlap loop per law), ``fig2_falling_particle.png`` (Fig. 2(a):
particle dropped on a plate, linear law against the fractional law at alpha = 0.065),
``fig2b_misfit.png`` / ``fig2_fit.json`` (Fig. 2(b): misfit of the fractional trajectory against
the linear one as a function of alpha, for k, c of almost equal magnitude and the Fig. 2(a) pair).
"""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import numpy as np

from fode.outputs import atomic_write, save_figure, write_json

#: the paper's particle and contact (Figs. 3-4): m = 0.0042 kg, k = 5000 N/m, c = 0.4 kg/s
MASS, K, C, V = 0.0042, 5000.0, 0.4, 0.2
#: Fig. 2: drop from 0.03 m above the plate with downward speed 0.2 m/s, g = 9.81 m/s^2
GAP0, V0, GRAVITY = 0.03, 0.2, 9.81


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def alpha_table(alphas, steps: int) -> list[dict]:
    """e, t_c numerical (fode.solve) and analytic (Mittag-Leffler) for each order, both criteria."""
    from fode.contact.analytic import fractional_rebound
    from fode.contact.laws import Fractional
    from fode.contact.rebound import contact_time_scale, rebound

    rows = []
    for a in alphas:
        law = Fractional(K, C, float(a))
        h = contact_time_scale(law, MASS, V) / steps
        for release in ("overlap", "force"):
            ref = fractional_rebound(K, C, float(a), MASS, V, release=release)
            num = rebound(law, MASS, V, release=release, h=h, t_max=3 * contact_time_scale(law, MASS, V))
            row = {
                "alpha": float(a),
                "release": release,
                "released": num.released,
                "released_analytic": ref.released,
                "e": num.restitution,
                "e_analytic": ref.restitution,
                "t_c": num.contact_time if num.released else None,
                "t_c_analytic": ref.contact_time if ref.released else None,
            }
            row["e_rel_err"] = (
                abs(num.restitution / ref.restitution - 1) if ref.released and num.released else None
            )
            row["t_c_rel_err"] = (
                abs(num.contact_time / ref.contact_time - 1) if ref.released and num.released else None
            )
            rows.append(row)
    return rows


def _loops(out_dir: Path, steps: int) -> str:
    """Force-overlap loops of the four laws calibrated to the linear law's (e, t_c)."""
    from fode.contact.calibration import calibrate_kuwabara_kono
    from fode.contact.laws import Fractional, LinearSpringDashpot, WaltonBraun
    from fode.contact.rebound import contact_time_scale, rebound

    lin = LinearSpringDashpot(K, C)
    e, tc = lin.restitution(MASS), lin.contact_time(MASS)
    laws = {
        "linear (Cundall-Strack)": lin,
        "Kuwabara-Kono (same e, t_c)": calibrate_kuwabara_kono(e, tc, MASS, V),
        "Walton-Braun (same e, t_c)": WaltonBraun.from_restitution(e, tc, MASS),
        "fractional a = 0.065": Fractional(K, C, 0.065),
        "fractional a = 0.3": Fractional(K, C, 0.3),
    }
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    lines = ["| law | e | t_c (ms) | peak overlap (mm) |", "|---|---|---|---|"]
    for name, law in laws.items():
        r = rebound(law, MASS, V, h=contact_time_scale(law, MASS, V) / steps)
        ax.plot(r.overlap * 1e3, r.force, label=name)
        lines.append(
            f"| {name} | {r.restitution:.5f} | {r.contact_time * 1e3:.5f} | {r.max_overlap * 1e3:.5f} |"
        )
    ax.axhline(0, color="0.7", lw=0.8)
    ax.set_xlabel("overlap z (mm)")
    ax.set_ylabel("normal force P (N)")
    ax.set_title(f"force-overlap loops, m = {MASS} kg, v = {V} m/s")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out_dir / "rebound_loops.png", dpi=110)
    plt.close(fig)
    return "\n".join(lines)


def restitution_matched_alpha(e_target: float) -> float:
    """Order whose unloaded fractional restitution (Mittag-Leffler) equals ``e_target``."""
    from scipy.optimize import brentq

    from fode.contact.analytic import critical_alpha, fractional_dimensionless

    return brentq(
        lambda a: fractional_dimensionless(a).restitution - e_target, 0.0, critical_alpha() - 1e-6, xtol=1e-10
    )


def linear_drop_gap(
    k: float, c: float, mass: float, gap0: float, velocity0: float, gravity: float, t
) -> np.ndarray:
    """Closed-form height ``x - r`` of a particle dropped on a plate with the linear law (Eq. 14).

    Flights are parabolas; every contact solves ``m z'' + c z' + k z = m g`` exactly
    (matrix exponential of the affine system, so ``k = 0`` (pure dashpot) and ``c = 0`` (pure
    spring) are included) from ``z = 0`` at the impact speed, and releases where ``z`` returns to
    zero (the paper's criterion). A contact that cannot return to zero (overdamped, or an
    underdamped one that does not reach ``z = 0`` within two damped periods) rests to the end.
    ``t`` : sorted array of times >= 0 [s]. Returns the height at ``t`` [m] (negative = overlap).
    """
    from scipy.linalg import expm
    from scipy.optimize import brentq

    t = np.asarray(t, dtype=float)
    m, g = float(mass), float(gravity)
    M = np.array([[0.0, 1.0, 0.0], [-k / m, -c / m, g], [0.0, 0.0, 0.0]])

    def state(v: float, s) -> np.ndarray:  # (z, z') at times s after an impact at speed v
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return expm(M[None] * s[:, None, None]) @ np.array([0.0, v, 1.0])

    gap = np.empty_like(t)
    s_fall = (-velocity0 + math.sqrt(velocity0**2 + 2 * g * gap0)) / g
    sel = t <= s_fall
    gap[sel] = gap0 - velocity0 * t[sel] - 0.5 * g * t[sel] ** 2
    t_imp, v = s_fall, velocity0 + g * s_fall
    beta, w0sq = c / (2 * m), k / m
    for _ in range(10000):
        if t_imp >= t[-1]:
            break
        t_rel = math.inf
        if w0sq > beta**2:  # underdamped: the return to z = 0 lies within two damped periods
            period = 2 * math.pi / math.sqrt(w0sq - beta**2)
            s = np.linspace(0.0, 2 * period, 2001)[1:]
            z = state(v, s)[:, 0]
            i = np.flatnonzero(z <= 0.0)
            if i.size:
                lo = s[i[0] - 1] if i[0] > 0 else 0.5 * s[0]
                t_rel = t_imp + brentq(lambda x, v=v: state(v, x)[0, 0], lo, s[i[0]], xtol=1e-15, rtol=1e-14)
        sel = (t > t_imp) & (t <= t_rel)
        gap[sel] = -state(v, t[sel] - t_imp)[:, 0]
        if not math.isfinite(t_rel):
            break
        u = -float(state(v, t_rel - t_imp)[0, 1])  # upward speed leaving the plate
        t_imp = t_rel + 2 * u / g
        sel = (t > t_rel) & (t <= t_imp)
        s = t[sel] - t_rel
        gap[sel] = u * s - 0.5 * g * s**2
        v = u
    else:  # pragma: no cover - Zeno cascade
        raise RuntimeError("linear_drop_gap: more than 10000 contacts")
    return gap


#: Fig. 2(b): k and c of almost equal magnitude (N/m and kg/s; the paper states no values)
PAIRS_B = ((10.0, 10.0), (20.0, 20.0), (50.0, 50.0))


def fig2b_misfit(
    pairs, alphas, *, t_end: float = 0.6, steps: int = 100, max_steps: int = 1000, n_grid: int = 3000
) -> dict:
    """Misfit of the fractional trajectory (Eq. 15) against the linear one (Eq. 14) vs the order.

    For each ``(k, c)`` the particle of :data:`MASS` is dropped from :data:`GAP0` with downward
    speed :data:`V0`; the misfit is ``RMS(gap_frac - gap_lin) / GAP0`` on ``n_grid`` equally
    spaced times in ``[0, t_end]``. The linear trajectory is :func:`linear_drop_gap` (closed
    form); the fractional one is :func:`fode.contact.rebound.bouncing_trajectory` for
    ``0 <= alpha < 1`` and the closed-form pure dashpot ``c z'`` at ``alpha = 1``.

    A fractional run that stops before ``t_end`` (its contact released spuriously at a step too
    coarse for the stiff law) gets misfit ``None`` and is listed in ``"failed"``.

    Returns ``{(k, c): {"alpha": [...], "misfit": [...], "failed", "alpha_min", "misfit_min"}}``.
    """
    from fode.contact.laws import Fractional
    from fode.contact.rebound import bouncing_trajectory

    grid = np.linspace(0.0, t_end, n_grid)
    out = {}
    for k, c in pairs:
        ref = linear_drop_gap(k, c, MASS, GAP0, V0, GRAVITY, grid)
        mis, failed = [], []
        for a in alphas:
            if a >= 1.0:
                fr = linear_drop_gap(0.0, c, MASS, GAP0, V0, GRAVITY, grid)
            else:
                tr = bouncing_trajectory(
                    Fractional(k, c, float(a)),
                    MASS,
                    GAP0,
                    V0,
                    GRAVITY,
                    t_end=t_end,
                    steps=steps,
                    max_steps=max_steps,
                )
                # flights are sampled: the last point may fall a little short of t_end
                if tr.t[-1] < 0.99 * t_end:  # a contact stopped early (step too coarse): no value
                    mis.append(None)
                    failed.append((float(a), f"trajectory ended at t = {tr.t[-1]:.4g} s"))
                    continue
                fr = tr.gap_at(grid)
            mis.append(float(np.sqrt(np.mean((fr - ref) ** 2)) / GAP0))
        ok = [i for i, v in enumerate(mis) if v is not None]
        i = min(ok, key=lambda j: mis[j])
        out[(k, c)] = {
            "alpha": [float(a) for a in alphas],
            "misfit": mis,
            "failed": failed,
            "alpha_min": float(alphas[i]),
            "misfit_min": mis[i],
        }
    return out


def _fig2_verdict(res: dict) -> str:
    """What the misfit curves do and do not identify (text for the report)."""
    a = res[(K, C)]
    near = [(k, c) for (k, c) in res if (k, c) != (K, C)]
    mins = ", ".join(f"{res[p]['alpha_min']:g}" for p in near)
    at07 = ", ".join(f"{dict(zip(res[p]['alpha'], res[p]['misfit'], strict=False))[0.7]:.2g}" for p in near)
    return (
        f"**Verdict.** For the Fig. 2(a) pair the misfit has one sharp minimum, at alpha = "
        f"{a['alpha_min']:g} (paper: 0.065): the order is identifiable there. For k = c (almost equal "
        f"magnitude in SI units) the linear contact of this particle is strongly overdamped "
        f"(zeta = c / (2 sqrt(k m)) >> 1), the particle does not rebound, and the fractional misfit "
        f"falls with alpha towards the dashpot end (alpha = 1): its minimum is at alpha = {mins}; at the "
        f"paper's 0.7 it is {at07} of the drop height, with no minimum or kink there. For the pairs "
        "tried (k = c = " + ", ".join(f"{k:g}" for k, _ in near) + f" at m = {MASS} kg, all overdamped) "
        "alpha = 0.7 is therefore not found: the best order is the dashpot end. The paper gives no k, c "
        "for Fig. 2(b); an underdamped pair of almost equal magnitude at another mass is not covered here."
    )


def fig2(out_dir: Path, quick: bool) -> tuple[str, dict]:
    """Paper Fig. 2: (a) trajectories, linear (Eq. 14) against fractional (Eq. 15) at the paper's
    alpha = 0.065; (b) the misfit of the fractional trajectory against the linear one as a
    function of alpha for k, c of almost equal magnitude (and the Fig. 2(a) pair as contrast)."""
    from fode.contact.laws import Fractional
    from fode.contact.rebound import bouncing_trajectory

    t_end = 0.3
    # max_steps also floors the step of every contact: below ~1000 the Fig. 2(a) bounces are
    # under-resolved (at 500 the misfit at 0.065 grows from 0.017 to 0.086)
    steps, max_steps = (100, 1000) if quick else (200, 2000)
    if quick:
        alphas = [0.0, 0.03, 0.065, 0.1, 0.2, 0.4, 0.6, 0.7, 0.8, 0.9, 1.0]
    else:
        alphas = sorted(
            {round(x, 3) for x in np.linspace(0.0, 0.15, 16)}
            | {0.065}
            | {round(x, 3) for x in np.linspace(0.2, 1.0, 9)}
        )
    start = time.process_time()
    pairs = [(K, C), *(PAIRS_B[::2] if quick else PAIRS_B)]
    res = fig2b_misfit(pairs, alphas, t_end=t_end, steps=steps, max_steps=max_steps)
    cpu = time.process_time() - start
    plt = _plt()
    # (a) trajectories
    grid = np.linspace(0.0, t_end, 3000)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot(
        grid,
        linear_drop_gap(K, C, MASS, GAP0, V0, GRAVITY, grid) * 1e3,
        "-",
        lw=1.6,
        label="linear, Eq. 14 (closed form)",
    )
    a_min = res[(K, C)]["alpha_min"]
    for a, st in sorted({0.065: "--", a_min: ":"}.items()):
        tr = bouncing_trajectory(
            Fractional(K, C, a), MASS, GAP0, V0, GRAVITY, t_end=t_end, steps=steps, max_steps=max_steps
        )
        ax.plot(
            tr.t,
            tr.gap * 1e3,
            st,
            lw=1.3,
            label=f"fractional, Eq. 15, alpha = {a:g}" + (" (paper)" if a == 0.065 else " (misfit minimum)"),
        )
    ax.axhline(0, color="0.5", lw=0.8, label="plate")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("height of the lowest point x - r (mm)")
    ax.set_title(
        f"Fig. 2(a): m = {MASS} kg dropped from {GAP0 * 1e3:g} mm at {V0} m/s,\nk = {K:g} N/m, c = {C:g} kg/s"
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out_dir / "fig2_falling_particle.png", dpi=110)
    plt.close(fig)
    # (b) misfit against alpha, and the trajectories at the paper's 0.7 for one k = c pair
    fig, (ax, axt) = plt.subplots(1, 2, figsize=(13.0, 5.0), gridspec_kw={"width_ratios": [1.1, 1.0]})
    for (k, c), r in res.items():
        (line,) = ax.semilogy(
            r["alpha"],
            np.array(r["misfit"], dtype=float),
            "o-",
            ms=3.5,
            label=f"k = {k:g} N/m, c = {c:g} kg/s" + (" (Fig. 2a pair)" if k == K else ""),
        )
        ax.plot(r["alpha_min"], r["misfit_min"], "*", ms=13, color=line.get_color(), mec="k", mew=0.6)
    ax.plot([], [], "*", ms=11, color="w", mec="k", label="minimum of each curve")
    ax.axvline(0.065, color="0.4", ls="--", lw=1, label="paper, Fig. 2(a): alpha = 0.065")
    ax.axvline(0.7, color="0.4", ls=":", lw=1.4, label="paper, Fig. 2(b): alpha = 0.7")
    ax.set_xlabel("fractional order alpha of Eq. 15 (same k, c as the linear law)")
    ax.set_ylabel(f"misfit = RMS(x_frac - x_lin) over [0, {t_end:g} s] / drop height {GAP0 * 1e3:g} mm")
    ax.set_title(
        f"Fig. 2(b): which alpha reproduces the linear trajectory?\n"
        f"m = {MASS} kg dropped from {GAP0 * 1e3:g} mm at {V0} m/s, g = {GRAVITY} m/s^2"
    )
    ax.set_xlim(-0.02, 1.02)
    ax.legend(fontsize=7.5, loc="lower left")
    ax.grid(True, which="both", alpha=0.25)
    near = [p for p in res if p != (K, C)]
    kb, cb = near[len(near) // 2]
    # inset: the resting phase after the impact, where the curves differ (sub-millimetre)
    inset = axt.inset_axes((0.42, 0.3, 0.55, 0.38))
    curves = [(grid, linear_drop_gap(kb, cb, MASS, GAP0, V0, GRAVITY, grid), "-", 1.6, "linear, Eq. 14")]
    for a, st in sorted({0.7: "--", res[(kb, cb)]["alpha_min"]: ":"}.items()):
        if a >= 1.0:
            gap_a = linear_drop_gap(0.0, cb, MASS, GAP0, V0, GRAVITY, grid)
            t_a = grid
        else:
            tr = bouncing_trajectory(
                Fractional(kb, cb, a), MASS, GAP0, V0, GRAVITY, t_end=t_end, steps=steps, max_steps=max_steps
            )
            t_a, gap_a = tr.t, tr.gap
        label = f"fractional, Eq. 15, alpha = {a:g}" + (" (paper)" if a == 0.7 else " (misfit minimum)")
        curves.append((np.asarray(t_a), np.asarray(gap_a), st, 1.3, label))
    for t_c, gap_c, st, lw, label in curves:
        axt.plot(t_c, gap_c * 1e3, st, lw=lw, label=label)
        inset.plot(t_c, gap_c * 1e3, st, lw=lw)
    impact = float(next(t[np.argmax(g <= 0)] for t, g, *_ in curves[:1]))
    late = np.concatenate([g[t > impact + 0.02 * t_end] for t, g, *_ in curves]) * 1e3
    inset.set_xlim(impact, t_end)
    if late.size:
        span = float(late.max() - late.min()) or 1.0
        inset.set_ylim(float(late.min()) - 0.3 * span, min(float(late.max()) + 0.3 * span, 1.0))
    inset.axhline(0, color="0.5", lw=0.8)
    inset.set_title("zoom: after the impact (mm)", fontsize=7)
    inset.tick_params(labelsize=6)
    inset.grid(True, alpha=0.25)
    axt.axhline(0, color="0.5", lw=0.8, label="plate")
    axt.set_xlabel("time t (s)")
    axt.set_ylabel("height of the lowest point x - r (mm)")
    axt.set_title(f"trajectories for k = {kb:g} N/m, c = {cb:g} kg/s (overdamped: no rebound)", fontsize=10)
    axt.legend(fontsize=7.5, loc="upper right")
    axt.grid(True, alpha=0.25)
    fig.tight_layout()
    save_figure(fig, out_dir / "fig2b_misfit.png", dpi=110)
    plt.close(fig)

    from fode.contact.laws import LinearSpringDashpot

    info = {
        "cpu_s": cpu,
        "mass": MASS,
        "restitution_matched_alpha": restitution_matched_alpha(LinearSpringDashpot(K, C).restitution(MASS)),
        "t_end": t_end,
        "steps": steps,
        "max_steps": max_steps,
        "pairs": [{"k": k, "c": c, **r} for (k, c), r in res.items()],
    }
    write_json(out_dir / "fig2_fit.json", info, indent=2)
    rows = [
        "| k (N/m) | c (kg/s) | zeta = c / (2 sqrt(k m)) | alpha at minimum | misfit at minimum | "
        "misfit at 0.065 | misfit at 0.7 | orders that failed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (k, c), r in res.items():
        at = dict(zip(r["alpha"], r["misfit"], strict=False))

        def f3(x):
            return "failed" if x is None else f"{x:.3g}"

        rows.append(
            f"| {k:g} | {c:g} | {c / (2 * math.sqrt(k * MASS)):.3g} | {r['alpha_min']:g} | "
            f"{r['misfit_min']:.3g} | {f3(at[0.065])} | {f3(at[0.7])} | "
            f"{', '.join(f'{a:g}' for a, _ in r['failed']) or '-'} |"
        )
    text = "\n".join(
        [
            f"Particle m = {MASS} kg released {GAP0} m above the plate with downward speed {V0} m/s, "
            f"g = {GRAVITY} m/s^2, window {t_end} s. Linear law (Eq. 14) in closed form; fractional law "
            f"(Eq. 15, same k, c) by `bouncing_trajectory` ({steps} steps per contact-time scale, at "
            f"most {max_steps} steps for a resting contact). Misfit = RMS height difference / drop height, "
            f"on {len(alphas)} orders ({'quick' if quick else 'full'} grid; {cpu:.1f} s CPU).",
            "",
            *rows,
            "",
            _fig2_verdict(res),
            "",
            "![Fig. 2(a)](fig2_falling_particle.png)",
            "",
            "![Fig. 2(b)](fig2b_misfit.png)",
        ]
    )
    return text, info


def report_section(out_dir: Path, quick: bool) -> str:
    """Markdown for ``fode report``: e, t_c vs alpha, loops per law, Fig. 2."""
    from fode.contact.analytic import critical_alpha

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    alphas = [0.1, 0.3] if quick else [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6]
    steps = 300 if quick else 2000
    rows = alpha_table(alphas, steps)
    with atomic_write(out_dir / "rebound_alpha.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    ac = critical_alpha()
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    fine = np.linspace(0.0, 0.6, 7 if quick else 61)
    from fode.contact.analytic import fractional_rebound
    from fode.contact.rebound_plot import draw_critical_order, draw_sweep

    for release, style, col in (("overlap", "-", "tab:blue"), ("force", "--", "tab:green")):
        refs = [fractional_rebound(K, C, float(a), MASS, V, release=release) for a in fine]
        draw_sweep(
            a1,
            a2,
            fine,
            [r.restitution for r in refs],
            [r.contact_time for r in refs],
            [r.released for r in refs],
            label=f"Mittag-Leffler, release={release}",
            exact=True,
            ls=style,
            color=col,
        )
        sel = [r for r in rows if r["release"] == release]
        draw_sweep(
            a1,
            a2,
            [r["alpha"] for r in sel],
            [r["e"] for r in sel],
            [r["t_c"] for r in sel],
            [r["released"] for r in sel],
            label=f"fode.solve, {release}",
            ms=4,
            color=col,
            mfc="none",
        )
    draw_critical_order((a1, a2), ac, release="overlap")
    for ax in (a1, a2):
        ax.set_xlabel("fractional order alpha")
        ax.legend(fontsize=7)
    a1.set_ylabel("restitution e")
    a2.set_ylabel("contact time (ms)")
    fig.suptitle(f"fractional contact, k = {K:g} N/m, c = {C:g} kg/s, m = {MASS} kg, v = {V} m/s")
    fig.tight_layout()
    save_figure(fig, out_dir / "rebound_alpha.png", dpi=110)
    plt.close(fig)

    table = [
        "| alpha | release | e (fode) | e (ML) | rel. err | t_c ms (fode) | t_c ms (ML) | rel. err |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def f(x, fmt):
        return "-" if x is None else format(x, fmt)

    def e_text(e, released):  # a contact that never releases has no restitution
        return format(e, ".7f") if released else "none (trapped)"

    for r in rows:
        table.append(
            f"| {r['alpha']:.2f} | {r['release']} | {e_text(r['e'], r['released'])} | "
            f"{e_text(r['e_analytic'], r['released_analytic'])} | "
            f"{f(r['e_rel_err'], '.1e')} | {f(r['t_c'] and r['t_c'] * 1e3, '.6f')} | "
            f"{f(r['t_c_analytic'] and r['t_c_analytic'] * 1e3, '.6f')} | {f(r['t_c_rel_err'], '.1e')} |"
        )
    loops = _loops(out_dir, 300 if quick else 2000)
    fig2_text, _ = fig2(out_dir, quick)
    elapsed = time.perf_counter() - start
    return "\n".join(
        [
            f"Fractional law `P = c^a k^(1-a) D^a z` (paper Eq. 10) for one particle on a plate, "
            f"k = {K:g} N/m, c = {C:g} kg/s, m = {MASS} kg, impact speed {V} m/s, no gravity. "
            f"Numerical: `fode.contact.rebound` (PECE, {steps} steps per contact-time scale "
            "`pi (K/m)^(-1/(2-a))`, release located as a terminal event); reference: the Mittag-Leffler "
            "solution summed in mpmath (`fode.contact.analytic`). At the default 8000 steps the "
            "tests (`tests/test_rebound.py`) hold e and t_c to 1e-6 relative; t_c converges at "
            "order 2 - a (EOC test).",
            "",
            f'Critical order (no release with `release="overlap"`: cohesion): **a_c = {ac:.10f}** '
            "(first trough of `tau E_(2-a,2)(-tau^(2-a))` touches zero, bracketed + brentq). "
            'With `release="force"` the contact releases for every a < 1.',
            "",
            *table,
            "",
            "![e and t_c vs alpha](rebound_alpha.png)",
            "",
            "Force-overlap loops (Kuwabara-Kono and Walton-Braun calibrated to the linear law's e and t_c):",
            "",
            loops,
            "",
            "![loops](rebound_loops.png)",
            "",
            "### Paper Fig. 2: falling particle, linear against fractional",
            "",
            fig2_text,
            "",
            f"_Files: rebound_alpha.csv, rebound_alpha.png, rebound_loops.png, fig2_falling_particle.png, "
            f"fig2b_misfit.png, fig2_fit.json; computed in {elapsed:.1f} s ({'quick' if quick else 'full'})._",
        ]
    )
