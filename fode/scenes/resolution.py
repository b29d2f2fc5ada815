"""Whether a scene's contacts can be resolved in float64 positions, checked before a run.

A contact's overlap is computed from absolute positions (paper Eq. 2,
``z = r_i + r_j - |x_j - x_i|``), so it is known only to the float spacing of the
coordinates, ``spacing(|x|)`` (1.7e-18 m at 0.01 m), and a contact releases when its overlap
falls to ``-RELEASE_EPS (r_i + r_j)`` (:mod:`fode.scenes.contacts`). A contact whose peak
overlap is not well above both never releases, or releases with its energy off (a 1-bead
scene with k = 1e12, m = 1e-12 kg, v = 1e-9 m/s: peak overlap 1e-21 m; energy ratio 0.11
against e^2 = 0.73). :func:`rebound` works in overlap coordinates and has no such limit.

The expected peak overlap of each pair type is estimated before the run from the law's
contact-time scale: the overlap grows at about the impact speed ``v`` for ``t_c / pi`` (the
exact peak for an undamped linear spring, ``v sqrt(m/k) = v t_c / pi``; damping and the
other laws' shapes change it by a factor of order one), ``z_est = v t_c(v) / pi`` with
:func:`fode.scenes.simulate.binary_contact_time`, the reduced mass of the two lightest
particles (``m/2``) or the lightest particle on a plate, and the largest speed the scene can
reach, ``2 max|v| + sqrt(2 |g| L)`` (``L`` the extent of the scene). A scene is refused when
``z_est`` is below :data:`RESOLUTION_FACTOR` times the resolution ``max(spacing(X),
RELEASE_EPS (r_i + r_j))`` (``X`` the largest coordinate): the release would then move the
contact's end by more than ``1 / RESOLUTION_FACTOR`` of its overlap range.
"""

from __future__ import annotations

import math

import numpy as np

from fode.contact.laws import ContactLaw, Fractional
from fode.scenes.contacts import RELEASE_EPS
from fode.scenes.model import Scene

__all__ = ["RESOLUTION_FACTOR", "expected_peak_overlap", "unresolved_contacts"]

#: a scene is refused when a contact's expected peak overlap is below this many times the
#: resolution of the positions
RESOLUTION_FACTOR = 1e3


def expected_peak_overlap(law: ContactLaw, mass: float, speed: float) -> float:
    """``v t_c(v) / pi``: the estimate of a contact's peak overlap at impact speed ``v`` (see
    the module docstring)."""
    from fode.scenes.simulate import binary_contact_time

    if speed <= 0.0:
        return 0.0
    if isinstance(law, Fractional) and callable(law.alpha):
        # an order chosen at each onset: the largest estimate over the orders [0, 1] (the rule
        # itself is not called: it may count its calls)
        return max(
            expected_peak_overlap(Fractional(law.k, law.c, float(a)), mass, speed)
            for a in np.linspace(0, 1, 101)
        )
    return speed * binary_contact_time(law, mass, speed) / math.pi


def _largest_speed(scene: Scene) -> float:
    v = float(np.max(np.linalg.norm(scene.velocities, axis=1)))
    g = float(np.linalg.norm(scene.gravity))
    pts = [scene.positions] + ([scene.plate_points] if len(scene.plates) else [])
    allp = np.vstack(pts)
    extent = float(np.max(np.ptp(allp, axis=0))) + 2.0 * float(np.max(scene.radii))
    return 2.0 * v + math.sqrt(2.0 * g * extent)


def unresolved_contacts(scene: Scene) -> list[str]:
    """Messages for the pair types whose expected peak overlap is below
    ``RESOLUTION_FACTOR`` times the resolution of the positions (empty when all resolve)."""
    speed = _largest_speed(scene)
    if speed == 0.0:  # nothing moves: no contact will open or change
        return []
    coords = [np.abs(scene.positions).ravel()]
    if len(scene.plates):
        coords.append(np.abs(scene.plate_points).ravel())
    X = float(np.max(np.concatenate(coords))) + float(np.max(scene.radii))
    m, r = scene.masses, scene.radii
    kinds = []
    if scene.n_particles > 1:
        lightest = np.sort(m)[:2]
        m_red = float(lightest[0] * lightest[1] / (lightest[0] + lightest[1]))
        kinds.append(("particle-particle", scene.particle_law, m_red, 2.0 * float(np.min(r))))
    if len(scene.plates) and scene.plate_law is not None:
        kinds.append(("particle-plate", scene.plate_law, float(np.min(m)), float(np.min(r))))
    out = []
    for name, law, mass, rsum in kinds:
        z = expected_peak_overlap(law, mass, speed)
        res = max(float(np.spacing(X)), RELEASE_EPS * rsum)
        if z < RESOLUTION_FACTOR * res:
            out.append(
                f"{name} contacts cannot be resolved: their expected peak overlap is about {z:.3g} m "
                f"(law {law.name}, mass {mass:.3g} kg, speeds up to {speed:.3g} m/s), below "
                f"{RESOLUTION_FACTOR:g} x the resolution of the positions, {res:.3g} m (the float "
                f"spacing of coordinates up to {X:.3g} m, {float(np.spacing(X)):.3g} m, and the release "
                f"tolerance {RELEASE_EPS:g} (r_i + r_j) = {RELEASE_EPS * rsum:.3g} m); the contact would "
                "not release or its energy would be wrong. Rescale the problem (a softer law, a "
                "heavier particle, faster impacts), or solve the single contact with fode.contact.rebound, "
                "which works in overlap coordinates"
            )
    return out
