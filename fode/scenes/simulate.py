"""Multiparticle simulation of a :class:`~fode.scenes.model.Scene` (equation 1 of the paper; no rotation).

The state integrated by :class:`fode.CaputoStepper` is a multi-order Caputo system::

    x_i' = v_i,   m_i v_i' = m_i g + sum_c P_c e_c          (order 1)
    D^(1-a_c) w_c = zdot_c,  w_c(t*_c) = 0                  (one per active fractional contact,
                                                             lower terminal = its onset t*_c)
    W_c' = P_c zdot_c,  W_c(t*_c) = 0                      (order 1: work absorbed by contact c)

:func:`simulate` drives a small engine, :class:`SceneEngine`, whose parts are named after what
they do (read them in this order):

* **step loop** (:meth:`SceneEngine.run`, :meth:`SceneEngine.step`): one stepper step of the
  fixed size ``h``, every onset and release an event component located inside the step (the
  step is re-taken with the exact shortened length);
* **candidates** (:meth:`SceneEngine.refresh_candidates`): the free pairs that may touch soon,
  from a neighbour search (:mod:`fode.scenes.neighbours`) with a margin of twice the distance
  the fastest pair can close in 8 steps, reused (Verlet-list style) until the particles may
  have used up that margin; a free pair found overlapping is an error (a missed onset);
* **onset** (:meth:`SceneEngine.open_contacts`): a gap reaching 0 opens a contact and adds its
  components (memory ``w``, work ``W``) to the stepper, lower terminal = now;
* **order switching** (:meth:`SceneEngine.switch_cluster_orders`, ``order_scope="cluster"``):
  the order chosen at a new onset replaces the order of every active fractional contact of its
  touching cluster (history kept, re-read at the new order);
* **release** (:meth:`SceneEngine.close_contacts`): the overlap returning to 0 (or, with
  ``release="force"``, the force reaching 0) ends the contact and removes its components;
  Walton-Braun contacts also get a turning-point event (``zdot = 0``) so that the running
  maximum overlap is exact;
* **recording and work accounting** (:class:`fode.scenes.recording.Recorder`): kept states and
  the energy ledger.

Force release (``release="force"``): a contact whose force reaches zero while the pair still
overlaps ends there; the pair moves on force-free at its residual overlap (its surfaces have
parted in the contact model: the force would be tensile otherwise). It is watched as a
*force-free overlapping pair*: if its overlap falls to 0 it is an ordinary free pair again;
if it approaches again first (``zdot`` turning positive while overlapping), a new contact
starts there, with its own lower terminal and the overlap it starts from, ``z0``: its law
acts on ``z - z0`` (the fractional memory variable starts at 0 and is unaffected). Under
either criterion a contact also ends if its overlap reaches 0.

Energy bookkeeping (checked by the tests): ``E_kin + E_grav + sum_c W_c = E(0)`` up to the
solver error. Per contact, ``dissipated = W_c - U_c`` with the stored elastic energy ``U_c``
of :func:`fode.scenes.contacts.elastic_energy`.

Release tolerance: a contact releases when its overlap falls to ``-eps`` with
``eps = 1e-12 (r_i + r_j)``, so touching contacts at rest (round-off overlaps) do not flicker.

Ctrl-C and SIGTERM: while :func:`simulate` runs in the main thread a first or second signal
ends the run after the step in progress and returns the partial :class:`SceneResult` with
status 2 (interrupted; the message names the signals); a third raises ``KeyboardInterrupt`` at
once.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from fode.contact.laws import ContactLaw, Fractional, KuwabaraKono, LinearSpringDashpot, WaltonBraun
from fode.scenes.contacts import RELEASE_EPS, ActiveContacts, Geometry, elastic_energy
from fode.scenes.model import TOUCH_TOL, Scene
from fode.scenes.neighbours import particle_pairs, plate_pairs
from fode.scenes.recording import Recorder, TrajectoryWriter, streaming
from fode.scenes.results import (
    STATUS_END,
    STATUS_FAILED,
    STATUS_INTERRUPTED,
    STATUS_SEPARATED,
    STATUS_STOPPED,
    ContactInterval,
    SceneEvent,
    SceneResult,
)
from fode.scenes.work_estimate import WORK_LIMIT, WorkEstimate, check_work, estimate_work
from fode.solvers.tolerances import validate_tolerances

__all__ = [
    "simulate",
    "SceneEngine",
    "SceneResult",
    "ContactInterval",
    "SceneEvent",
    "default_step",
    "binary_contact_time",
    "elastic_energy",
    "RELEASE_EPS",
]


# --------------------------------------------------------------------------- step size
def binary_contact_time(law: ContactLaw, mass: float, speed: float) -> float:
    """Estimate of one binary contact's duration (sets the default step size).

    Linear: ``pi / omega`` (overdamped: ``pi`` over the fast decay rate); Walton-Braun:
    ``pi/2 (sqrt(m/k) + sqrt(m/k_u))``; fractional:
    ``pi T`` with ``T = (K/m)^(-1/(2-a))`` (the exact time is 3.14..3.9 T for a < 0.4);
    Kuwabara-Kono: ``3.2 Z / v`` with the Hertz length ``Z = (m v^2 / k)^(2/5)``."""
    if isinstance(law, Fractional):
        a = law.alpha(impact_velocity=speed, cluster_size=1) if callable(law.alpha) else law.alpha
        law = Fractional(law.k, law.c, a)
        K = law.c**a * law.k ** (1.0 - a)
        return math.pi * (K / mass) ** (-1.0 / (2.0 - a))
    if isinstance(law, LinearSpringDashpot):
        gamma = law.c / (2 * mass)
        w2 = law.k / mass - gamma * gamma  # (inf, not OverflowError, for a huge c)
        if w2 > 0:
            return math.pi / math.sqrt(w2)
        # overdamped: pi / (the fast decay rate gamma + sqrt(gamma^2 - w0^2)), so that the default
        # step resolves the fastest rate as fode.contact.rebound's does (pi sqrt(m/k) left the
        # step at the damping bound m / c, one step per fast decay time: a 25% energy residual)
        return math.pi / (gamma + math.sqrt(max(gamma * gamma - law.k / mass, 0.0)))
    if isinstance(law, WaltonBraun):
        return 0.5 * math.pi * (math.sqrt(mass / law.k) + math.sqrt(mass / law.k_unload))
    if isinstance(law, KuwabaraKono):
        v = max(speed, 1e-6)
        return 3.2 * (mass * v * v / law.k) ** 0.4 / v
    raise ValueError(f"no contact-time estimate for law {law!r}; pass h explicitly")


def _time_scales(law: ContactLaw, mass: float, speed: float) -> list[tuple[float, str, str]]:
    """The time scales an explicit step must resolve, each with what sets it: the elastic one
    ``1 / omega`` (linear ``sqrt(m/k)``; Walton-Braun unloading ``sqrt(m/k_unload)``;
    Kuwabara-Kono ``Z / v`` with the Hertz length ``Z``; fractional ``(K/m)^(-1/(2-a))``)
    and the damping one ``m / c`` (Kuwabara-Kono ``m / (c sqrt(Z))``)."""
    if isinstance(law, LinearSpringDashpot):
        out = [(math.sqrt(mass / law.k), "2 sqrt(m / k)", f"spring (k = {law.k:g}")]
        if law.c > 0:
            out.append((mass / law.c, "2 m / c", f"damping (c = {law.c:g}"))
        return out
    if isinstance(law, KuwabaraKono):
        v = max(speed, 1e-6)
        z = (mass * v * v / law.k) ** 0.4
        out = [(z / v, "2 Z / v", f"Hertz spring (k = {law.k:g}, Hertz length Z = {z:.3g} m")]
        if law.c > 0:
            out.append((mass / (law.c * math.sqrt(z)), "2 m / (c sqrt(Z))", f"damping (c = {law.c:g}"))
        return out
    if isinstance(law, WaltonBraun):
        return [
            (
                math.sqrt(mass / law.k_unload),
                "2 sqrt(m / k_unload)",
                f"unloading (k_unload = {law.k_unload:g}",
            )
        ]
    if isinstance(law, Fractional):
        # an order rule is not called here (it may be the caller's instrument): its scale is
        # the shortest over the orders 0, 0.1, ..., 1
        orders = np.linspace(0.0, 1.0, 11) if callable(law.alpha) else [law.alpha]
        scales = []
        for a in orders:
            K = law.c**a * law.k ** (1.0 - a)
            scales.append(
                (
                    (K / mass) ** (-1.0 / (2.0 - a)),
                    "2 (K/m)^(-1/(2-a))",
                    f"fractional law (K = {K:.3g}, a = {a:g}",
                )
            )
        return [min(scales)]
    return []


def fastest_time(law: ContactLaw, mass: float, speed: float) -> float:
    """The shortest time scale of a contact besides its duration, which an explicit step must
    resolve (:func:`_time_scales`): ``m / c`` of a dashpot, half the step beyond which Heun's
    step of the damping is unstable (``h c / m <= 2``), or the elastic ``1 / omega`` (``h omega
    <= 2``), whichever is shorter; ``inf`` for a law without either."""
    return min((t for t, _, _ in _time_scales(law, mass, speed)), default=math.inf)


def check_step_stability(scene: Scene, h: float) -> None:
    """A fixed step ``h`` within twice the :func:`fastest_time` of every law of the scene (for
    the lightest pair): the explicit stability limits ``2 m / c`` of a dashpot and ``2 / omega``
    of a spring (of a Walton-Braun unloading, a Hertz contact, the fractional law's time
    scale); else a ValueError naming the step and the limit. Beyond it a contact's damping
    term oscillates with growing amplitude and the contact chatters (onset, release, onset,
    ...), or its spring gains energy every step (a k = 1e12 bead at h = 1e-5 s ended with
    1.5e8 times its kinetic energy)."""
    m = float(np.min(scene.masses))
    speed = max(2.0 * float(np.max(np.linalg.norm(scene.velocities, axis=1))), 1e-3)
    pairs = [("laws.particle", scene.particle_law, m / 2.0)] if scene.n_particles > 1 else []
    if scene.plates:
        pairs.append(("laws.plate", scene.plate_law, m))
    for where, law, mass in pairs:
        scales = _time_scales(law, mass, speed)
        if not scales:
            continue
        fastest, formula, what = min(scales)
        limit = 2.0 * fastest
        if h > limit:
            raise ValueError(
                f"h = {h:.3g} s is beyond the explicit stability limit {formula} = {limit:.3g} s of the "
                f"{what}, pair mass {mass:.3g} kg) of {where}: the run would gain energy or its contacts chatter; "
                f"give h <= {limit:.3g} s, or leave h out (the default step stays within the limit)"
            )


def default_step(scene: Scene, steps_per_contact: int = 50) -> float:
    """``h = t_c / steps_per_contact`` for the shortest binary contact of the scene, at most
    the shortest :func:`fastest_time` (a strongly overdamped dashpot, or a very stiff
    Walton-Braun unloading, needs the shorter step)."""
    m = scene.masses
    v = scene.velocities
    g = float(np.linalg.norm(scene.gravity))
    speed = 2.0 * float(np.max(np.linalg.norm(v, axis=1))) + math.sqrt(2 * g * 0.1)
    speed = max(speed, 1e-3)
    times, damping = [], [math.inf]
    if scene.n_particles > 1:
        m_red = float(np.min(m)) / 2.0
        times.append(binary_contact_time(scene.particle_law, m_red, speed))
        damping.append(fastest_time(scene.particle_law, m_red, speed))
    if scene.plates:
        times.append(binary_contact_time(scene.plate_law, float(np.min(m)), speed))
        damping.append(fastest_time(scene.plate_law, float(np.min(m)), speed))
    if not times:
        return math.inf
    return min(min(times) / steps_per_contact, min(damping))


# --------------------------------------------------------------------------- Ctrl-C
class _InterruptFlag:
    """SIGINT (Ctrl-C) and SIGTERM set ``requested``: the run stops after the step in progress
    and returns what it computed, on a second signal too (a second Ctrl-C while a slow step
    finishes keeps the result as well); a third raises KeyboardInterrupt at once. Installed only
    in the main thread (signals go there); ``received`` names the signals."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.requested = False
        self.received: list[str] = []
        self._previous: dict[int, Any] = {}

    def _handler(self, signum, frame) -> None:
        self.received.append(signal.Signals(signum).name)
        self.requested = True
        if len(self.received) >= 3:
            self._restore()
            raise KeyboardInterrupt(f"{self.names()}: the run stops at once, without a result")

    def names(self) -> str:
        """The signals received, e.g. ``"Ctrl-C (SIGINT)"``, ``"SIGTERM twice"``."""
        spelled = ["Ctrl-C (SIGINT)" if n == "SIGINT" else n for n in self.received]
        if len(set(spelled)) == 1 and len(spelled) > 1:
            return f"{spelled[0]} {'twice' if len(spelled) == 2 else f'{len(spelled)} times'}"
        return ", then ".join(spelled)

    def _restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}

    def __enter__(self) -> _InterruptFlag:
        if threading.current_thread() is threading.main_thread():
            try:
                for s in self.SIGNALS:
                    self._previous[s] = signal.signal(s, self._handler)
            except (ValueError, OSError):  # not the main interpreter / no signal support
                self._restore()
        return self

    def __exit__(self, *exc) -> None:
        self._restore()


