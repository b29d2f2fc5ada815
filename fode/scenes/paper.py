"""The multiparticle scenes of the seed paper (Leszczynski, Figs. 3-7), as functions.

Parameters from the paper; where it leaves a choice open the choice is made here and stated
in the docstring (and in the report):

* Figs. 3/4 :func:`stack_scene`: four beads (r = 0.01 m, m = 0.0042 kg) stacked over a plate,
  the lowest ``l_1 = 0.03 m`` above it, neighbours ``l_j`` apart (5e-4 m or 0), all falling
  at 0.2 m/s under gravity; k = 5000 N/m, c = 0.4 kg/s for bead-bead and bead-plate.
* Fig. 5 :func:`switching_scene`: three beads falling in one line under gravity (no plate);
  alpha chosen at each contact's onset from its impact velocity, 0.45 below 0.5 m/s (the
  slow first contact: above the critical order 0.4009, the pair coheres) and 0.05 from 0.5 m/s
  on (the fast third bead).
* Fig. 6 :func:`planar_scene`: four discs in 2-D (radii, masses, k = 5000 N/m, c = 0.1 kg/s
  from the paper), the largest moving at (0, -0.4) m/s onto the three at rest; positions
  chosen here (:data:`PLANAR_POSITIONS`) so that it strikes the second off-centre, which
  drives the third and fourth; no gravity, no plate.
* Fig. 7 :func:`column_scene`: ``np`` touching beads (r = 1.5 mm, m = 1.414e-5 kg) moving at
  -0.5 m/s onto a plate that the lowest already touches, no gravity; coefficients for
  t_c = 1e-4 s, e = 0.949 from the reduced mass of each pair type (m/2 bead-bead, m
  bead-plate; Pournin et al. 2001), for the linear, Kuwabara-Kono (calibrated at the impact
  speed 0.5 m/s), Walton-Braun and fractional (alpha = 0.026, the linear k and c) laws.
"""

from __future__ import annotations

from functools import cache

from fode.contact.laws import ContactLaw, Fractional, LinearSpringDashpot, WaltonBraun
from fode.scenes.model import Particle, Plate, PowerLawOrder, Scene, StepOrder

__all__ = [
    "stack_scene",
    "switching_scene",
    "planar_scene",
    "column_scene",
    "column_laws",
    "column_time",
    "FIG7",
    "PLANAR_POSITIONS",
    "FIG7_LAWS",
]

G = 9.81

#: Fig. 7 constants (paper; Luding et al. 1994)
FIG7 = {
    "radius": 1.5e-3,
    "mass": 1.414e-5,
    "velocity": -0.5,
    "contact_time": 1e-4,
    "e": 0.949,
    "alpha": 0.026,
}
#: the laws of Fig. 7 (plus "event-driven" in the sweep)
FIG7_LAWS = ("linear", "kuwabara-kono", "walton-braun", "fractional")

#: Fig. 6 initial centres (m), chosen here: disc 1 above disc 2, offset 6 mm to the right so
#: the impact is oblique; discs 3 and 4 below-left and below-right of disc 2
PLANAR_POSITIONS = ((0.0, 0.075), (0.006, 0.04), (-0.022, 0.018), (0.021, 0.018))
PLANAR_RADII = (0.012, 0.01, 0.007, 0.005)
PLANAR_MASSES = (7.24e-3, 4.19e-3, 1.44e-3, 0.52e-3)


def stack_scene(
    alpha: float,
    gap: float = 5e-4,
    *,
    n: int = 4,
    law: ContactLaw | None = None,
    first_gap: float = 0.03,
    velocity: float = -0.2,
) -> Scene:
    """Figs. 3 (``gap = 5e-4``) and 4 (``gap = 0``): ``n`` beads over a plate under gravity."""
    r, m = 0.01, 0.0042
    if law is None:
        law = Fractional(5000.0, 0.4, alpha)
    parts = []
    x = first_gap + r
    for j in range(n):
        parts.append(Particle([x], [velocity], r, m, f"bead{j + 1}"))
        x += 2 * r + gap
    return Scene(
        parts,
        law,
        plates=[Plate([0.0], [1.0], "bottom")],
        plate_law=law,
        gravity=[-G],
        name=f"stack l={gap:g} alpha={alpha:g}",
        meta={"figure": 4 if gap == 0 else 3, "alpha": alpha, "gap": gap},
    )


