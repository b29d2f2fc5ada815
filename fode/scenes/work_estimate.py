"""How much work a scene run is, estimated before it starts; runs beyond a limit are refused.

:func:`estimate_work` counts, from the settings alone (nothing is integrated):

* **steps** ``t_end / h`` (``h`` given, or ``t_c / steps_per_contact`` for the shortest binary
  contact time ``t_c`` of the scene, see :func:`fode.scenes.simulate.default_step`; with
  error control, ``rtol``, the same count is the estimate);
* **bodies**, the particles (plates are fixed);
* **contacts**, at most how many can be active at once: particle pairs (1-D: ``n - 1``; 2-D:
  ``3 n``; 3-D: ``6 n``, the contact graphs of touching discs and spheres, and at most
  ``n (n - 1) / 2``) plus particle-plate pairs (``n`` times the plates);
* **work** = steps x (bodies + contacts), in body-steps: the number the cost of a run grows
  with (each step evaluates the forces of every body and contact a few times).

:func:`check_work` refuses (:class:`WorkLimitError`, a ValueError whose message holds the
estimate) a run whose work exceeds :data:`WORK_LIMIT` or whose steps exceed the run's
``max_steps`` (which would stop it unfinished). The limit is ten times the work of the largest
shipped scene (``six_beads``, 2.0e5 body-steps); ``simulate(..., max_work=None)`` and ``fode run
--yes`` lift it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fode.scenes.model import Scene

__all__ = ["WORK_LIMIT", "WorkEstimate", "WorkLimitError", "estimate_work", "check_work"]

#: the most work (body-steps) a run may take without being allowed explicitly
WORK_LIMIT = 2e6

#: most particle-particle contacts per particle at once in 2-D and 3-D (half the kissing number)
_PAIRS_PER_PARTICLE = {2: 3, 3: 6}


class WorkLimitError(ValueError):
    """A run refused before it starts: its estimated work is beyond the limit."""


@dataclass(frozen=True)
class WorkEstimate:
    """The estimate of a run (see the module doc); ``h_from`` says where ``h`` came from."""

    t_end: float
    h: float
    h_from: str
    steps: float
    bodies: int
    contacts: int

    @property
    def work(self) -> float:
        """Steps times (bodies + contacts) [body-steps]."""
        return self.steps * (self.bodies + self.contacts)

    def __str__(self) -> str:
        return (
            f"about {self.steps:.3g} steps of h = {self.h:.3g} s to t_end = {self.t_end:g} s "
            f"(h {self.h_from}) for {self.bodies} bodies and at most {self.contacts} contacts "
            f"at once: {self.work:.3g} body-steps"
        )


def max_contacts(n_particles: int, dim: int, n_plates: int) -> int:
    """At most how many contacts can be active at once (see the module doc)."""
    all_pairs = n_particles * (n_particles - 1) // 2
    pairs = n_particles - 1 if dim == 1 else min(all_pairs, _PAIRS_PER_PARTICLE.get(dim, 6) * n_particles)
    return pairs + n_particles * n_plates


def estimate_work(
    scene: Scene, t_end: float, h: float | None = None, steps_per_contact: int = 50
) -> WorkEstimate:
    """The work of running ``scene`` to ``t_end`` with step ``h`` (default: the scene's
    :func:`~fode.scenes.simulate.default_step`), see the module doc."""
    from fode.scenes.simulate import default_step

    if h is None:
        h = default_step(scene, steps_per_contact)
        if math.isfinite(h):
            h_from = (
                f"the default t_c / steps_per_contact, steps_per_contact = {steps_per_contact}, t_c "
                "the shortest binary contact time of the scene's laws (k, c, ...) and particle masses"
            )
        else:
            h, h_from = t_end / 100.0, "= t_end / 100: no contact can happen"
    else:
        h_from = "given"
    steps = t_end / h if h > 0 else math.inf
    return WorkEstimate(
        float(t_end),
        float(h),
        h_from,
        float(math.ceil(steps)) if steps < 1e300 else math.inf,
        scene.n_particles,
        max_contacts(scene.n_particles, scene.dim, len(scene.plates)),
    )


def check_work(
    estimate: WorkEstimate, limit: float | None = WORK_LIMIT, max_steps: int | None = None
) -> WorkEstimate:
    """``estimate`` if the run may start, else :class:`WorkLimitError` with the estimate and
    what to change. ``limit=None`` allows any work (and any number of steps)."""
    if limit is None:
        return estimate
    if max_steps is not None and estimate.steps > max_steps:
        why = f"more than max_steps = {max_steps}, where the run would stop unfinished"
    elif estimate.work > limit:
        why = f"more than the limit of {limit:.3g} body-steps"
    else:
        return estimate
    raise WorkLimitError(
        f"work estimate of the scene run: {estimate}, {why}; increase h (or decrease "
        "steps_per_contact), shorten t_end, or check the parameters that set the contact time (stiffness "
        "k, damping c, masses); to run it anyway: fode run --yes, or simulate(..., max_work=None)"
    )
