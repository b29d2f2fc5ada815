"""fode.scenes: multiparticle scenes (equation 1 of the paper; central contacts, no rotation).

* :mod:`~fode.scenes.model`: :class:`Particle`, :class:`Plate`, :class:`Scene` (validated),
  order rules :class:`StepOrder`, :class:`PowerLawOrder` for variable-order fractional laws;
* :mod:`~fode.scenes.toml_io`: :func:`read_scene` / :func:`scene_from_dict` (TOML files);
* :mod:`~fode.scenes.settings`: :class:`~fode.scenes.settings.SimulationSettings`, a scene
  file's ``[simulation]`` table (``scene.settings``, used by :func:`simulate`);
* :mod:`~fode.scenes.work_estimate`: the work of a run, estimated before it starts;
* :mod:`~fode.scenes.neighbours`: sorted (1-D) and k-d tree (2-D/3-D) neighbour search;
* :mod:`~fode.scenes.simulate`: :func:`simulate` -> :class:`SceneResult` on
  :class:`fode.CaputoStepper`, every contact onset/release a located event;
* :mod:`~fode.scenes.event_driven`: :func:`event_driven_column`, the hard-sphere reference;
* :mod:`~fode.scenes.paper`: the scenes of the paper's Figs. 3-7;
* :mod:`~fode.scenes.sweep`: parameter studies on any ``concurrent.futures.Executor``;
* :mod:`~fode.scenes.packing`: :func:`~fode.scenes.packing.packing`, seeded random packings (lattice or poured) of
  beads in a box with a floor and walls, 2-D and 3-D;
* :mod:`~fode.scenes.toml_write`: :func:`write_scene` writes a scene as a file ``fode run`` reads.
"""

from __future__ import annotations

from fode.scenes.event_driven import EventDrivenResult, binary_collision, event_driven_column
from fode.scenes.model import Particle, Plate, PowerLawOrder, Scene, StepOrder
from fode.scenes.neighbours import particle_pairs, plate_pairs
from fode.scenes.simulate import ContactInterval, SceneEvent, SceneResult, simulate

__all__ = [
    "Particle",
    "Plate",
    "Scene",
    "StepOrder",
    "PowerLawOrder",
    "particle_pairs",
    "plate_pairs",
    "simulate",
    "SceneResult",
    "ContactInterval",
    "SceneEvent",
    "event_driven_column",
    "EventDrivenResult",
    "binary_collision",
    "read_scene",
    "scene_from_dict",
    "run_sweep",
    "write_scene",
]


def __getattr__(name: str):
    if name in ("read_scene", "scene_from_dict"):
        from fode.scenes import toml_io

        return getattr(toml_io, name)
    if name == "run_sweep":
        from fode.scenes.sweep import run_sweep

        return run_sweep
    if name == "write_scene":
        from fode.scenes.toml_write import write_scene

        return write_scene
    raise AttributeError(f"module 'fode.scenes' has no attribute {name!r}")
