"""Recording of a scene run: the kept states and the energy ledger.

The energies of a kept state (paper Eq. 1, no rotation): kinetic ``sum_i m_i |v_i|^2 / 2``,
gravitational ``-sum_i m_i x_i . g``, elastic (stored in the active contacts, see
:func:`fode.scenes.contacts.elastic_energy`) and the work absorbed by contacts,
``sum_c W_c`` (ended contacts plus the ``W`` components of the active ones). Their sum
``E_kin + E_grav + W`` is conserved up to the solver error.
"""

from __future__ import annotations

import numpy as np

from fode.scenes.contacts import ActiveContacts

__all__ = ["Recorder"]


class Recorder:
    """The kept states and the energy ledger (kinetic, gravity, elastic, absorbed work).

    One row per kept state, appended in one operation (an interrupted run never holds a
    half-written row). ``released_work`` is the work absorbed by contacts that have ended;
    the work of the active ones is read from their ``W`` components."""

    def __init__(self, m: np.ndarray, grav: np.ndarray) -> None:
        self.m, self.grav = m, grav
        self.rows: list[tuple] = []
        self.released_work = 0.0

    @property
    def last_t(self) -> float:
        return self.rows[-1][0]

    def record(
        self, t: float, x: np.ndarray, v: np.ndarray, y: np.ndarray, z: np.ndarray, contacts: ActiveContacts
    ) -> None:
        kinetic = float(0.5 * np.sum(self.m * np.einsum("ik,ik->i", v, v)))
        gravity = float(-np.sum(self.m * (x @ self.grav)))
        elastic = 0.0
        work = self.released_work
        if contacts.n:
            elastic += contacts.elastic(z)
            work += float(np.sum(y[contacts.W]))
        self.rows.append((float(t), x.copy(), v.copy(), kinetic, gravity, elastic, work))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """``t``, ``x``, ``v`` and the energies (see :class:`SceneResult`)."""
        t, x, v, *cols = zip(*self.rows, strict=False)
        E = {k: np.array(c) for k, c in zip(("kinetic", "gravity", "elastic", "work"), cols, strict=False)}
        E["potential"] = E["gravity"] + E["elastic"]
        # W - E_el: dissipated, plus what active fractional contacts store in their memory
        # ("dissipated" is its older name; fode.scenes.summary splits the two at the end)
        E["absorbed"] = E["work"] - E["elastic"]
        E["dissipated"] = E["absorbed"]
        E["total"] = E["kinetic"] + E["gravity"] + E["work"]
        return np.array(t), np.array(x), np.array(v), E
