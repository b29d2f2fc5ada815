"""fode.solvers.kernels.jit.cache_key: compiled kernels are not loaded stale from numba's cache.

numba's on-disk cache checks only a kernel's own source file. A kernel whose code comes from
other files too (the kernels it calls, inlined or not; the constants it reads) carries a digest
of them in its compiled name, so an edit there compiles it anew. Checked on kernels written to a
temporary folder (the key, and with numba two processes with an edit between them) and on the
package's own kernels whose callees live in other files (their imports, read from the source).
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from fode.solvers.kernels import jit, numba_enabled

INNER = """
from fode.solvers.kernels.jit import Kernel, signature

SCALE = 2.0


def inner(x):
    return SCALE * x


inner_kernel = Kernel(inner, signature("f8", "f8"), inline=True)
"""

OUTER = """
from fode.solvers.kernels.jit import Kernel, signature
from {inner} import inner


def outer(x):
    return inner(x) + 1.0


outer_kernel = Kernel(outer, signature("f8", "f8"))
"""


def _write(folder: Path, tag: str) -> tuple[Path, Path, str, str]:
    inner, outer = f"inner_{tag}", f"outer_{tag}"
    (folder / f"{inner}.py").write_text(textwrap.dedent(INNER))
    (folder / f"{outer}.py").write_text(textwrap.dedent(OUTER.format(inner=inner)))
    return folder / f"{inner}.py", folder / f"{outer}.py", inner, outer


def test_key_follows_the_callees_files_and_constants(tmp_path, monkeypatch):
    """The key of a kernel that calls a kernel of another file changes when that file's text
    changes (a comment is enough) and when a constant it reads changes, and not when only its
    own file changes (numba checks that one itself)."""
    inner_path, outer_path, inner, outer = _write(tmp_path, "key")
    monkeypatch.syspath_prepend(str(tmp_path))
    inner_mod, outer_mod = importlib.import_module(inner), importlib.import_module(outer)
    kernel = outer_mod.outer_kernel
    assert jit.dependency_files(kernel) == [str(inner_path)]
    assert kernel.callees() == {"inner": inner_mod.inner_kernel}
    before = jit.cache_key(kernel)
    assert jit.cache_key(kernel) == before  # (stable)
    inner_path.write_text(inner_path.read_text() + "# an edit\n")
    edited = jit.cache_key(kernel)
    assert edited != before
    outer_path.write_text(outer_path.read_text() + "# an edit\n")
    assert jit.cache_key(kernel) == edited
    monkeypatch.setattr(inner_mod, "SCALE", 3.0)
    assert jit.cache_key(kernel) != edited
    assert jit.cache_key(inner_mod.inner_kernel) != jit.cache_key(kernel)


def _kernels() -> dict[str, jit.Kernel]:
    for name in (
        "adaptive_scalar",
        "adaptive_small",
        "flmm",
        "implicit",
        "levels",
        "pece",
        "pirect",
        "pitrap",
    ):
        importlib.import_module(f"fode.solvers.kernels.{name}")
    importlib.import_module("fode.scenes.local_kernel")
    return {f"{Path(py.__code__.co_filename).name}:{py.__qualname__}": k for py, k in jit._KERNELS.items()}


@pytest.mark.parametrize(
    ("kernel", "files"),
    [
        ("implicit.py:_pitrap_scalar_steps", {"flmm.py", "levels.py", "pitrap.py"}),
        ("implicit.py:_flmm_system_steps", {"flmm.py", "levels.py", "pitrap.py"}),
        ("pitrap.py:_pitrap_stage", {"flmm.py", "levels.py"}),
        ("pece.py:_pece_system_steps", {"levels.py"}),
        ("pirect.py:_pirect_steps", {"levels.py", "pece.py"}),
        ("adaptive_scalar.py:_scalar_steps", {"adaptive_small.py", "soe.py", "starting_correction.py"}),
        ("adaptive_small.py:_steps", {"control.py", "soe.py"}),
    ],
)
def test_package_kernels_are_keyed_by_their_callees_files(kernel, files):
    """The package's kernels that call kernels of other files (as their imports say) are keyed
    by those files."""
    found = _kernels()[kernel]
    assert {Path(f).name for f in jit.dependency_files(found)} == files


def test_one_file_kernels_have_no_other_files():
    """The scene engine's quiet-step kernel calls kernels of its own file only (numba's own check
    covers it; its key still carries its constants)."""
    kernels = _kernels()
    for name in ("local_kernel.py:_quiet_steps",):
        assert jit.dependency_files(kernels[name]) == []


@pytest.mark.skipif(not numba_enabled(), reason="numba not installed (the fast extra)")
def test_an_edited_sub_kernel_is_compiled_anew(tmp_path):
    """Two processes with numba's on-disk cache, the sub-kernel's file edited between them: the
    second computes with the edited sub-kernel (without the key it loaded the first's compiled
    code from the cache, whose own file had not changed)."""
    inner_path, _, _, outer = _write(tmp_path, "cache")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path)}
    env.pop("FODE_NO_NUMBA", None)
    code = f"import {outer}; print({outer}.outer_kernel(1.0))"

    def run() -> str:
        done = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        return done.stdout.strip()

    assert run() == "3.0"
    assert any((tmp_path / "cache").rglob("*.nbi"))  # (the first process cached it)
    inner_path.write_text(inner_path.read_text().replace("SCALE = 2.0", "SCALE = 5.0"))
    assert run() == "6.0"
