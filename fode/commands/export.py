"""``fode export lammps SCENE``: write a scene as a LAMMPS input (the DEM cross-check).

Writes ``<stem>.in`` and ``<stem>.data`` into ``--out`` (default: the current folder) with
:func:`fode.scenes.lammps.export_lammps`: the same linear spring-dashpot laws, the same step
``h`` and end time as ``fode run`` would use (the file's ``[simulation]``, or ``--h`` and
``--t-end``). A scene LAMMPS cannot represent (a fractional, Walton-Braun or Kuwabara-Kono
law, ``release = "force"``, an oblique plate) is an error naming it (exit status 2).
"""

from __future__ import annotations

import argparse
import sys

HELP = "write a scene as a LAMMPS input (linear spring-dashpot scenes; the DEM cross-check)"
FORMATS = ("lammps",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("format", choices=FORMATS, help="the engine to write for")
    parser.add_argument("scene", help="scene file (TOML), or the name of a shipped scene (fode run --list)")
    parser.add_argument("--out", default=".", help="folder for <stem>.in and <stem>.data (default: .)")
    parser.add_argument("--t-end", type=float, default=None, help="end time [s] (default: the file's t_end)")
    parser.add_argument(
        "--h", type=float, default=None, help="step [s] (default: the file's h, or fode's default)"
    )


def run(args: argparse.Namespace) -> int:
    from fode.commands.run_scene import resolve_scene
    from fode.outputs import announce, check_output_dir
    from fode.scenes.lammps import export_lammps
    from fode.scenes.toml_io import load_scene_file

    try:
        path = resolve_scene(args.scene)
        scene, _ = load_scene_file(path)
        out = check_output_dir(args.out, "--out")
        out.mkdir(parents=True, exist_ok=True)
        written = export_lammps(scene, out / f"{path.stem}.in", t_end=args.t_end, h=args.h)
    except ValueError as exc:
        print(f"fode export: error: {exc}", file=sys.stderr)
        return 2
    announce("fode export", written)
    return 0
