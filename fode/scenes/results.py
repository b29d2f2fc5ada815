"""What :func:`fode.scenes.simulate` returns: trajectories, energies, contacts and events.

:class:`SceneResult` holds the recorded trajectories ``x``, ``v`` (shape (len(t), n, dim)), the
energy ledger (kinetic, gravity, elastic, work of the contact forces ``work``, ``absorbed = work -
elastic``, total), one
:class:`ContactInterval` per contact from its onset to its release, and the located
:class:`SceneEvent` list. ``status`` follows :func:`scipy.integrate.solve_ivp` where it can:

* ``0``: reached ``t_end``;
* ``1``: stopped early because every particle separates for good (``stop_when_separated``);
* ``2``: interrupted by the user (Ctrl-C or SIGTERM, one or two): everything computed up to the
  last completed step is kept, and ``message`` says when it stopped;
* ``3``: stopped by the caller's ``stop_when`` test (e.g. a Fig. 7 energy ratio that has
  settled); ``message`` says why;
* ``-1``: failed (``message`` says why); the result holds what was computed before.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fode.scenes.model import Scene

__all__ = [
    "ContactInterval",
    "SceneEvent",
    "SceneResult",
    "STATUS_END",
    "STATUS_SEPARATED",
    "STATUS_INTERRUPTED",
    "STATUS_STOPPED",
    "STATUS_FAILED",
]

#: status codes of :class:`SceneResult`
STATUS_END, STATUS_SEPARATED, STATUS_INTERRUPTED, STATUS_STOPPED, STATUS_FAILED = 0, 1, 2, 3, -1


@dataclass(slots=True)
class ContactInterval:
    """One contact from onset ``t_on`` to release ``t_off`` (None: still active at the end).

    ``j`` is a particle index, or a plate index when ``plate`` is True. ``order`` is the
    fractional order alpha of the contact (None for the other laws); ``work`` the energy the
    contact absorbed (at release, or at the end), ``dissipated = work - elastic``.
    ``start_overlap`` is the overlap the contact started from: 0 for a contact that starts
    touching, the residual overlap for a pair that re-approaches after a force release
    (``release="force"``); the law acts on ``z - start_overlap``."""

    i: int
    j: int
    plate: bool
    t_on: float
    t_off: float | None
    impact_velocity: float
    cluster_size: int
    law: str
    order: float | None
    max_overlap: float = 0.0
    work: float = 0.0
    elastic: float = 0.0
    #: ``(t, order)`` for every change of order after the onset (``order_scope="cluster"``)
    order_changes: list = field(default_factory=list)
    start_overlap: float = 0.0

    @property
    def dissipated(self) -> float:
        """``work - elastic``: the energy dissipated, except for a fractional contact
        (0 < alpha < 1) still active, whose stored energy (held in its memory) counts as 0
        in ``elastic`` and is therefore included (see :func:`fode.scenes.summary.contact_rows`)."""
        return self.work - self.elastic

    def duration(self, t_end: float) -> float:
        return (self.t_off if self.t_off is not None else t_end) - self.t_on

    def as_dict(self) -> dict:
        """The record's fields (by body index; :func:`fode.scenes.summary.contact_rows` adds
        the bodies' names)."""
        return {
            "i": self.i,
            "j": self.j,
            "plate": self.plate,
            "t_on": self.t_on,
            "t_off": self.t_off,
            "impact_velocity": self.impact_velocity,
            "cluster_size": self.cluster_size,
            "law": self.law,
            "order": self.order,
            "max_overlap": self.max_overlap,
            "work": self.work,
            "elastic": self.elastic,
            "dissipated": self.dissipated,
            "order_changes": [list(c) for c in self.order_changes],
            "start_overlap": self.start_overlap,
        }


@dataclass(slots=True)
class SceneEvent:
    """``kind``: "start" (touching at t0), "onset", "release", "late-release" (an overlap
    found below -eps after a step whose event missed it; the release is recorded then),
    "order-change" (``order_scope="cluster"``: a new onset changed this contact's order), or
    "re-onset" (``release="force"``: a force-free overlapping pair approaches again)."""

    t: float
    kind: str
    contact: int  # index into SceneResult.contacts

    def as_dict(self) -> dict:
        return {"t": self.t, "kind": self.kind, "contact": self.contact}


