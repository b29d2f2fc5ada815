"""CaputoMemory.remove_columns: the last columns fill the removed ones' places, and every kept
column keeps its own history (its known part equals that of a memory that only ever held the
kept columns)."""

from __future__ import annotations

import numpy as np
import pytest

from fode.solvers.history.memory import CaputoMemory


def _run(mem: CaputoMemory, F: np.ndarray, h: float, cols: np.ndarray) -> None:
    for f in F:
        mem.push(h, f[cols])


@pytest.mark.parametrize("history", ["soe", "direct"])
def test_removed_columns_leave_the_others_unchanged(history):
    rng = np.random.default_rng(3)
    n, h = 12, 1e-3
    orders = np.where(np.arange(n) % 3 == 0, 0.7, 0.4)  # two orders, mixed
    F1, F2 = rng.normal(size=(150, n)), rng.normal(size=(60, n))
    gone = np.array([1, 4, 5, 10])
    kept = np.setdiff1d(np.arange(n), gone)
    full = CaputoMemory(history, 1e-10, None, 1e3)
    ref = CaputoMemory(history, 1e-10, None, 1e3)
    for mem, cols in ((full, np.arange(n)), (ref, kept)):
        mem.start(np.zeros(0))
        mem.add_columns(np.zeros(cols.size), orders[cols])
        _run(mem, F1, h, cols)
    src, dst = full.remove_columns(gone)
    assert full.ncols == kept.size
    assert set(dst.tolist()) <= set(gone.tolist()) and set(src.tolist()) <= set(kept.tolist())
    where = np.arange(n)  # the new index of each old column
    where[src] = dst
    # the known part of each kept column, now and after further steps
    for F in (None, F2):
        if F is not None:
            f_full = np.zeros((F.shape[0], full.ncols))
            f_full[:, where[kept]] = F[:, kept]
            for f in f_full:
                full.push(h, f)
            _run(ref, F, h, kept)
        got = full.known(h)[0][where[kept]]
        want = ref.known(h)[0]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    assert np.array_equal(np.sort(where[kept]), np.arange(kept.size))


def test_removing_every_column_empties_the_memory():
    mem = CaputoMemory("soe", 1e-10, None, 1e3)
    mem.start(np.zeros(0))
    mem.add_columns(np.zeros(3), np.full(3, 0.5))
    for _ in range(100):
        mem.push(1e-3, np.ones(3))
    src, dst = mem.remove_columns(np.arange(3))
    assert mem.ncols == 0 and src.size == 0 and dst.size == 0