# --------------------------------------------------------------------------- progress
class _Progress:
    """tqdm bar over simulated time, labelled in s, ms or us (``t = 0.91 s / 1.00 s``)."""

    def __init__(self, t_end: float, desc: str) -> None:
        from tqdm import tqdm

        self.scale, unit = next(
            (s, u) for s, u in ((1.0, "s"), (1e-3, "ms"), (1e-6, "us")) if t_end >= s or s == 1e-6
        )
        total = t_end / self.scale
        fmt = "{n:.3g}" if total < 100 else "{n:.4g}"
        self.bar = tqdm(
            total=total,
            desc=desc,
            leave=False,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| t = " + fmt + f" {unit}"
            " / {total:.3g} " + unit + " [{elapsed}<{remaining}]",
        )
        self.bar.seconds_per_count = self.scale  # lets a caller read the bar in seconds

    def update_to(self, t: float) -> None:
        delta = min(t / self.scale, self.bar.total) - self.bar.n
        if delta > 0:
            self.bar.update(delta)  # redraws at most every tqdm mininterval

    def close(self) -> None:
        self.bar.close()


# --------------------------------------------------------------------------- what both engines share
class _EngineBase:
    """What the two engines, :class:`SceneEngine` and the local-event engine
    (:class:`fode.scenes.local_events.LocalEventEngine`), share: the run's settings, bodies and
    records (:meth:`init_run`), the step loop with its progress bar and signals (:meth:`run`)
    and the end of a step: keep the state when ``record_every`` asks, stop when the particles
    separate for good or ``stop_when`` says so (:meth:`end_step`). An engine gives ``now`` (the
    time reached) and ``advance(t_end)`` (one step; ``(status, message)`` when the run must
    stop, else None)."""

    now: float

    def advance(self, t_end: float) -> tuple[int, str] | None:  # pragma: no cover - each engine's own
        raise NotImplementedError

    def init_run(
        self,
        scene: Scene,
        h: float,
        record_every: int,
        stop_when_separated: bool,
        max_steps: int,
        stop_when: Any,
        trajectory: TrajectoryWriter | None,
    ) -> None:
        """The settings of the run (:func:`simulate`'s), the bodies' geometry and gravity, the
        contact and event records and the recorder of the kept states."""
        self.scene, self.h = scene, float(h)
        self.record_every, self.max_steps = int(record_every), int(max_steps)
        self.stop_when_separated = bool(stop_when_separated)
        self.stop_when = stop_when
        self.geo = geo = Geometry(scene)
        self.n, self.d = geo.n, geo.d
        self.grav = np.asarray(scene.gravity, dtype=float)
        self.g_norm = float(np.linalg.norm(self.grav))
        self.n_plates = len(scene.plates)
        self.records: list[ContactInterval] = []
        self.events: list[SceneEvent] = []
        self.recorder = Recorder(geo.m, self.grav, trajectory)
        #: a pair within this distance counts as touching (2 TOUCH_TOL r_max)
        self.touch = 2.0 * TOUCH_TOL * float(np.max(geo.r))

    def run(
        self, t_end: float, progress: bool = False, interrupt: _InterruptFlag | None = None
    ) -> tuple[int, str]:
        """Step until ``t_end`` (or a stop); returns ``(status, message)``. ``interrupt``: the
        caller's signal flag (default: one held for the run only)."""
        status, message = STATUS_END, f"reached t_end = {t_end}"
        bar = _Progress(t_end, self.scene.name or "scene") if progress else None
        scope: contextlib.AbstractContextManager[Any] = contextlib.nullcontext()
        if interrupt is None:  # (else the caller holds the signal handlers)
            interrupt = scope = _InterruptFlag()
        try:
            with scope:
                while self.now < t_end * (1 - 1e-14):
                    stop = self.advance(t_end)
                    if bar is not None:
                        bar.update_to(self.now)
                    if stop is not None:
                        status, message = stop
                        break
                    if interrupt.requested:
                        status, message = (
                            STATUS_INTERRUPTED,
                            (
                                f"interrupted by {interrupt.names()} at t = {self.now:.6g} of "
                                f"{t_end:g}; the result holds everything computed up to there"
                            ),
                        )
                        break
        finally:
            if bar is not None:
                bar.close()
        return status, message

    def end_step(
        self,
        t: float,
        t_end: float,
        x: np.ndarray,
        v: np.ndarray,
        n_contacts: int,
        step_no: int,
        record: Any,
    ) -> tuple[int, str] | None:
        """After step ``step_no`` (reaching ``t``, positions ``x``, velocities ``v``,
        ``n_contacts`` active): ``record()`` keeps the state if it is the last, the particles
        separate for good, ``record_every`` asks for it, or ``stop_when`` stops the run (the
        state it stopped at); returns the stop, else None. Only what ``record_every`` asks for
        (and the last state) is kept: an event's time and its contact go to the contact table
        (``records``, ``events``), so the memory of a decimated run does not grow with its
        events."""
        last = t >= t_end * (1 - 1e-14)
        separated = (
            self.stop_when_separated
            and n_contacts == 0
            and self.g_norm == 0.0
            and _separating(x, v, self.geo.nrm)
        )
        if last or separated or step_no % self.record_every == 0:
            record()
        if separated:
            return STATUS_SEPARATED, f"all particles separate for good at t = {t:.6g}"
        if self.stop_when is not None:
            why = self.stop_when(float(t), x, v, n_contacts)
            if why:
                if self.recorder.last_t != t:
                    record()
                return STATUS_STOPPED, str(why)
        return None