def switching_scene(
    *, v_switch: float = 0.5, alpha_slow: float = 0.45, alpha_fast: float = 0.05, order_scope: str = "cluster"
) -> Scene:
    """Fig. 5: three beads in one line under gravity, order by impact velocity.

    With ``order_scope="cluster"`` (the paper's reading) the order set by the third bead's
    impact applies to the cohesive pair too, which then separates; with ``"contact"`` every
    contact keeps its onset order and the pair stays bonded.

    Bead 1 (lowest) starts at rest, bead 2 1 cm above it falls 0.3 m/s faster, bead 3 starts
    7 cm higher at -1.2 m/s; all accelerate equally, so the contacts are set by the relative
    motion only: 2 meets 1 at 0.3 m/s (alpha_slow), 3 meets the pair at about 1 m/s
    (alpha_fast)."""
    r, m = 0.01, 0.0042
    law = Fractional(5000.0, 0.4, StepOrder((v_switch,), (alpha_slow, alpha_fast)))
    parts = [
        Particle([0.0], [0.0], r, m, "bead1"),
        Particle([0.03], [-0.3], r, m, "bead2"),
        Particle([0.10], [-1.2], r, m, "bead3"),
    ]
    return Scene(
        parts,
        law,
        gravity=[-G],
        name="order switching with impact velocity",
        order_scope=order_scope,
        meta={
            "figure": 5,
            "v_switch": v_switch,
            "alpha_slow": alpha_slow,
            "alpha_fast": alpha_fast,
            "order_scope": order_scope,
        },
    )


def planar_scene(alpha: float, *, law: ContactLaw | None = None) -> Scene:
    """Fig. 6: four discs in 2-D, disc 1 at (0, -0.4) m/s onto the others at rest."""
    if law is None:
        law = Fractional(5000.0, 0.1, alpha)
    parts = [
        Particle(p, (0.0, -0.4) if k == 0 else (0.0, 0.0), r, m, f"disc{k + 1}")
        for k, (p, r, m) in enumerate(zip(PLANAR_POSITIONS, PLANAR_RADII, PLANAR_MASSES, strict=False))
    ]
    return Scene(parts, law, name=f"four discs alpha={alpha:g}", meta={"figure": 6, "alpha": alpha})


@cache
def column_laws(
    law: str, alpha: float | None = None, A: float | None = None, b: float | None = None
) -> tuple[ContactLaw, ContactLaw]:
    """(bead-bead, bead-plate) laws of Fig. 7: coefficients from t_c and e with the reduced
    mass m/2 (two beads) and m (bead on the plate). ``law="fractional"`` takes the linear k and
    c with ``alpha`` (default 0.026), or the order ``A np^b`` when ``A`` and ``b`` are given."""
    from fode.contact.calibration import calibrate_kuwabara_kono

    m, tc, e = FIG7["mass"], FIG7["contact_time"], FIG7["e"]
    out = []
    for mass in (m / 2.0, m):
        if law == "linear":
            out.append(LinearSpringDashpot.from_restitution(e, tc, mass))
        elif law == "walton-braun":
            out.append(WaltonBraun.from_restitution(e, tc, mass))
        elif law == "kuwabara-kono":
            out.append(calibrate_kuwabara_kono(e, tc, mass, abs(FIG7["velocity"])))
        elif law == "fractional":
            lin = LinearSpringDashpot.from_restitution(e, tc, mass)
            if A is not None and b is not None:
                order = PowerLawOrder(float(A), float(b))
            else:
                order = FIG7["alpha"] if alpha is None else float(alpha)
            out.append(Fractional(lin.k, lin.c, order))
        else:
            raise ValueError(f"law must be one of {FIG7_LAWS}, got {law!r}")
    return out[0], out[1]


def column_scene(
    n_particles: int,
    law: str = "fractional",
    *,
    alpha: float | None = None,
    A: float | None = None,
    b: float | None = None,
    release: str = "overlap",
) -> Scene:
    """Fig. 7: ``n_particles`` touching beads at -0.5 m/s, the lowest touching the plate;
    ``release``: the contacts' release criterion (:class:`fode.scenes.Scene`)."""
    if int(n_particles) != n_particles or n_particles < 1:
        raise ValueError(f"n_particles must be an integer >= 1, got {n_particles!r}")
    r, m, v = FIG7["radius"], FIG7["mass"], FIG7["velocity"]
    pp, pw = column_laws(law, alpha, A, b)
    parts = [Particle([r * (2 * k + 1)], [v], r, m, f"bead{k + 1}") for k in range(int(n_particles))]
    return Scene(
        parts,
        pp,
        plates=[Plate([0.0], [1.0], "bottom")],
        plate_law=pw,
        name=f"column np={n_particles} {law}",
        release=release,
        meta={"figure": 7, "law": law, "np": int(n_particles), "alpha": alpha, "A": A, "b": b},
    )


