"""``fode report`` section: single-contact rebounds and the paper's Fig. 2.

Writes into ``out_dir``: ``rebound_alpha.csv`` / ``rebound_alpha.png`` (e and t_c against the
fractional order, numerical against the Mittag-Leffler reference, both release criteria),
``rebound_loops.png`` (force-overlap loop per law) and ``fig2_falling_particle.png`` /
``fig2_fit.json`` (linear law against the fitted fractional law, particle dropped on a plate).
"""
from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path

import numpy as np

#: the paper's particle and contact (Figs. 3-4): m = 0.0042 kg, k = 5000 N/m, c = 0.4 kg/s
MASS, K, C, V = 0.0042, 5000.0, 0.4, 0.2
#: Fig. 2: drop from 0.03 m above the plate with downward speed 0.2 m/s, g = 9.81 m/s^2
GAP0, V0, GRAVITY = 0.03, 0.2, 9.81
#: Fig. 2b: k and c of similar magnitude (our choice; the paper does not state its values)
K_B, C_B = 50.0, 20.0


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
            row = {"alpha": float(a), "release": release, "released": num.released,
                   "released_analytic": ref.released, "e": num.restitution, "e_analytic": ref.restitution,
                   "t_c": num.contact_time if num.released else None,
                   "t_c_analytic": ref.contact_time if ref.released else None}
            row["e_rel_err"] = abs(num.restitution / ref.restitution - 1) if ref.released and num.released else None
            row["t_c_rel_err"] = (abs(num.contact_time / ref.contact_time - 1)
                                  if ref.released and num.released else None)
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
        lines.append(f"| {name} | {r.restitution:.5f} | {r.contact_time * 1e3:.5f} | {r.max_overlap * 1e3:.5f} |")
    ax.axhline(0, color="0.7", lw=0.8)
    ax.set_xlabel("overlap z (mm)")
    ax.set_ylabel("normal force P (N)")
    ax.set_title(f"force-overlap loops, m = {MASS} kg, v = {V} m/s")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "rebound_loops.png", dpi=110)
    plt.close(fig)
    return "\n".join(lines)


def restitution_matched_alpha(e_target: float) -> float:
    """Order whose unloaded fractional restitution (Mittag-Leffler) equals ``e_target``."""
    from scipy.optimize import brentq

    from fode.contact.analytic import critical_alpha, fractional_dimensionless

    return brentq(lambda a: fractional_dimensionless(a).restitution - e_target, 0.0,
                  critical_alpha() - 1e-6, xtol=1e-10)