# --------------------------------------------------------------------------- the engine
class SceneEngine(_EngineBase):
    """One run of a scene: the stepper, the active contacts, the records (see the module doc).

    Build it with the options of :func:`simulate`, call :meth:`run`. The state vector of the
    stepper is ``[x (n*d), v (n*d), contact components...]``; a contact's components (memory
    ``w`` when its law has one, absorbed work ``W``) are appended at its onset and removed at
    its release.
    """

    def __init__(
        self,
        scene: Scene,
        h: float,
        *,
        method: str = "pece",
        history: str = "auto",
        soe_tol: float = 1e-10,
        record_every: int = 1,
        stop_when_separated: bool = False,
        max_steps: int = 10_000_000,
        stop_when=None,
        rtol: float | None = None,
        atol: float | None = None,
        trajectory: TrajectoryWriter | None = None,
    ) -> None:
        from fode.solvers.stepper import CaputoStepper

        #: error control (None: fixed step h); h is then the free-flight step's reference
        self.rtol = rtol
        self.atol = atol
        self.init_run(scene, h, record_every, stop_when_separated, max_steps, stop_when, trajectory)
        geo = self.geo
        self.nd = self.n * self.d
        self.release_force = scene.release == "force"
        self.C = ActiveContacts(geo)

        x0, v0 = scene.positions, scene.velocities
        y0 = np.concatenate([x0.ravel(), v0.ravel()])
        if history == "auto" and not any(
            _may_have_memory(law) for law in (scene.particle_law, scene.plate_law) if law is not None
        ):
            history = "direct"  # only order-1 components: no memory to compress
        self.st = CaputoStepper(
            self.rhs, 0.0, y0, np.ones(2 * self.nd), method=method, history=history, soe_tol=soe_tol
        )
        self.open_contacts(self.touching_at_start(x0, v0), "start")

        # step-loop state: speed/acceleration bounds and the candidate lists
        self.step_no = 0
        self.contact_steps = 0
        self.nrejected = 0  # rejected trial steps of error-controlled steps
        self.acc_est = self.g_norm
        self.budget = -1.0  # distance the near-pair lists stay valid for (Verlet-list style)
        self.near_pp = (np.zeros(0, int), np.zeros(0, int))
        self.near_pw = (np.zeros(0, int), np.zeros(0, int))
        self.changed = True
        self.ca = self.cb = self.wa = self.wp = np.zeros(0, int)
        #: force-free overlapping pairs (``release="force"``): key -> (i, j, plate)
        self.free_overlaps: dict[tuple, tuple[int, int, bool]] = {}
        self._free_arrays()
        y, x, v, z = self.state()
        self.x, self.v = x, v  # positions and velocities after the last step
        self.v_prev = v.copy()
        self.recorder.record(self.st.t, x, v, y, z, self.C)

    # ------------------------------------------------------------ equations of motion
    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """Right-hand side: velocities, accelerations, memory rates, contact power."""
        n, d, nd, C = self.n, self.d, self.nd, self.C
        x = y[:nd].reshape(n, d)
        v = y[nd : 2 * nd].reshape(n, d)
        dy = np.empty_like(y)
        dy[:nd] = y[nd : 2 * nd]
        acc = np.broadcast_to(self.grav, (n, d)).copy()
        if C.n:
            z, zd, nv = C.geometry(x, v)
            P = C.forces(y, z, zd)
            Fv = P[:, None] * nv
            for k in range(d):
                fk = np.zeros(n)
                if C.pp.size:  # -P e on i, +P e on j (e points from i to j)
                    fk -= np.bincount(C.pp_i, weights=Fv[C.pp, k], minlength=n)
                    fk += np.bincount(C.pp_j, weights=Fv[C.pp, k], minlength=n)
                if C.pw.size:  # a plate pushes along its normal
                    fk += np.bincount(C.pw_i, weights=Fv[C.pw, k], minlength=n)
                acc[:, k] += fk / self.geo.m
            if C.mem_slots.size:
                dy[C.mem_slots] = zd[C.mem_of]
            dy[C.W] = P * zd
        dy[nd : 2 * nd] = acc.ravel()
        return dy

    def state(self):
        """``(y, x, v, z)`` now: the stepper state, positions, velocities, contact overlaps."""
        y = self.st.y
        x = y[: self.nd].reshape(self.n, self.d)
        v = y[self.nd : 2 * self.nd].reshape(self.n, self.d)
        z = self.C.geometry(x, v)[0] if self.C.n else np.zeros(0)
        return y, x, v, z

    # ------------------------------------------------------------ onset
    def touching_at_start(self, x0: np.ndarray, v0: np.ndarray) -> list[tuple]:
        """Pairs touching at t = 0 that are not separating: their contacts start at t = 0."""
        r, nrm = self.geo.r, self.geo.nrm
        start: list[tuple[int, int, bool, float]] = []
        for a, b, gap in zip(*particle_pairs(x0, r, margin=self.touch), strict=False):
            if gap <= TOUCH_TOL * (r[a] + r[b]):
                dx = x0[b] - x0[a]
                vrel = 0.0 - float(np.dot(v0[b] - v0[a], dx / np.linalg.norm(dx)))
                if vrel >= 0.0:
                    start.append((int(a), int(b), False, vrel))
        if self.n_plates:
            for a, p, gap in zip(*plate_pairs(x0, r, self.geo.pts, nrm, margin=self.touch), strict=False):
                if gap <= TOUCH_TOL * r[a]:
                    vrel = 0.0 - float(np.dot(v0[a], nrm[p]))
                    if vrel >= 0.0:
                        start.append((int(a), int(p), True, vrel))
        return start

    def cluster_labels(self, pairs_i: list, pairs_j: list) -> np.ndarray:
        """Connected-component label of every particle for the given particle pairs."""
        if not pairs_i:
            return np.arange(self.n)
        graph = coo_matrix((np.ones(len(pairs_i)), (pairs_i, pairs_j)), shape=(self.n, self.n))
        return connected_components(graph, directed=False)[1]

    def cluster_sizes(self, new: list[tuple]) -> np.ndarray:
        """Number of particles in the touching cluster (active contacts plus ``new``) of every
        particle (the ``cluster_size`` an order rule sees at the onset)."""
        C = self.C
        ii = list(C.pp_i) + [p[0] for p in new if not p[2]]
        jj = list(C.pp_j) + [p[1] for p in new if not p[2]]
        if not ii:
            return np.ones(self.n, dtype=int)
        labels = self.cluster_labels(ii, jj)
        return np.bincount(labels)[labels]

    def open_contacts(self, new: list[tuple], kind: str) -> None:
        """Open contacts ``(i, j, plate, impact_velocity[, z0])`` at the current time: their
        law is fixed at the onset (order rule), their memory and work components start at 0."""
        if not new:
            return
        st, C, scene = self.st, self.C, self.scene
        sizes = self.cluster_sizes(new)
        y0s, orders, owners = [], [], []
        for entry in new:
            a, b, p, vimp = entry[:4]
            z0 = float(entry[4]) if len(entry) > 4 else 0.0
            base = scene.plate_law if p else scene.particle_law
            law = base.at_onset(float(vimp), int(sizes[a]))
            order = float(law.alpha) if isinstance(law, Fractional) else None
            self.records.append(
                ContactInterval(
                    a,
                    b,
                    p,
                    float(st.t),
                    None,
                    float(vimp),
                    int(sizes[a]),
                    law.name or type(law).__name__,
                    order,
                    start_overlap=z0,
                )
            )
            self.events.append(SceneEvent(float(st.t), kind, len(self.records) - 1))
            item = {
                "i": a,
                "j": b,
                "plate": p,
                "law": law,
                "w": -1,
                "W": -1,
                "rec": len(self.records) - 1,
                "z0": z0,
            }
            C.items.append(item)
            if law.memory_order is not None:
                y0s.append(0.0)
                orders.append(law.memory_order)
                owners.append((item, "w"))
            y0s.append(0.0)
            orders.append(1.0)
            owners.append((item, "W"))
        n_old = C.n
        idx = st.add_components(np.array(y0s), np.array(orders))
        for (item, key), k in zip(owners, np.atleast_1d(idx), strict=False):
            item[key] = int(k)
        if scene.order_scope == "cluster":
            self.switch_cluster_orders(C.items[:n_old], C.items[n_old:])
        C.rebuild(np.concatenate([C.zmax, np.zeros(len(new))]))

    # ------------------------------------------------------------ order switching
    def switch_cluster_orders(self, old_items: list[dict], new_items: list[dict]) -> None:
        """The newest onset's fractional order replaces the order of every active contact of
        its touching cluster (memory kept, reinterpreted at the new order from each onset)."""
        both = old_items + new_items
        labels = self.cluster_labels(
            [c["i"] for c in both if not c["plate"]], [c["j"] for c in both if not c["plate"]]
        )
        for item in new_items:
            law = item["law"]
            if not (isinstance(law, Fractional) and law.memory_order is not None):
                continue
            cluster = labels[item["i"]]
            for c in old_items:
                old = c["law"]
                if (
                    labels[c["i"]] != cluster
                    or not isinstance(old, Fractional)
                    or old.memory_order is None
                    or old == law
                    or c["w"] < 0
                ):
                    continue
                self.st.set_orders([c["w"]], [law.memory_order])
                c["law"] = law
                self.records[c["rec"]].order_changes.append((float(self.st.t), float(law.alpha)))
                self.events.append(SceneEvent(float(self.st.t), "order-change", c["rec"]))

    # ------------------------------------------------------------ release
    def close_record(self, k: int, z: np.ndarray, y: np.ndarray, t_off: float | None) -> None:
        """Write contact ``k``'s release time, absorbed work and stored energy to its record."""
        C = self.C
        c = C.items[k]
        rec = self.records[c["rec"]]
        zl = C.law_overlap(z)
        rec.t_off = t_off
        rec.work = float(y[c["W"]])
        rec.elastic = float(elastic_energy(c["law"], zl[k : k + 1], C.zmax[k : k + 1])[0])
        rec.max_overlap = max(rec.max_overlap, float(C.z0[k] + C.zmax[k]), float(z[k]))

    def close_contacts(self, ks, z: np.ndarray, kind: str) -> None:
        """End contacts ``ks`` now: book their work as released, drop their components."""
        ks = sorted(set(int(k) for k in ks))
        if not ks:
            return
        st, C = self.st, self.C
        y = st.y
        drop = []
        for k in ks:
            self.close_record(k, z, y, float(st.t))
            c = C.items[k]
            if self.release_force and z[k] > C.eps[k]:  # force-free, still overlapping
                self.free_overlaps[_pair_key(c["i"], c["j"], c["plate"])] = (c["i"], c["j"], c["plate"])
            self.recorder.released_work += self.records[c["rec"]].work
            self.events.append(SceneEvent(float(st.t), kind, c["rec"]))
            drop += [c["W"]] + ([c["w"]] if c["w"] >= 0 else [])
        drop_arr = np.array(sorted(drop), dtype=int)
        st.remove_components(drop_arr)
        gone = set(ks)
        keep = [k for k in range(C.n) if k not in gone]
        for k in keep:
            c = C.items[k]
            for key in ("w", "W"):
                if c[key] >= 0:
                    c[key] -= int(np.searchsorted(drop_arr, c[key]))
        C.items = [C.items[k] for k in keep]
        C.rebuild(C.zmax[keep])
        self._free_arrays()

    # ------------------------------------------------------------ force-free overlapping pairs
    def _free_arrays(self) -> None:
        vals = list(self.free_overlaps.values())
        self.fo_i = np.array([a for a, _, _ in vals], dtype=int)
        self.fo_j = np.array([b for _, b, _ in vals], dtype=int)
        self.fo_plate = np.array([p for _, _, p in vals], dtype=bool)
        self.fo_keys = list(self.free_overlaps)

    def free_overlap(self, x: np.ndarray) -> np.ndarray:
        """Overlap of the force-free overlapping pairs."""
        out = np.empty(self.fo_i.size)
        pp, pw = ~self.fo_plate, self.fo_plate
        if pp.any():
            out[pp] = -self.geo.pair_gap(x, self.fo_i[pp], self.fo_j[pp])
        if pw.any():
            out[pw] = -self.geo.plate_gap(x, self.fo_i[pw], self.fo_j[pw])
        return out

    def update_free_overlaps(
        self, fired_approach: set, fired_clear: set, x: np.ndarray, v: np.ndarray
    ) -> list[tuple]:
        """Force-free overlapping pairs whose events fired: an overlap that reached 0 makes
        an ordinary free pair again; a pair approaching again (``zdot > 0``) while
        overlapping starts a new contact from its present overlap (returned as onsets
        ``(i, j, plate, zdot, z0)``). Pairs approaching at the moment of their release
        restart at once."""
        if not self.free_overlaps:
            return []
        zr = self.free_overlap(x)
        rate = self.geo.pair_rate(x, v, self.fo_i, self.fo_j, self.fo_plate)
        keys = self.fo_keys
        approach = {k for k in range(len(keys)) if keys[k] in fired_approach} | set(
            np.flatnonzero((rate > 0.0) & (zr > 0.0)).tolist()
        )
        new, drop = [], {k for k in range(len(keys)) if keys[k] in fired_clear}
        for k in sorted(approach - drop):
            if zr[k] > 0.0:
                new.append(
                    (
                        int(self.fo_i[k]),
                        int(self.fo_j[k]),
                        bool(self.fo_plate[k]),
                        float(max(rate[k], 0.0)),
                        float(zr[k]),
                    )
                )
            drop.add(k)
        drop |= set(np.flatnonzero(zr <= 0.0).tolist())
        if drop:
            for k in drop:
                self.free_overlaps.pop(self.fo_keys[k], None)
            self._free_arrays()
            self.changed = True
        return new

    # ------------------------------------------------------------ candidates
    def refresh_candidates(self, x: np.ndarray, v: np.ndarray, vmax: float) -> str | None:
        """Update the free pairs that may touch within the next steps; returns an error
        message when a free pair already overlaps (a missed onset), else None."""
        geo, C, h, n, n_plates = self.geo, self.C, self.h, self.n, self.n_plates
        r = geo.r
        if self.budget <= 0.0:
            # pairs that can close within the next ~8 steps (relative speed <= 2 vmax)
            span = 8.0 * h
            margin = 2.0 * (2.0 * vmax * span + self.acc_est * span * span) + self.touch
            ci, cj, _ = particle_pairs(x, r, margin)
            self.near_pp = (ci, cj)
            if n_plates:
                qi, qp, _ = plate_pairs(x, r, geo.pts, geo.nrm, margin)
                self.near_pw = (qi, qp)
            self.budget = margin - self.touch
            self.changed = True
        if not self.changed:
            return None
        near_pp, near_pw = self.near_pp, self.near_pw
        fo_pp = [k[1] * n + k[2] for k in self.fo_keys if not k[0]]
        fo_pw = [k[1] * max(n_plates, 1) + k[2] for k in self.fo_keys if k[0]]
        keys = near_pp[0] * n + near_pp[1]
        free = ~np.isin(keys, C.keys_pp) & ~np.isin(keys, fo_pp)
        self.ca, self.cb = near_pp[0][free], near_pp[1][free]
        if n_plates:
            keys = near_pw[0] * max(n_plates, 1) + near_pw[1]
            free = ~np.isin(keys, C.keys_pw) & ~np.isin(keys, fo_pw)
            self.wa, self.wp = near_pw[0][free], near_pw[1][free]
        else:
            self.wa = self.wp = np.zeros(0, int)
        self.changed = False
        ca, cb = self.ca, self.cb
        if ca.size:  # a free pair that already overlaps means an onset was missed
            bad = geo.pair_gap(x, ca, cb) < -1e-6 * (r[ca] + r[cb])
            if bad.any():
                k = int(np.argmax(bad))
                return f"missed the onset of contact {ca[k]}-{cb[k]} before t = {self.st.t}; reduce h"
        return None

    # ------------------------------------------------------------ events
    def event_function(self):
        """``(g, n_on, n_rel, n_ev)``: the event components of the next step, all downward
        crossings: onset gaps of the candidates; one release value per active contact
        (overlap + eps; with ``release="force"`` the smaller of force + eps and overlap + eps);
        ``zdot`` of Walton-Braun contacts (peak); for each force-free overlapping pair
        ``-zdot`` (it approaches again) and then its overlap (it has come apart)."""
        ca, cb, wa, wp = self.ca, self.cb, self.wa, self.wp
        geo, C, n, d, nd = self.geo, self.C, self.n, self.d, self.nd
        n_on = ca.size + wa.size
        n_rel = C.n
        n_wb = C.wb.size
        n_fo = self.fo_i.size
        release_force = self.release_force
        base = n_on + n_rel + n_wb

        def g(t, yy):
            xx = yy[:nd].reshape(n, d)
            out = np.empty(base + 2 * n_fo)
            if ca.size:
                out[: ca.size] = geo.pair_gap(xx, ca, cb)
            if wa.size:
                out[ca.size : n_on] = geo.plate_gap(xx, wa, wp)
            if n_rel:
                vv = yy[nd : 2 * nd].reshape(n, d)
                zz, zd, _ = C.geometry(xx, vv)
                if release_force:
                    rel = C.forces(yy, zz, zd) + C.eps
                    if n_wb:  # clipped law: release where the unloading line reaches zero
                        rel[C.wb] = C.plastic_release(zz) + C.eps[C.wb]
                    rel = np.minimum(rel, zz + C.eps)
                else:
                    rel = zz + C.eps
                out[n_on : n_on + n_rel] = rel
                if n_wb:
                    out[n_on + n_rel : base] = zd[C.wb]
            if n_fo:
                vv = yy[nd : 2 * nd].reshape(n, d)
                out[base : base + n_fo] = -geo.pair_rate(xx, vv, self.fo_i, self.fo_j, self.fo_plate)
                out[base + n_fo :] = self.free_overlap(xx)
            return out

        return g, n_on, n_rel, base + 2 * n_fo

    # ------------------------------------------------------------ one step
    def step(self, t_end: float) -> tuple[int, str] | None:
        """Take one step towards ``t_end`` and handle its events; returns ``(status,
        message)`` when the run must stop, else None."""
        st, C = self.st, self.C
        if self.step_no >= self.max_steps:
            return STATUS_FAILED, f"max_steps = {self.max_steps} reached at t = {st.t}"
        step = min(self.h, t_end - st.t)
        x, v = self.x, self.v
        vmax = float(np.sqrt(np.max(np.einsum("ik,ik->i", v, v))))
        error = self.refresh_candidates(x, v, vmax)
        if error:
            return STATUS_FAILED, error
        g, n_on, n_rel, n_ev = self.event_function()
        n_fo, fo_keys = self.fo_i.size, list(self.fo_keys)
        if self.rtol is not None:
            rep = self._controlled_step(t_end, g if n_ev else None, vmax)
        else:
            rep = st.step(step, events=g, direction=-1.0) if n_ev else st.step(step)
        self.step_no += 1
        self.contact_steps += C.n
        self.nrejected += rep.nrejected
        if rep.status < 0 or st.status < 0:
            return STATUS_FAILED, f"stepper failed at t = {st.t}: {st.message}"
        y, x, v, z = self.state()
        taken = float(rep.h)
        if taken > 0:
            dv = v - self.v_prev
            self.acc_est = max(float(np.sqrt(np.max(np.einsum("ik,ik->i", dv, dv)))) / taken, self.g_norm)
        self.v_prev = v.copy()
        self.budget -= 2.0 * (vmax * taken + self.acc_est * taken * taken)
        if C.n:
            np.maximum(C.zmax, C.law_overlap(z), out=C.zmax)
        fired = np.atleast_1d(np.asarray(rep.fired, dtype=int)) if n_ev else np.zeros(0, int)
        releases = [int(k - n_on) for k in fired if n_on <= k < n_on + n_rel]
        if releases:
            self.close_contacts(releases, z, "release")
            self.changed = True
            y, x, v, z = self.state()
        if C.n:  # an overlap below -eps that no event caught: release it now
            late = np.flatnonzero(z < -100.0 * C.eps)
            if late.size:
                self.changed = True
                self.close_contacts(late, z, "late-release")
                y, x, v, z = self.state()
        new = self.onsets(fired, x, v)
        if new:
            self.open_contacts(new, "onset")
            self.changed = True
            y, x, v, z = self.state()
        if self.free_overlaps:
            base = n_ev - 2 * n_fo
            again = self.update_free_overlaps(
                {fo_keys[k - base] for k in fired if base <= k < base + n_fo},
                {fo_keys[k - base - n_fo] for k in fired if k >= base + n_fo},
                x,
                v,
            )
            if again:
                self.open_contacts(again, "re-onset")
                y, x, v, z = self.state()
        self.x, self.v = x, v
        t = st.t
        return self.end_step(
            t, t_end, x, v, C.n, self.step_no, lambda: self.recorder.record(t, x, v, y, z, C)
        )

    def advance(self, t_end: float) -> tuple[int, str] | None:
        """One step of the shared loop (:meth:`_EngineBase.run`): :meth:`step`."""
        return self.step(t_end)

    @property
    def now(self) -> float:  # type: ignore[override]
        """The time reached (the stepper's)."""
        return self.st.t

    def _controlled_step(self, t_end: float, events, vmax: float):
        """One step with error control (``rtol``): in free flight (no active contact, no
        force-free overlap) the motion is gravity only, which the stepper's Heun scheme
        integrates exactly, so the step is as long as the candidate lists stay valid (the
        closing distance ``2 (v_max s + a s^2)`` within the remaining budget, at most 8 h);
        with contacts :meth:`CaputoStepper.adaptive_step` chooses it, capped the same way."""
        st = self.st
        b = max(self.budget, 0.0) / 2.0
        a = max(self.acc_est, 1e-300)
        s_max = (2.0 * b / (vmax + math.sqrt(vmax * vmax + 4.0 * a * b))) if b > 0 else self.h
        s_max = max(min(s_max, 8.0 * self.h), 1e-3 * self.h)
        if self.C.n == 0 and not self.free_overlaps:
            step = min(s_max, t_end - st.t)
            return st.step(step, events=events, direction=-1.0) if events is not None else st.step(step)
        atol = self.atol if self.atol is not None else self.rtol * self._atol_scale()
        return st.adaptive_step(
            t_end, rtol=self.rtol, atol=atol, events=events, direction=-1.0, max_step=s_max
        )

    def _atol_scale(self) -> np.ndarray:
        """Per-component scales for the default ``atol``: the smallest radius for positions
        and contact components, the largest speed seen (at least sqrt(g r)) for velocities."""
        r = float(np.min(self.geo.r))
        vs = max(float(np.max(np.abs(self.v))), math.sqrt(max(self.g_norm, 1e-300) * r), 1e-12)
        out = np.full(self.st.y.size, r)
        out[self.nd : 2 * self.nd] = vs
        return out

    def onsets(self, fired: np.ndarray, x: np.ndarray, v: np.ndarray) -> list[tuple]:
        """The contacts opened by the onset events that fired: ``(i, j, plate, v_impact)``."""
        ca, cb, wa, wp, nrm = self.ca, self.cb, self.wa, self.wp, self.geo.nrm
        n_on = ca.size + wa.size
        new = []
        for k in fired:
            if k < ca.size:
                a, b = int(ca[k]), int(cb[k])
                e = (x[b] - x[a]) / np.linalg.norm(x[b] - x[a])
                new.append((a, b, False, 0.0 - float(np.dot(v[b] - v[a], e))))
            elif k < n_on:
                a, p = int(wa[k - ca.size]), int(wp[k - ca.size])
                new.append((a, p, True, 0.0 - float(np.dot(v[a], nrm[p]))))
        return new

    def result(self, status: int, message: str, wall_time: float) -> SceneResult:
        """Record the final state, close the active contacts' records, build the result."""
        y, x, v, z = self.state()
        if self.recorder.last_t != self.st.t:
            self.recorder.record(self.st.t, x, v, y, z, self.C)
        for k in range(self.C.n):  # contacts still active at the end
            self.close_record(k, z, y, None)
        return scene_result(
            self, status, message, wall_time, self.geo.r, self.st.nsteps, self.st.nfev, self.nrejected
        )