def column_time(n_particles: int) -> float:
    """A generous end time for the Fig. 7 column: the compression wave crosses the column and
    back (about 2 np contact times) plus margin; runs stop earlier once all separate."""
    return FIG7["contact_time"] * (4.0 * n_particles + 10.0)


# --------------------------------------------------------------------------- Fig. 7 points
#: a Fig. 7 energy ratio counts as final when it cannot change by more than this any more
RATIO_TOL = 1e-4
#: cap of a Fig. 7 run, in contact times: ``FINAL_CAP_A np + FINAL_CAP_B``
FINAL_CAP = (40.0, 100.0)


class SettledRatio:
    """``stop_when`` test of :func:`fode.scenes.simulate` for the Fig. 7 energy ratio.

    Finality criterion: a column is *final* when every pair has separated and recedes (status
    1: the kinetic energy can never change again), or when it is *settled*: after the
    compression wave has crossed the column and back (``t >= t_min``), the ratio
    ``E_kin(t) / E_kin(0)`` has changed by at most ``tol / 4`` over the last doubling of the
    run time (``[t/2, t]``). For a tail that decays at least like ``t^(-1/2)`` (the fractional
    memory's creep) the sum of all later doublings is below ``tol / (4 (1 - 2^(-1/2))) < tol``,
    so the ratio is final to ``tol``. Picklable (a class, not a closure)."""

    def __init__(
        self, kinetic0: float, masses, t_min: float, tol: float = RATIO_TOL, check_every: int = 20
    ) -> None:
        import numpy as np

        self.k0, self.m = float(kinetic0), np.asarray(masses, float)
        self.t_min, self.tol, self.every = float(t_min), float(tol), int(check_every)
        self.t: list[float] = [0.0]
        self.r: list[float] = [1.0]

    def __call__(self, t: float, x, v, n_active: int) -> str | None:
        import bisect

        import numpy as np

        ratio = float(0.5 * np.sum(self.m * np.sum(v * v, axis=1))) / self.k0
        self.t.append(t)
        self.r.append(ratio)
        if t < self.t_min or len(self.t) % self.every:
            return None
        k = bisect.bisect_left(self.t, 0.5 * t)
        change = float(np.max(self.r[k:]) - np.min(self.r[k:]))
        if change <= 0.25 * self.tol:
            return (
                f"energy ratio settled at t = {t:.6g}: it changed by {change:.2g} over "
                f"[t/2, t] with {n_active} contacts still active (final to {self.tol:g})"
            )
        return None


def fig7_point(
    law: str,
    n_particles: int,
    alpha: float | None = None,
    A: float | None = None,
    b: float | None = None,
    steps_per_contact: int = 50,
    tol: float = RATIO_TOL,
    rtol: float | None = None,
    release: str = "overlap",
    events: str | None = None,
) -> dict:
    """One point of Fig. 7: the energy ratio (final / initial kinetic energy) of the column
        of ``n_particles`` for ``law`` in :data:`FIG7_LAWS` or ``"event-driven"``.

        The run goes on until the ratio is final (:class:`SettledRatio`: every pair separated
        and receding, or a bonded cluster whose ratio can no longer change by ``tol``), at most
        ``40 np + 100`` contact times. ``final`` says whether it was reached and ``finality``
        how ("separated", "settled", or why not); a ratio that is not final must not be used as
        a Fig. 7 value. ``rtol``: error-controlled steps (:func:`fode.scenes.simulate.simulate`)
        instead of ``steps_per_contact``. ``release``: the contacts' release criterion ("overlap",
        the paper's, or "force"; the event-driven reference has none). ``events``: how contact
    events are located (:func:`fode.scenes.simulate.simulate`; default ``"auto"``). Module-level (picklable) so that :func:`fode.scenes.sweep.run_sweep` can
        farm it out."""
    import time

    from fode.scenes.event_driven import event_driven_column
    from fode.scenes.simulate import simulate

    n = int(n_particles)
    start = time.perf_counter()
    if law == "event-driven":
        r, m, v = FIG7["radius"], FIG7["mass"], FIG7["velocity"]
        x = [r * (2 * k + 1) for k in range(n)]
        res = event_driven_column(x, [v] * n, r, m, FIG7["e"], plate=0.0)
        return {
            "energy_ratio": res.energy_ratio,
            "status": res.status,
            "separated": True,
            "final": res.status == "separated",
            "finality": res.status,
            "n_collisions": res.n_collisions,
            "collapse": res.collapse_time is not None,
            "wall_time_s": time.perf_counter() - start,
        }
    scene = column_scene(n, law, alpha=alpha, A=A, b=b, release=release)
    tc = FIG7["contact_time"]
    settle = SettledRatio(scene.kinetic_energy(), scene.masses, column_time(n), tol)
    res = simulate(
        scene,
        tc * (FINAL_CAP[0] * n + FINAL_CAP[1]),
        steps_per_contact=steps_per_contact,
        stop_when_separated=True,
        record_every=10**9,
        stop_when=settle,
        rtol=rtol,
        events=events,
        max_work=None,  # t_end is a cap: the settled/separated stop ends the run long before
    )
    if res.status == 1:
        finality = "separated"
    elif res.status == 3:
        finality = "settled"
    elif res.status == 0:
        finality = (
            f"not final: still changing at the cap t = {res.t[-1]:.4g} s "
            f"({FINAL_CAP[0]:g} np + {FINAL_CAP[1]:g} contact times)"
        )
    else:
        finality = f"not final: run stopped (status {res.status}): {res.message}"
    orders = sorted({c.order for c in res.contacts if c.order is not None})
    return {
        "energy_ratio": res.energy_ratio,
        "status": res.status,
        "separated": res.status == 1,
        "final": res.status in (1, 3),
        "finality": finality,
        "message": res.message,
        "t_end": float(res.t[-1]),
        "n_steps": res.nsteps,
        "contact_steps": res.contact_steps,
        "energy_error": res.energy_error,
        "order": orders[0] if len(orders) == 1 else (orders or None),
        "wall_time_s": time.perf_counter() - start,
    }


