"""Two source trees' ``fode`` in ONE process, for benchmarks that time a base tree against the
working tree in turns (the VM's drift then hits both alike).

Each :class:`SourceTree` keeps its own ``fode`` modules; :meth:`SourceTree.use` swaps them into
``sys.modules`` (and its root onto ``sys.path``) before a call, so the lazy imports inside the
package resolve to the tree being timed, and :meth:`SourceTree.keep` stores them after it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from collections.abc import Mapping

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def drop_fode() -> None:
    """Forget every imported ``fode`` module."""
    for name in [k for k in sys.modules if k == "fode" or k.startswith("fode.")]:
        del sys.modules[name]


class SourceTree:
    """One source tree's ``fode``, importable again and again in this process."""

    def __init__(self, root: str) -> None:
        self.root = root
        self.modules: dict = {}

    def use(self) -> None:
        """Put this tree's modules (and its root on ``sys.path``) in place."""
        drop_fode()
        sys.modules.update(self.modules)
        sys.path[:] = [p for p in sys.path if p not in (ROOT, self.root)]
        sys.path.insert(0, self.root)

    def keep(self) -> None:
        """Store the ``fode`` modules imported since :meth:`use`."""
        self.modules = {k: v for k, v in sys.modules.items() if k == "fode" or k.startswith("fode.")}


def base_tree(base: str | None, base_dir: str | None) -> str:
    """``base_dir``, or a fresh extraction of ``git archive base`` of this repository."""
    if base_dir is not None:
        return base_dir
    if base is None:
        sys.exit("give --base COMMIT or --base-dir DIR")
    target = tempfile.mkdtemp(prefix="fode-base-")
    archive = subprocess.run(["git", "-C", ROOT, "archive", base], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", target], input=archive.stdout, check=True)
    return target


def check_imported(trees: Mapping[str, SourceTree]) -> None:
    """Exit unless each tree imports its own package (not the installed one)."""
    for code, tree in trees.items():
        tree.use()
        where = os.path.dirname(os.path.dirname(os.path.abspath(sys.modules["fode"].__file__ or "")))
        if os.path.realpath(where) != os.path.realpath(tree.root):
            sys.exit(f"{code}: imported fode from {where}, not from {tree.root}")