#: ``events="auto"`` takes local events from this many particles on (fewer: the exact global
#: re-take, whose cost is small there)
LOCAL_EVENTS_FROM = 64


def event_mode(scene: Scene, run: dict[str, Any]) -> str:
    """``"local"`` or ``"global"`` for a run's settings (``run["events"]``, see :func:`simulate`);
    a ValueError when ``"local"`` is asked for a run it cannot take."""
    from fode.scenes.local_events import local_events_unsupported

    mode = run.get("events", "auto")
    why = local_events_unsupported(scene, run["method"], run["rtol"])
    if mode == "local" and why:
        raise ValueError(why)
    if mode == "auto":
        return "local" if why is None and scene.n_particles > LOCAL_EVENTS_FROM else "global"
    return mode


def plan_run(
    scene: Scene,
    t_end: float | None = None,
    *,
    max_work: float | None = WORK_LIMIT,
    max_steps: int = 10_000_000,
    **settings: Any,
) -> tuple[dict[str, Any], WorkEstimate]:
    """The settings of a :func:`simulate` run (its arguments over ``scene.settings`` over the
    defaults, checked) and its work estimate, or the error that :func:`simulate` would raise
    before starting (``fode run`` calls it before it touches any output)."""
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a fode.scenes.Scene, got {type(scene).__name__}")
    if max_work is not None and not (
        isinstance(max_work, (int, float)) and not isinstance(max_work, bool) and max_work > 0
    ):
        raise ValueError(f"max_work must be a number > 0 (body-steps) or None (no limit), got {max_work!r}")
    run = scene.settings.resolve("simulate", t_end=t_end, **settings)
    if run["rtol"] is not None:  # the rules of every face (fode.solvers.tolerances); atol a
        # scalar here (a scene's components come and go with its contacts)
        atol = run["atol"]
        run["rtol"], atol_a = validate_tolerances(
            run["rtol"], run["rtol"] if atol is None else atol, 1, per_component=False
        )
        run["atol"] = None if atol is None else float(atol_a[0])
    if run["h"] is not None and run["rtol"] is None:
        check_step_stability(scene, run["h"])
    estimate = estimate_work(scene, run["t_end"], run["h"], run["steps_per_contact"])
    check_work(estimate, max_work, max_steps if run["rtol"] is None else None)
    event_mode(scene, run)  # (a local-events request it cannot take is refused here)
    return run, estimate


