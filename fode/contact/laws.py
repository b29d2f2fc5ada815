"""Normal contact laws of the seed paper (Leszczynski, Eqs. 7-10), vectorised over contacts.

Every law is an immutable (frozen) dataclass holding only parameters; per-contact state
(the fractional memory ``w``, the running maximum overlap) is kept by the caller and passed
in. The common protocol, used by :mod:`fode.contact.rebound` and :mod:`fode.scenes`:

``law.force(z, zdot, w=None, max_overlap=None) -> ndarray``
    normal force, positive = repulsive, from the overlap ``z``, the overlap rate ``zdot``,
    the memory variable ``w`` (fractional law only) and the running maximum overlap
    *before* the current step (Walton-Braun only). Arrays broadcast; the result is float.
``law.memory_order -> float | None``
    the order ``1 - alpha`` of the Caputo memory variable ``w`` (``D^{1-alpha} w = zdot``,
    ``w(t*) = 0``, force ``K w``) of a fractional contact; ``None`` for laws without memory.
``law.tracks_max_overlap -> bool``
    True when the force needs ``max_overlap`` (Walton-Braun).
``law.at_onset(impact_velocity, cluster_size) -> law``
    the fixed-order law to use for one contact (identity except for a fractional law whose
    order is a function of the contact).

Parameter checks live in :mod:`fode.contact.checks` (re-exported here); the closed-form
helpers of the laws (``from_restitution``, ``restitution``, ``contact_time``) call
:mod:`fode.contact.analytic`, which does not import this module.

Tensile forces: the linear, Kuwabara-Kono and fractional laws return the formula unclipped
(the force may become attractive, negative, before the overlap closes: for the fractional law
that is the paper's cohesion); the release criterion of the caller (``release="overlap"`` or
``"force"``) decides when the contact ends. The Walton-Braun law is clipped at zero: on
unloading below the plastic overlap ``z_p`` it returns 0, never a tensile force.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from fode.contact.checks import RELEASE_CRITERIA, check_alpha, check_positive, check_release

__all__ = [
    "ContactLaw",
    "LinearSpringDashpot",
    "KuwabaraKono",
    "WaltonBraun",
    "Fractional",
    "LAW_NAMES",
    "RELEASE_CRITERIA",
    "law_from_name",
    "check_positive",
    "check_release",
]

#: names accepted by :func:`law_from_name` and the ``fode rebound --law`` option
LAW_NAMES = ("linear", "kuwabara-kono", "walton-braun", "fractional")

AlphaSpec = float | Callable[..., float]
_T = TypeVar("_T")


def _arr(x: npt.ArrayLike) -> np.ndarray:
    return np.asarray(x, dtype=float)


class ContactLaw:
    """Base of the laws: defaults of the protocol (no memory, no plastic state)."""

    name: str = ""

    @property
    def memory_order(self) -> float | None:
        return None

    @property
    def tracks_max_overlap(self) -> bool:
        return False

    def at_onset(self, impact_velocity: float, cluster_size: int = 1) -> ContactLaw:
        """The fixed-parameter law for one contact (identity for laws without variable order)."""
        return self

    def force(
        self,
        z: npt.ArrayLike,
        zdot: npt.ArrayLike,
        w: npt.ArrayLike | None = None,
        max_overlap: npt.ArrayLike | None = None,
    ) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError


@dataclass(frozen=True)
class LinearSpringDashpot(ContactLaw):
    """Cundall-Strack linear spring-dashpot ``P = c zdot + k z`` (equation 7 of the paper).

    The force is returned unclipped: it turns tensile near the end of the contact
    (``zdot < 0``); ``release="force"`` ends the contact there (Schwager & Poschel 2007).
    """

    k: float
    c: float
    name = "linear"

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", check_positive("k (stiffness)", self.k))
        object.__setattr__(self, "c", check_positive("c (damping)", self.c, allow_zero=True))

    def force(
        self,
        z: npt.ArrayLike,
        zdot: npt.ArrayLike,
        w: npt.ArrayLike | None = None,
        max_overlap: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        return self.c * _arr(zdot) + self.k * _arr(z)

    @classmethod
    def from_restitution(
        cls, e: float, contact_time: float, mass: float, release: str = "overlap"
    ) -> LinearSpringDashpot:
        """k, c giving restitution ``e`` and contact time ``contact_time`` for ``mass``.

        ``mass`` is the reduced mass ``m1 m2 / (m1 + m2)`` for two particles, the particle's
        mass for a particle on a plate. Closed form for ``release="overlap"``
        (``gamma = -ln e / t_c``, ``omega = pi / t_c``, ``k = m (omega^2 + gamma^2)``,
        ``c = 2 m gamma``); for ``release="force"`` the Schwager-Poschel contact time is
        inverted numerically (see :mod:`fode.contact.analytic`).
        """
        from fode.contact.analytic import linear_parameters

        k, c = linear_parameters(e, contact_time, mass, release=release)
        return cls(k, c)

    def restitution(self, mass: float, release: str = "overlap") -> float:
        """Closed-form restitution coefficient (see :func:`fode.contact.analytic.linear_rebound`)."""
        from fode.contact.analytic import linear_rebound

        return linear_rebound(self.k, self.c, mass, release=release).restitution

    def contact_time(self, mass: float, release: str = "overlap") -> float:
        """Closed-form contact time (``inf`` when the contact never releases)."""
        from fode.contact.analytic import linear_rebound

        return linear_rebound(self.k, self.c, mass, release=release).contact_time


@dataclass(frozen=True)
class KuwabaraKono(ContactLaw):
    """Kuwabara-Kono law ``P = c zdot |z|^(1/2) sign z + k |z|^(3/2) sign z`` (equation 8 of the paper).

    Unclipped, like the linear law. k, c for a target (e, t_c) at a given impact velocity:
    :func:`fode.contact.calibration.calibrate_kuwabara_kono`.
    """

    k: float
    c: float
    name = "kuwabara-kono"

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", check_positive("k (stiffness)", self.k))
        object.__setattr__(self, "c", check_positive("c (damping)", self.c, allow_zero=True))

    def force(
        self,
        z: npt.ArrayLike,
        zdot: npt.ArrayLike,
        w: npt.ArrayLike | None = None,
        max_overlap: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        z = _arr(z)
        root = np.sqrt(np.abs(z))
        return np.sign(z) * root * (self.c * _arr(zdot) + self.k * np.abs(z))


@dataclass(frozen=True)
class WaltonBraun(ContactLaw):
    """Walton-Braun hysteretic law (equation 9 of the paper), with ``e = sqrt(k / k_unload)``.

    Loading ``k z`` while ``z >= max_overlap`` (the running maximum before the current step);
    unloading and reloading ``k_unload (z - z_p)`` with the plastic overlap
    ``z_p = max_overlap (1 - k / k_unload)``; continuous at ``z = max_overlap``. Clipped at
    zero: below ``z_p`` the force is 0 (no tensile force), so the particle leaves the plastic
    dent freely. ``max_overlap=None`` means a first loading (force ``k z``).
    """

    k: float
    k_unload: float
    name = "walton-braun"

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", check_positive("k (loading stiffness)", self.k))
        ku = check_positive("k_unload (unloading stiffness)", self.k_unload)
        if ku < self.k:
            raise ValueError(f"k_unload must be in [k, inf) = [{self.k}, inf), got {self.k_unload!r}")
        object.__setattr__(self, "k_unload", ku)

    @property
    def tracks_max_overlap(self) -> bool:
        return True

    @property
    def e(self) -> float:
        """Restitution coefficient ``sqrt(k / k_unload)`` (independent of mass and velocity)."""
        return math.sqrt(self.k / self.k_unload)

    def plastic_overlap(self, max_overlap: npt.ArrayLike) -> np.ndarray:
        """``z_p = max_overlap (1 - k / k_unload)``."""
        return _arr(max_overlap) * (1.0 - self.k / self.k_unload)

    def force(
        self,
        z: npt.ArrayLike,
        zdot: npt.ArrayLike | None = None,
        w: npt.ArrayLike | None = None,
        max_overlap: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        z = _arr(z)
        if max_overlap is None:
            return self.k * z
        zm = _arr(max_overlap)
        unload = np.maximum(self.k_unload * (z - self.plastic_overlap(zm)), 0.0)
        return np.where(z >= zm, self.k * z, unload)

    @classmethod
    def from_restitution(
        cls, e: float, contact_time: float, mass: float, release: str = "overlap"
    ) -> WaltonBraun:
        """k, k_unload giving ``e`` and the contact time (closed form, see analytic.py)."""
        from fode.contact.analytic import walton_braun_parameters

        k, ku = walton_braun_parameters(e, contact_time, mass, release=release)
        return cls(k, ku)

    def restitution(self, mass: float | None = None, release: str = "overlap") -> float:
        check_release(release)
        return self.e

    def contact_time(self, mass: float, release: str = "overlap") -> float:
        from fode.contact.analytic import walton_braun_contact_time

        return walton_braun_contact_time(self.k, self.k_unload, mass, release=release)


@dataclass(frozen=True)
class Fractional(ContactLaw):
    """Leszczynski's fractional law ``P = c^a k^(1-a) D^a z`` from the onset t* (equation 10 of the paper).

    Solved through the memory variable ``w = I^(1-a) zdot`` (``D^(1-a) w = zdot``,
    ``w(t*) = 0``): force ``K w`` with ``K = c^a k^(1-a)`` (:attr:`stiffness_factor`),
    returned unclipped (attractive force = cohesion). ``alpha = 0`` is exactly the spring
    ``k z`` and ``alpha = 1`` the dashpot ``c zdot`` (no memory variable then).

    ``alpha`` is a float in [0, 1] or a callable ``alpha(impact_velocity=..., cluster_size=...)``
    (paper Figs. 5, 7); :meth:`at_onset` then returns the fixed-order law of one contact.
    """

    k: float
    c: float
    alpha: AlphaSpec
    name = "fractional"

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", check_positive("k (stiffness)", self.k))
        object.__setattr__(self, "c", check_positive("c (damping)", self.c))
        if not callable(self.alpha):
            object.__setattr__(self, "alpha", check_alpha(self.alpha))

    @property
    def variable_order(self) -> bool:
        """True when the order is a function of the contact (resolve with :meth:`at_onset`)."""
        return callable(self.alpha)

    def _fixed_alpha(self) -> float:
        if callable(self.alpha):
            raise ValueError(
                "alpha is a function of the contact: call law.at_onset("
                "impact_velocity, cluster_size) to get the fixed-order law first"
            )
        return self.alpha

    def at_onset(self, impact_velocity: float, cluster_size: int = 1) -> Fractional:
        if not callable(self.alpha):
            return self
        a = self.alpha(impact_velocity=impact_velocity, cluster_size=cluster_size)
        return Fractional(self.k, self.c, check_alpha(a, "alpha(impact_velocity, cluster_size)"))

    @property
    def stiffness_factor(self) -> float:
        """``K = c^alpha k^(1-alpha)``."""
        a = self._fixed_alpha()
        return self.c**a * self.k ** (1.0 - a)

    @property
    def memory_order(self) -> float | None:
        a = self._fixed_alpha()
        if a == 0.0 or a == 1.0:
            return None
        return 1.0 - a

    def force(
        self,
        z: npt.ArrayLike,
        zdot: npt.ArrayLike,
        w: npt.ArrayLike | None = None,
        max_overlap: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        a = self._fixed_alpha()
        if a == 0.0:
            return self.k * _arr(z) + 0.0 * _arr(zdot)
        if a == 1.0:
            return self.c * _arr(zdot) + 0.0 * _arr(z)
        if w is None:
            raise ValueError(
                f"w (the memory variable) is required by a fractional law with 0 < alpha < 1 (alpha = {a})"
            )
        return self.stiffness_factor * _arr(w)


def law_from_name(
    name: str,
    *,
    k: float,
    c: float | None = None,
    k_unload: float | None = None,
    alpha: AlphaSpec | None = None,
) -> ContactLaw:
    """Build a law from its name in :data:`LAW_NAMES` (used by the CLI)."""

    def need(pname: str, value: _T | None) -> _T:
        if value is None:
            raise ValueError(f"law {name!r} needs the parameter {pname}")
        return value

    if name == "linear":
        return LinearSpringDashpot(k, need("c", c))
    if name == "kuwabara-kono":
        return KuwabaraKono(k, need("c", c))
    if name == "walton-braun":
        return WaltonBraun(k, need("k_unload", k_unload))
    if name == "fractional":
        c_f = need("c", c)
        if alpha is None:  # (as need(), spelled out: mypy joins float | Callable to object in need)
            raise ValueError(f"law {name!r} needs the parameter alpha")
        return Fractional(k, c_f, alpha)
    raise ValueError(f"law must be one of {LAW_NAMES}, got {name!r}")