class NotFinal(RuntimeError):
    """A Fig. 7 run whose energy ratio is not final (see :class:`SettledRatio`)."""


class NoMatch(ValueError):
    """No order in the bracket gives the target ratio; ``ratios`` holds the ratios at the
    bracket's ends, ``{alpha: ratio}``."""

    def __init__(self, message: str, ratios: dict[float, float]) -> None:
        super().__init__(message)
        self.ratios = ratios


def matching_order(
    n_particles: int,
    target_ratio: float,
    *,
    lo: float = 1e-3,
    hi: float = 0.4,
    xtol: float = 2e-4,
    steps_per_contact: int = 40,
    guess: float | None = None,
    rtol: float | None = None,
    release: str = "overlap",
) -> float:
    """The fixed order alpha' for which the fractional column of ``n_particles`` has the
    energy ratio ``target_ratio`` (Brent's method on alpha in [lo, hi]; the ratio falls as
    alpha grows). ``guess``: start from a bracket around it (e.g. the neighbour's match).
    ``rtol``: error-controlled runs instead of ``steps_per_contact``; ``release``: the
    contacts' release criterion (:func:`fig7_point`; with "force" orders above the critical
    order 0.4009 release too, so ``hi`` may go up to 1).
    Raises ValueError when the target is outside the bracket, :class:`NotFinal` when a run
    on the way is not final (failed, or still changing at its cap)."""
    from scipy.optimize import brentq

    def f(a: float) -> float:
        row = fig7_point(
            "fractional",
            n_particles,
            alpha=a,
            steps_per_contact=steps_per_contact,
            rtol=rtol,
            release=release,
        )
        if not row["final"]:
            raise NotFinal(f"np = {n_particles}, alpha = {a:.6g}: {row['finality']}")
        return row["energy_ratio"] - target_ratio

    if guess is not None:
        a0, a1 = max(lo, guess * 0.9), min(hi, guess * 1.1)
        f0, f1 = f(a0), f(a1)
        while f0 * f1 > 0:
            if f0 < 0:  # ratio too low already at a0: go lower
                if a0 <= lo:
                    break
                a1, f1 = a0, f0
                a0 = max(lo, a0 * 0.8)
                f0 = f(a0)
            else:  # ratio too high still at a1: go higher
                if a1 >= hi:
                    break
                a0, f0 = a1, f1
                a1 = min(hi, a1 * 1.2)
                f1 = f(a1)
        lo, hi, f_lo, f_hi = a0, a1, f0, f1
    else:
        f_lo, f_hi = f(lo), f(hi)
    if f_lo * f_hi > 0:
        raise NoMatch(
            f"target ratio {target_ratio:.4g} for np = {n_particles} is not between "
            f"the ratios at alpha = {lo} and {hi} ({f_lo + target_ratio:.4g}, "
            f"{f_hi + target_ratio:.4g})",
            {lo: f_lo + target_ratio, hi: f_hi + target_ratio},
        )
    return float(brentq(f, lo, hi, xtol=xtol))


def fit_power_law(n_values, orders) -> tuple[float, float]:
    """Least-squares fit of ``log alpha' = log A + b log np``; returns ``(A, b)``."""
    import numpy as np

    ln, la = np.log(np.asarray(n_values, float)), np.log(np.asarray(orders, float))
    b, log_a = np.polyfit(ln, la, 1)
    return float(np.exp(log_a)), float(b)