def simulate(
    scene: Scene,
    t_end: float | None = None,
    *,
    h: float | None = None,
    steps_per_contact: int | None = None,
    method: str | None = None,
    record_every: int | None = None,
    stop_when_separated: bool | None = None,
    max_steps: int = 10_000_000,
    soe_tol: float = 1e-10,
    history: str = "auto",
    progress: bool = False,
    stop_when=None,
    rtol: float | None = None,
    atol: float | None = None,
    max_work: float | None = WORK_LIMIT,
    trajectory_dir: str | os.PathLike | None = None,
    events: str | None = None,
) -> SceneResult:
    """Integrate ``scene`` from t = 0 to ``t_end`` with step ``h`` (default
    :func:`default_step`), every contact onset and release a located event.

    Settings not given here come from the scene (``scene.settings``: the ``[simulation]``
    table of its file, see :func:`fode.scenes.read_scene`), else the defaults
    (``steps_per_contact=50``, ``method="pece"``, ``record_every=1``,
    ``stop_when_separated=False``); ``t_end`` must come from one of them. An ``h`` given here
    drops the scene's ``rtol``/``atol``, an ``rtol``/``atol`` given here drops its ``h``
    (:meth:`fode.scenes.settings.SimulationSettings.resolve`): ``simulate(read_scene(f))``
    takes the steps ``fode run f`` takes.

    ``record_every``: keep every k-th step (and the first and the last): the stored states
    are ``1 + nsteps // record_every`` or one more; events are in the contact table
    (``contacts``, ``events``), not in the stored states.
    ``trajectory_dir``: stream the kept states to this folder in chunks (see
    :mod:`fode.scenes.recording`; :func:`fode.scenes.recording.read_trajectory` reads them
    back); the result then keeps ``t`` and the energies of every kept state but ``x``, ``v``
    of the last one only (shape (1, n, dim)), and ``trajectory_dir`` (also
    ``extra["trajectory_dir"]``) names the folder; ``as_dict(trajectories=True)``,
    :meth:`SceneResult.with_trajectory` and :func:`fode.scenes.plot.plot_scene` read the
    states back from it.
    ``stop_when_separated``: stop (status 1) once no contact is active, gravity is zero and
    every pair of particles (and every particle and plate) moves apart, so that no contact
    can ever happen again (free motion on straight lines). ``history``/``soe_tol`` go to the
    stepper. ``progress``: a progress bar over simulated time. ``stop_when(t, x, v, n_active)``:
    called after every step; a non-empty string it returns ends the run with status 3 and that
    message (e.g. :func:`fode.scenes.paper.settled_ratio`). ``rtol``/``atol``: error control
    instead of the fixed step (``h`` then only sets the free-flight reference, free flight
    being integrated exactly with long steps; a contact onset restarts small steps; ``atol``
    defaults to ``rtol`` times the smallest radius for positions and contact components and
    a speed scale for velocities; the rules of :mod:`fode.solvers.tolerances`, ``atol`` a
    scalar). ``method``: one of :data:`fode.solvers.stepper.STEPPER_METHODS` (``pece``,
    ``pi-trap``, ``pi-rect``). ``max_work``: the run's work is estimated before it
    starts (:mod:`fode.scenes.work_estimate`); beyond ``max_work`` body-steps, or beyond
    ``max_steps`` steps with fixed steps, it is refused (a
    :class:`~fode.scenes.work_estimate.WorkLimitError` with the estimate); ``None`` allows
    any. Ctrl-C or SIGTERM (in the main thread; a first or a second one) stops after the
    current step and returns the partial result with status 2, its message naming the
    signals; a third raises ``KeyboardInterrupt``. ``events``: ``"global"`` locates each
    onset and release by cutting the whole system's step there and re-taking it (exact, cost
    growing with the events of all pairs), ``"local"`` takes fixed steps of ``h`` and corrects
    only the pair that has the event, from its own gap over the step
    (:mod:`fode.scenes.local_events`; fixed steps, ``method="pece"``, ``release="overlap"``),
    ``"auto"`` (default) local for such scenes of more than :data:`LOCAL_EVENTS_FROM`
    particles, else global. Returns a :class:`SceneResult`.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a fode.scenes.Scene, got {type(scene).__name__}")
    from fode.scenes.resolution import unresolved_contacts

    unresolved = unresolved_contacts(scene)  # (before the work estimate: no step can fix this)
    if unresolved:
        raise ValueError("; ".join(unresolved))
    run, estimate = plan_run(
        scene,
        t_end,
        h=h,
        steps_per_contact=steps_per_contact,
        method=method,
        record_every=record_every,
        stop_when_separated=stop_when_separated,
        rtol=rtol,
        atol=atol,
        max_work=max_work,
        max_steps=max_steps,
        events=events,
    )
    writer = None
    if trajectory_dir is not None:
        from fode.scenes.summary import body_label

        names = [body_label(scene, p) for p in range(scene.n_particles)]
        writer = TrajectoryWriter(trajectory_dir, scene.n_particles, scene.dim, names=names)
    start_clock = time.perf_counter()
    mode = event_mode(scene, run)
    engine: Any
    # what both engines take; the global re-take also steps with run["method"] under rtol/atol
    common = dict(
        history=history,
        soe_tol=soe_tol,
        record_every=run["record_every"],
        stop_when_separated=run["stop_when_separated"],
        max_steps=max_steps,
        stop_when=stop_when,
        trajectory=writer,
    )
    if mode == "local":
        from fode.scenes.local_events import LocalEventEngine

        engine = LocalEventEngine(scene, estimate.h, **common)
    else:
        engine = SceneEngine(
            scene, estimate.h, method=run["method"], rtol=run["rtol"], atol=run["atol"], **common
        )
    with _InterruptFlag() as interrupt, streaming(writer):  # (a signal while the result is built is kept too)
        status, message = engine.run(run["t_end"], progress, interrupt)
        res = engine.result(status, message, time.perf_counter() - start_clock)
    if writer is not None:
        writer.finish(res.status, res.message)
        res.trajectory_dir = res.extra["trajectory_dir"] = str(writer.folder)
    if interrupt.requested and status != STATUS_INTERRUPTED:
        res.message += f"; {interrupt.names()} arrived as the run ended (the result is complete)"
    return res


#: overlaps beyond this fraction of the smaller radius are outside the contact models' range
LARGE_OVERLAP = 0.5


def scene_result(
    engine: Any,
    status: int,
    message: str,
    wall_time: float,
    radii: np.ndarray,
    nsteps: int,
    nfev: int,
    nrejected: int,
) -> SceneResult:
    """The :class:`SceneResult` of an engine (:class:`SceneEngine` or the local-event engine)
    from what both keep: ``scene``, ``recorder``, ``records``, ``events``, ``h`` and
    ``contact_steps``; the validity warnings from the bodies' radii."""
    t, xs, vs, E = engine.recorder.arrays()
    return SceneResult(
        engine.scene,
        t,
        xs,
        vs,
        E,
        engine.records,
        engine.events,
        status,
        message,
        engine.h,
        int(nsteps),
        int(nfev),
        engine.contact_steps,
        wall_time,
        warnings=_validity_warnings(engine.scene, engine.records, radii),
        nrejected=nrejected,
    )