def fig2(out_dir: Path, quick: bool) -> tuple[str, dict]:
    """Paper Fig. 2: linear (Eq. 14) against fractional (Eq. 15), alpha fitted to the trajectory."""
    from fode.contact.calibration import fit_alpha_to_linear
    from fode.contact.laws import Fractional, LinearSpringDashpot
    from fode.contact.rebound import bouncing_trajectory

    t_end = 0.6
    steps = 100 if quick else 300
    info = {}
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, (label, k, c, alphas) in zip(axes, [
        ("a", K, C, np.linspace(0.0, 0.3, 4 if quick else 7)),
        ("b", K_B, C_B, np.linspace(0.3, 0.95, 3 if quick else 6)),
    ]):
        e_lin = LinearSpringDashpot(k, c).restitution(MASS) if (c / (2 * MASS)) ** 2 < k / MASS else 0.0
        if quick:  # no trajectory fit: restitution-matched order for (a), the paper's 0.7 for (b)
            a_q = restitution_matched_alpha(e_lin) if e_lin > 0 else 0.7
            lin = bouncing_trajectory(LinearSpringDashpot(k, c), MASS, GAP0, V0, GRAVITY, t_end=t_end,
                                      steps=steps, max_steps=3000)
            fit = {"alpha": a_q, "rms": None, "scan": [], "linear": lin}  # not fitted
        else:
            fit = fit_alpha_to_linear(k, c, MASS, GAP0, V0, GRAVITY, t_end=t_end, steps=steps, alphas=alphas)
        lin = fit["linear"]
        frac = bouncing_trajectory(Fractional(k, c, fit["alpha"]), MASS, GAP0, V0, GRAVITY, t_end=t_end,
                                   steps=steps, max_steps=3000 if quick else 5000)
        entry = {"k": k, "c": c, "alpha_fit": fit["alpha"], "rms_m": fit["rms"],
                 "scan": fit["scan"], "e_linear_unloaded": e_lin,
                 "linear_contacts": len(lin.contacts), "fractional_contacts": len(frac.contacts)}
        if e_lin > 0:
            entry["alpha_restitution_matched"] = restitution_matched_alpha(e_lin)
        info[label] = entry
        ax.plot(lin.t, lin.gap * 1e3, "s", ms=2.5, markevery=12, label="linear, Eq. 14")
        ax.plot(frac.t, frac.gap * 1e3, "^", ms=2.5, markevery=12, label=f"fractional, Eq. 15, a = {fit['alpha']:.3f}")
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("height of the lowest point x - r (mm)")
        ax.set_title(f"({label}) k = {k:g} N/m, c = {c:g} kg/s")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "fig2_falling_particle.png", dpi=110)
    plt.close(fig)
    (out_dir / "fig2_fit.json").write_text(json.dumps(info, indent=2))
    a, b = info["a"], info["b"]
    if quick:
        return (f"Quick mode: no trajectory fit. (a) k = {K:g}, c = {C:g}: the restitution-matched order "
                f"a = {a['alpha_fit']:.4f} (paper: 0.065); (b) k = {K_B:g}, c = {C_B:g} drawn at the paper's "
                "a = 0.7. Run the full report for the fitted orders.\n\n"
                "![Fig. 2](fig2_falling_particle.png)"), info
    text = (
        f"Particle (m = {MASS} kg) released {GAP0} m above the plate with downward speed {V0} m/s, "
        f"g = {GRAVITY} m/s^2, window {t_end} s; every contact solved by `rebound` with gravity "
        f"({steps} steps per contact-time scale), flights in closed form. Alpha minimises the RMS "
        "height difference to the linear trajectory (grid scan, then bounded Brent).\n\n"
        f"- (a) k = {K:g}, c = {C:g} (four orders apart): fitted **alpha = {a['alpha_fit']:.4f}** "
        f"(RMS {a['rms_m'] * 1e3:.3f} mm; paper: 0.065). The order whose unloaded Mittag-Leffler "
        f"restitution equals the linear e = {a['e_linear_unloaded']:.4f} is "
        f"{a.get('alpha_restitution_matched', float('nan')):.4f}: the fit is the restitution match.\n"
        f"- (b) k = {K_B:g}, c = {C_B:g} (same magnitude, our choice: the paper gives no values; the "
        f"linear contact is overdamped and the particle stays on the plate): fitted alpha = "
        f"{b['alpha_fit']:.3f} (RMS {b['rms_m'] * 1e3:.3f} mm, best at the upper end of the scan "
        f"{b['scan'][0][0]:.2f}..{b['scan'][-1][0]:.2f}); the paper reports 0.7 for its unstated values. "
        "Not reproduced quantitatively.\n\n"
        "![Fig. 2](fig2_falling_particle.png)"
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
    with open(out_dir / "rebound_alpha.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    ac = critical_alpha()
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    fine = np.linspace(0.0, 0.6, 7 if quick else 61)
    from fode.contact.analytic import fractional_rebound

    for release, style in (("overlap", "-"), ("force", "--")):
        refs = [fractional_rebound(K, C, float(a), MASS, V, release=release) for a in fine]
        a1.plot(fine, [r.restitution for r in refs], style, label=f"Mittag-Leffler, release={release}")
        a2.plot(fine, [r.contact_time * 1e3 if r.released else np.nan for r in refs], style,
                label=f"Mittag-Leffler, release={release}")
        sel = [r for r in rows if r["release"] == release]
        a1.plot([r["alpha"] for r in sel], [r["e"] for r in sel], "o", ms=4, label=f"fode.solve, {release}")
        a2.plot([r["alpha"] for r in sel], [r["t_c"] * 1e3 if r["t_c"] else np.nan for r in sel], "o", ms=4,
                label=f"fode.solve, {release}")
    for ax in (a1, a2):
        ax.axvline(ac, color="0.6", lw=0.8)
        ax.set_xlabel("fractional order alpha")
        ax.legend(fontsize=7)
    a1.set_ylabel("restitution e")
    a2.set_ylabel("contact time (ms)")
    fig.suptitle(f"fractional contact, k = {K:g} N/m, c = {C:g} kg/s, m = {MASS} kg, v = {V} m/s")
    fig.tight_layout()
    fig.savefig(out_dir / "rebound_alpha.png", dpi=110)
    plt.close(fig)

    table = ["| alpha | release | e (fode) | e (ML) | rel. err | t_c ms (fode) | t_c ms (ML) | rel. err |",
             "|---|---|---|---|---|---|---|---|"]
    f = lambda x, fmt: "-" if x is None else format(x, fmt)
    for r in rows:
        table.append(f"| {r['alpha']:.2f} | {r['release']} | {r['e']:.7f} | {r['e_analytic']:.7f} | "
                     f"{f(r['e_rel_err'], '.1e')} | {f(r['t_c'] and r['t_c'] * 1e3, '.6f')} | "
                     f"{f(r['t_c_analytic'] and r['t_c_analytic'] * 1e3, '.6f')} | {f(r['t_c_rel_err'], '.1e')} |")
    loops = _loops(out_dir, 300 if quick else 2000)
    fig2_text, _ = fig2(out_dir, quick)
    elapsed = time.perf_counter() - start
    return "\n".join([
        f"Fractional law `P = c^a k^(1-a) D^a z` (paper Eq. 10) for one particle on a plate, "
        f"k = {K:g} N/m, c = {C:g} kg/s, m = {MASS} kg, impact speed {V} m/s, no gravity. "
        f"Numerical: `fode.contact.rebound` (PECE, {steps} steps per contact-time scale "
        "`pi (K/m)^(-1/(2-a))`, release located as a terminal event); reference: the Mittag-Leffler "
        "solution summed in mpmath (`fode.contact.analytic`). At the default 8000 steps the "
        "tests (`tests/test_rebound.py`) hold e and t_c to 1e-6 relative; t_c converges at "
        "order 2 - a (EOC test).",
        "",
        f"Critical order (no release with `release=\"overlap\"`: cohesion): **a_c = {ac:.10f}** "
        "(first trough of `tau E_(2-a,2)(-tau^(2-a))` touches zero, bracketed + brentq). "
        "With `release=\"force\"` the contact releases for every a < 1.",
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
        f"fig2_fit.json; computed in {elapsed:.1f} s ({'quick' if quick else 'full'})._",
    ])
