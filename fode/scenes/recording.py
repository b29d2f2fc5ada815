"""Recording of a scene run: the kept states, the energy ledger, and trajectories on disk.

The energies of a kept state (paper Eq. 1, no rotation): kinetic ``sum_i m_i |v_i|^2 / 2``,
gravitational ``-sum_i m_i x_i . g``, elastic (stored in the active contacts, see
:func:`fode.scenes.contacts.elastic_energy`) and the work absorbed by contacts,
``sum_c W_c`` (ended contacts plus the ``W`` components of the active ones). Their sum
``E_kin + E_grav + W`` is conserved up to the solver error.

Only the states that ``record_every`` asks for are kept (and the first and the last): the
times of contact events go to the contact table, never to the stored states.

**Streamed trajectories** (``simulate(..., trajectory_dir=PATH)``, ``fode run --stream``): the
kept positions and velocities go to disk in chunks of about :data:`CHUNK_BYTES`, so a long run
holds one chunk buffer in memory, not its whole trajectory. The folder ``PATH`` holds

* ``states_000000.npz``, ``states_000001.npz``...: the chunks, each with arrays ``t`` (rows),
  ``x`` and ``v`` (rows, n, dim) and the energy columns ``kinetic``, ``gravity``, ``elastic``,
  ``work``, every file written atomically (temporary name, then rename);
* ``trajectory.json``: the index (format, bodies, dimension, the chunks in order with their
  rows and time range), rewritten atomically after every chunk, so a killed run leaves a
  readable prefix;
* ``trajectory.manifest.json``: the manifest of :mod:`fode.outputs`, "running" while the run
  goes, written last with every file's size and SHA-256 and ``"complete": true`` only when the
  run ended as asked (reached ``t_end``, separated for good, or stopped by ``stop_when``).

:func:`read_trajectory` loads it back (refusing a partial one unless asked), and
:func:`iter_trajectory` reads it chunk by chunk.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fode.scenes.contacts import ActiveContacts
from fode.scenes.results import STATUS_END, STATUS_INTERRUPTED, STATUS_SEPARATED, STATUS_STOPPED

__all__ = [
    "Recorder",
    "TrajectoryWriter",
    "Trajectory",
    "read_trajectory",
    "iter_trajectory",
    "energy_columns",
    "streaming",
    "CHUNK_BYTES",
    "TRAJECTORY_FORMAT",
]

#: a streamed trajectory is written in chunks of about this many bytes of ``x`` and ``v``
CHUNK_BYTES = 16 * 2**20
TRAJECTORY_FORMAT = "fode-trajectory/1"
#: the ledger's columns, as recorded (the others follow from them, :func:`energy_columns`)
LEDGER = ("kinetic", "gravity", "elastic", "work")
INDEX_NAME = "trajectory.json"
MANIFEST_NAME = "trajectory"  # -> trajectory.manifest.json
#: statuses of :class:`fode.scenes.results.SceneResult` whose trajectory is complete
_COMPLETE_STATUSES = (STATUS_END, STATUS_SEPARATED, STATUS_STOPPED)


def energy_columns(kinetic, gravity, elastic, work) -> dict[str, np.ndarray]:
    """The energies of :class:`fode.scenes.results.SceneResult` from the recorded ledger."""
    E = {
        k: np.asarray(c, dtype=float) for k, c in zip(LEDGER, (kinetic, gravity, elastic, work), strict=True)
    }
    E["potential"] = E["gravity"] + E["elastic"]
    # W - E_el: dissipated, plus what active fractional contacts store in their memory
    # ("dissipated" is its older name; fode.scenes.summary splits the two at the end)
    E["absorbed"] = E["work"] - E["elastic"]
    E["dissipated"] = E["absorbed"]
    E["total"] = E["kinetic"] + E["gravity"] + E["work"]
    return E


class TrajectoryWriter:
    """Streams kept states to the folder ``folder`` (layout in the module doc).

    :meth:`begin` (called on construction) removes the chunks, index and manifest an earlier
    stream left in the folder and writes a "running" manifest; :meth:`write` adds one chunk;
    :meth:`finish` writes the manifest last. ``chunk_bytes``: the size of ``x`` and ``v`` at
    which the :class:`Recorder` hands a chunk over (default :data:`CHUNK_BYTES`)."""

    def __init__(
        self,
        folder: str | os.PathLike,
        n_particles: int,
        dim: int,
        *,
        names: list[str] | None = None,
        chunk_bytes: int | None = None,
    ) -> None:
        from fode.outputs import OutputSet, check_output_dir

        self.folder = check_output_dir(folder, "trajectory_dir")
        self.chunk_bytes = int(CHUNK_BYTES if chunk_bytes is None else chunk_bytes)
        if self.chunk_bytes < 1:
            raise ValueError(f"chunk_bytes must be an integer >= 1, got {chunk_bytes!r}")
        self.index: dict[str, Any] = {
            "format": TRAJECTORY_FORMAT,
            "n_particles": int(n_particles),
            "dim": int(dim),
            "names": list(names) if names is not None else None,
            "arrays": ["t", "x", "v", *LEDGER],
            "rows": 0,
            "chunks": [],
        }
        self.outputs = OutputSet(self.folder, MANIFEST_NAME, expected=[INDEX_NAME])
        self.finished = False
        self.begin()

    @property
    def manifest(self) -> Path:
        return self.outputs.manifest

    def begin(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        for old in self.folder.glob("states_*.npz"):  # (a killed stream's manifest lists none)
            with contextlib.suppress(OSError):
                old.unlink()
        self.outputs.begin()
        self._write_index()

    def _write_index(self) -> None:
        from fode.outputs import write_json

        self.outputs.record(write_json(self.folder / INDEX_NAME, self.index, indent=1))

    def write(self, t: np.ndarray, x: np.ndarray, v: np.ndarray, ledger: dict[str, np.ndarray]) -> Path:
        """Add one chunk (``t`` rows, ``x``/``v`` of shape (rows, n, dim), the ledger columns)."""
        from fode.outputs import atomic_write

        name = f"states_{len(self.index['chunks']):06d}.npz"
        path = self.folder / name
        with atomic_write(path, "wb") as fh:
            np.savez(fh, t=t, x=x, v=v, **{k: ledger[k] for k in LEDGER})
        self.outputs.record(path)
        self.index["chunks"].append(
            {"file": name, "rows": int(t.size), "t_first": float(t[0]), "t_last": float(t[-1])}
        )
        self.index["rows"] += int(t.size)
        self._write_index()
        return path

    def finish(self, status: int, message: str) -> Path:
        """The manifest, last: complete for the statuses of a run that ended as asked."""
        self.finished = True
        complete = status in _COMPLETE_STATUSES
        kind = "complete" if complete else ("interrupted" if status == STATUS_INTERRUPTED else "failed")
        return self.outputs.finish(complete, kind, f"status {status}: {message}")

    def abort(self, exc: BaseException) -> None:
        """An exception ended the run: say so in the manifest (what was written stays)."""
        if not self.finished:
            self.finished = True
            kind = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
            with contextlib.suppress(OSError):
                self.outputs.finish(False, kind, f"{type(exc).__name__}: {exc}")


@contextlib.contextmanager
def streaming(writer: TrajectoryWriter | None) -> Iterator[TrajectoryWriter | None]:
    """Around a run that streams to ``writer`` (None: nothing to do): an exception that ends
    the run marks the stream "failed" (or "interrupted") in its manifest and propagates; a
    normal end leaves :meth:`TrajectoryWriter.finish` to the caller, who knows the status."""
    try:
        yield writer
    except BaseException as exc:
        if writer is not None:
            writer.abort(exc)
        raise


class Recorder:
    """The kept states and the energy ledger (kinetic, gravity, elastic, absorbed work).

    One row per kept state, appended in one operation (an interrupted run never holds a
    half-written row). ``released_work`` is the work absorbed by contacts that have ended;
    the work of the active ones is read from their ``W`` components. With a ``writer``
    (:class:`TrajectoryWriter`) the kept ``x`` and ``v`` go into one preallocated chunk
    buffer, written to disk when it is full and then reused (the memory of the states is
    that one buffer, whatever the length of the run); the ledger (four numbers a row) stays
    in memory."""

    def __init__(self, m: np.ndarray, grav: np.ndarray, writer: TrajectoryWriter | None = None) -> None:
        self.m, self.grav = m, grav
        self.writer = writer
        self.times: list[float] = []
        self.ledger: list[tuple[float, float, float, float]] = []
        self.states: list[tuple[np.ndarray, np.ndarray]] = []  # (without a writer)
        self.released_work = 0.0
        # with a writer: the chunk buffer, its rows in use, the row of its first entry
        self._bx = self._bv = np.zeros((0, 0, 0))
        self.buffered = 0
        self._first_unwritten = 0
        self._last_row = -1

    @property
    def last_t(self) -> float:
        return self.times[-1]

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
        if self.writer is None:
            self.states.append((x.copy(), v.copy()))
        else:
            if self._bx.shape[1:] != x.shape:  # (first state) one chunk of rows
                rows = max(1, self.writer.chunk_bytes // (2 * x.nbytes))
                self._bx, self._bv = np.empty((rows, *x.shape)), np.empty((rows, *v.shape))
            elif self.buffered == self._bx.shape[0]:
                self.flush()
            self._bx[self.buffered], self._bv[self.buffered] = x, v
            self._last_row = self.buffered
            self.buffered += 1
        self.times.append(float(t))
        self.ledger.append((kinetic, gravity, elastic, work))

    def flush(self) -> None:
        """Write the buffered states as one chunk (a no-op without a writer or states)."""
        if self.writer is None or not self.buffered:
            return
        a, b = self._first_unwritten, self._first_unwritten + self.buffered
        cols = np.array(self.ledger[a:b]).T
        k = self.buffered
        self.writer.write(
            np.array(self.times[a:b]), self._bx[:k], self._bv[:k], dict(zip(LEDGER, cols, strict=True))
        )
        self.buffered = 0
        self._first_unwritten = b

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """``t``, ``x``, ``v`` and the energies (see :class:`SceneResult`). With a writer the
        buffered states are written first, and ``x``, ``v`` hold the last state only
        (shape (1, n, dim)); :func:`read_trajectory` gives them all back."""
        E = energy_columns(*np.array(self.ledger).reshape(-1, len(LEDGER)).T)
        if self.writer is not None:
            k = self._last_row
            x, v = self._bx[k][None].copy(), self._bv[k][None].copy()
            self.flush()
        else:
            x = np.array([s[0] for s in self.states])
            v = np.array([s[1] for s in self.states])
        return np.array(self.times), x, v, E


# --------------------------------------------------------------------------- reading back
@dataclass
class Trajectory:
    """A streamed trajectory read back: ``t``, ``x``, ``v`` (shape (len(t), n, dim)) and the
    energies of :class:`fode.scenes.results.SceneResult`; ``complete`` and ``status`` from its
    manifest (``reason``: the run's status and message, or why the set is not complete)."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    energies: dict[str, np.ndarray]
    complete: bool
    status: str
    reason: str | None
    names: list[str] | None = None
    problems: list[str] = field(default_factory=list)


def _open_index(folder: str | os.PathLike, allow_partial: bool):
    from fode.outputs import check_manifest, manifest_path

    path = Path(folder)
    index_path = path / INDEX_NAME
    try:
        index = json.loads(index_path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path} holds no streamed trajectory (no {INDEX_NAME})") from None
    except (OSError, ValueError) as exc:
        raise ValueError(f"{index_path} cannot be read: {exc}") from None
    if not isinstance(index, dict) or index.get("format") != TRAJECTORY_FORMAT:
        raise ValueError(f"{index_path} is not a {TRAJECTORY_FORMAT} index")
    check = check_manifest(manifest_path(path, MANIFEST_NAME))
    if not check.complete and not allow_partial:
        raise ValueError(
            f"the trajectory in {path} is not complete (status {check.status}: "
            f"{'; '.join(filter(None, [check.reason, *check.problems]))}); "
            "read_trajectory(..., allow_partial=True) reads the chunks that were written"
        )
    return path, index, check


def iter_trajectory(
    folder: str | os.PathLike, *, allow_partial: bool = False
) -> Iterator[dict[str, np.ndarray]]:
    """The chunks of a streamed trajectory in time order, one dict of arrays (``t``, ``x``,
    ``v``, the ledger columns) at a time: for trajectories larger than memory. A ValueError
    when the set is not complete (``allow_partial=True``: the chunks the index lists)."""
    path, index, _ = _open_index(folder, allow_partial)
    for entry in index["chunks"]:
        with np.load(path / entry["file"]) as data:
            yield {k: data[k] for k in data.files}


def read_trajectory(folder: str | os.PathLike, *, allow_partial: bool = False) -> Trajectory:
    """Load the streamed trajectory in ``folder`` (written by ``simulate(...,
    trajectory_dir=folder)``) back into memory. A ValueError when its manifest does not say
    complete or a file differs from it; ``allow_partial=True`` reads the chunks an
    interrupted, failed or killed run wrote (``complete`` is then False)."""
    path, index, check = _open_index(folder, allow_partial)
    n, d = int(index["n_particles"]), int(index["dim"])
    parts = list(iter_trajectory(path, allow_partial=True))
    if parts:
        cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    else:
        cat = {"t": np.zeros(0), "x": np.zeros((0, n, d)), "v": np.zeros((0, n, d))}
        cat.update({k: np.zeros(0) for k in LEDGER})
    return Trajectory(
        cat["t"],
        cat["x"],
        cat["v"],
        energy_columns(*(cat[k] for k in LEDGER)),
        check.complete,
        check.status,
        check.reason,
        index.get("names"),
        list(check.problems),
    )