def _validity_warnings(scene: Scene, records: list[ContactInterval], r: np.ndarray) -> list[str]:
    """Contacts whose overlap grew comparable to the radii (the laws assume z << r)."""
    from fode.scenes.summary import contact_label

    out = []
    for c in records:
        r_min = float(r[c.i]) if c.plate else float(min(r[c.i], r[c.j]))
        ratio = c.max_overlap / r_min
        if ratio > LARGE_OVERLAP:
            why = (
                " (a fractional contact under a steady load creeps, z ~ t^alpha, without bound)"
                if c.order is not None and c.order > 0
                else ""
            )
            out.append(
                f"contact {contact_label(scene, c)}: overlap reached {ratio:.3g} x the radius; the contact "
                f"laws assume overlaps much smaller than the radii{why}"
            )
    return out


def _pair_key(i: int, j: int, plate: bool) -> tuple[bool, int, int]:
    return (bool(plate), int(i), int(j))


def _may_have_memory(law: ContactLaw) -> bool:
    """True for a fractional law whose contacts may carry a memory variable (0 < alpha < 1)."""
    if not isinstance(law, Fractional):
        return False
    return callable(law.alpha) or 0.0 < law.alpha < 1.0


def _separating(x: np.ndarray, v: np.ndarray, normals: np.ndarray) -> bool:
    """True when no distance between particles (or to a plate) can decrease ever again:
    free straight-line motion makes every squared distance a convex quadratic in t, so a
    non-negative derivative now means non-decreasing forever."""
    n = x.shape[0]
    if normals.size and np.any(v @ normals.T < 0.0):
        return False
    if n < 2:
        return True
    if x.shape[1] == 1:
        order = np.argsort(x[:, 0])
        return bool(np.all(np.diff(v[order, 0]) >= 0.0))
    dx = x[None, :, :] - x[:, None, :]
    dv = v[None, :, :] - v[:, None, :]
    return bool(np.all(np.sum(dx * dv, axis=2) >= 0.0))