@dataclass
class SceneResult:
    """Trajectories ``x``, ``v`` (shape (len(t), n, dim)), ``energies``, contacts and events.

    ``energies`` holds arrays over ``t``: kinetic, gravity, elastic, ``work`` (of the contact
    forces), ``absorbed = work - elastic`` (dissipated energy plus what active fractional
    contacts store in their memory, so it can fall with time; ``dissipated`` is its older
    name) and total; :meth:`summary` splits ``absorbed`` at the end into dissipated and
    fractional-memory parts. Then the contact intervals and the located events. ``status``: 0 reached t_end, 1 stopped because all particles separate for
    good (``stop_when_separated``), 2 interrupted by the user (Ctrl-C; what was computed up to
    the last completed step is kept), 3 stopped by ``stop_when``, -1 failed (``message`` says
    why).

    **Streamed runs** (``simulate(..., trajectory_dir=PATH)``): ``trajectory_dir`` names the
    folder the kept states went to, and ``x``, ``v`` hold the last kept state only (shape
    (1, n, dim)) while ``t`` and ``energies`` hold every kept row. :meth:`with_trajectory`
    reads the states back from that folder; :meth:`as_dict` with ``trajectories=True`` and
    :func:`fode.scenes.plot.plot_scene` do so themselves, and raise a ValueError naming the
    folder when it no longer holds this run's rows (never a mix of row counts)."""

    scene: Scene
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    energies: dict[str, np.ndarray]
    contacts: list[ContactInterval]
    events: list[SceneEvent]
    status: int
    message: str
    h: float
    nsteps: int
    nfev: int
    contact_steps: int
    wall_time: float
    extra: dict[str, Any] = field(default_factory=dict)
    #: conditions under which the result leaves the contact models' range of validity, e.g.
    #: overlaps comparable to the radii (a creeping fractional contact under a steady load)
    warnings: list[str] = field(default_factory=list)
    #: rejected trial steps of an error-controlled run (``rtol``); 0 with a fixed step
    nrejected: int = 0
    #: the folder of a streamed run's states (``simulate(..., trajectory_dir=...)``); None when
    #: ``x``, ``v`` hold every kept row in memory
    trajectory_dir: str | None = None

    @property
    def n_steps(self) -> int:
        """Deprecated alias of :attr:`nsteps` (the name every fode result uses)."""
        warnings.warn(
            "SceneResult.n_steps is deprecated and will be removed in the next release; use SceneResult.nsteps",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.nsteps

    @property
    def success(self) -> bool:
        """True when the run ended as asked: reached ``t_end``, separated for good, or was
        stopped by ``stop_when``."""
        return self.status in (STATUS_END, STATUS_SEPARATED, STATUS_STOPPED)

    @property
    def interrupted(self) -> bool:
        """True when the user stopped the run (Ctrl-C); the result is partial."""
        return self.status == STATUS_INTERRUPTED

    @property
    def energy_error(self) -> float:
        """``max |E_total(t) - E_total(0)|`` relative to the largest kinetic energy of the run
        (the gravitational potential has an arbitrary zero, so it does not set the scale)."""
        e = self.energies
        scale = max(float(np.max(e["kinetic"])), float(np.max(np.abs(e["work"]))), 1e-300)
        return float(np.max(np.abs(e["total"] - e["total"][0])) / scale)

    @property
    def energy_ratio(self) -> float | None:
        """Final over initial kinetic energy, the quantity of figure 7 of the paper; None when
        the initial kinetic energy is zero (``summary()["kinetic_ratio_reason"]`` says so)."""
        k = self.energies["kinetic"]
        return float(k[-1] / k[0]) if k[0] > 0 else None

    def active_at(self, t: float) -> list[ContactInterval]:
        return [c for c in self.contacts if c.t_on <= t and (c.t_off is None or c.t_off > t)]

    def summary(self) -> dict:
        """The run's summary, the one ``fode run`` prints and ``fode run --json`` writes:
        :func:`fode.scenes.summary.scene_summary` (energies, residual, kinetic ratio or None
        with the reason, run statistics, notes and warnings)."""
        from fode.scenes.summary import scene_summary

        return scene_summary(self)

    def contact_rows(self) -> list[dict]:
        """One dict per contact, named by the bodies' names
        (:func:`fode.scenes.summary.contact_rows`)."""
        from fode.scenes.summary import contact_rows

        return contact_rows(self)

    @property
    def streamed(self) -> bool:
        """True when ``x``, ``v`` hold fewer rows than ``t`` because the states were streamed
        to :attr:`trajectory_dir` (:meth:`with_trajectory` reads them back)."""
        return self.trajectory_dir is not None and self.x.shape[0] != self.t.size

    def with_trajectory(self) -> SceneResult:
        """This result with every kept state in ``x``, ``v``: itself when it holds them
        already, else a copy whose states are read back from :attr:`trajectory_dir` with
        :func:`fode.scenes.recording.read_trajectory` (the whole trajectory in memory; for
        one larger than memory, :func:`fode.scenes.recording.iter_trajectory` reads it chunk
        by chunk). A failed or interrupted run's stream is read as far as it was written.

        A ValueError names the folder when it holds no stream, or not this run's rows (its
        times differ from ``t``: a later run wrote to the same folder, or files are gone)."""
        if not self.streamed:
            return self
        import dataclasses

        from fode.scenes.recording import read_trajectory

        folder = str(self.trajectory_dir)
        try:
            tr = read_trajectory(folder, allow_partial=True)
        except ValueError as exc:
            raise ValueError(
                f"the states of this streamed run cannot be read back from trajectory_dir {folder}: {exc}"
            ) from None
        if tr.t.shape != self.t.shape or not np.array_equal(tr.t, self.t):
            raise ValueError(
                f"trajectory_dir {folder} no longer holds this run's states: it has {tr.t.size} "
                f"kept rows (t up to {tr.t[-1] if tr.t.size else None!r}), the result {self.t.size} "
                f"(t up to {self.t[-1] if self.t.size else None!r}); was a later run streamed to the "
                "same folder?"
            )
        return dataclasses.replace(self, x=tr.x, v=tr.v)

    def as_dict(self, trajectories: bool = False) -> dict:
        """The summary, contacts, events and final state; with ``trajectories=True`` also
        ``t``, ``x``, ``v`` and the energies of every kept row. For a streamed run (see the
        class doc) the states are read back from :attr:`trajectory_dir` first
        (:meth:`with_trajectory`, a ValueError if they cannot be); the dict then names the
        folder in ``trajectory_dir``."""
        if trajectories:
            full = self.with_trajectory()
            if full is not self:
                return {**full.as_dict(trajectories=True), "trajectory_dir": self.trajectory_dir}
        out = {
            "summary": self.summary(),
            "contacts": self.contact_rows(),
            "events": [ev.as_dict() for ev in self.events],
            "final_positions": self.x[-1].tolist(),
            "final_velocities": self.v[-1].tolist(),
        }
        if trajectories:
            out["t"] = self.t.tolist()
            out["x"] = self.x.tolist()
            out["v"] = self.v.tolist()
            out["energies"] = {k: v.tolist() for k, v in self.energies.items()}
        return out
