"""fode.solvers.history.lattice_table: one table of the absorb factors of every lattice step.

References: ``e^(-z)``, ``phi1(z) = (1 - e^(-z))/z`` and ``phi2(z) = (z - 1 + e^(-z))/z^2`` of
the exact product ``z = e^(K q)`` in mpmath at 80 digits. The table's bookkeeping (whole aligned
blocks, values independent of the order of filling) is checked directly, and the adaptive runs
are checked to compute the SOE factors (``absorb_factors``) only for off-lattice intervals and
to call the compiled loop again for no lattice step.
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
from conftest import spy_adaptive_loop

import fode
import fode.solvers.adaptive as adaptive
import fode.solvers.kernels.adaptive_scalar as ksc
import fode.solvers.kernels.adaptive_small as kad
from fode.solvers.history.lattice_table import BLOCK, LatticeTable
from fode.solvers.history.soe import soe_nodes

KERNEL = soe_nodes(1e-6, 1.0, 1e-12)
Q = KERNEL.du / 8


def _reference(K: int, h: float) -> tuple[float, float, float]:
    """``(E, A0, A1)`` of ``z = e^(K q)`` (``h`` the step's float length), at 80 digits: phi2's
    numerator cancels to z^2 / 2 for the smallest z, about 1e-19."""
    with mp.workdps(80):
        z = mp.exp(K * mp.mpf(Q))
        e = mp.exp(-z)
        phi1 = -mp.expm1(-z) / z
        phi2 = (z - 1 + e) / z**2
        return float(e), float(h * (phi1 - phi2)), float(h * phi2)


@pytest.mark.parametrize("j", [-360, -201, -37, 0, 5])
def test_factors_against_mpmath(j):
    """Every node of the steps from min_lag to the span (and the series branch, z < 1e-3, at
    the small ones): E to a relative 1e-14 (1 + z) (the rounding of z), A0, A1 likewise (A0 is
    h (phi1 - phi2), which cancels like 1/z), plus the formulas' own errors on both sides of
    the series branch."""
    table = LatticeTable(Q, 8)
    h = math.exp(j * Q)
    E, A = table.factors(KERNEL.k_lo, KERNEL.size, j)
    A0, A1 = A.T
    assert E[0] == 1.0 and A0[0] == A1[0] == 0.5 * h  # the tail, lam = 0
    for i in range(1, KERNEL.size):
        K = 8 * (KERNEL.k_lo + i - 1) + j
        z = math.exp(K * Q)
        e, a0, a1 = _reference(K, h)
        tol = 1e-14 * (1.0 + z)
        assert abs(E[i] - e) <= tol * e + 1e-300, (i, z)
        # z - (1 - e^-z) cancels to z^2 / 2 just above the series branch (eps / z relative); the
        # series below it stops at z^3 (z^4 / 120 of phi1, against phi1 - phi2 ~ 1/2)
        tol += 1e-15 / z if z >= 1e-3 else z**4 / 50
        assert abs(A0[i] - a0) <= tol * a0, (i, z)
        assert abs(A1[i] - a1) <= tol * a1, (i, z)


def test_values_do_not_depend_on_the_fill_order():
    """Blocks filled near, far below and far above, one at a time, equal one fill of the whole
    range bit for bit (each block is the same numpy computation)."""
    parts = LatticeTable(Q, 8)
    for lo, hi in ((0, 10), (-300, -290), (200, 210)):
        parts.cover(lo, hi)
    whole = LatticeTable(Q, 8)
    whole.cover(-300, 210)
    assert parts.c0 == whole.c0 and np.array_equal(parts.phi, whole.phi)


def test_cover_adds_whole_aligned_blocks():
    table = LatticeTable(Q, 8)
    assert table.cover(5, BLOCK + 6)
    assert (table.c0, table.phi.shape) == (0, (3, 8, 2 * BLOCK))
    held = table.phi
    assert not table.cover(1, 2) and table.phi is held
    assert table.cover(-1, 0)
    assert (table.c0, table.phi.shape[2]) == (-BLOCK, 3 * BLOCK)
    assert np.array_equal(table.phi[:, :, BLOCK:], held)


@pytest.mark.parametrize(("q", "split", "name"), [(0.0, 8, "q"), (math.nan, 8, "q"), (0.1, 0, "split")])
def test_bad_arguments_are_named(q, split, name):
    with pytest.raises(ValueError, match=name):
        LatticeTable(q, split)


def relax(t, y):  # D^a y = -y
    out = np.empty(1)
    out[0] = -y[0]
    return out


def forced(t, y):  # a two-component system (the small loop)
    out = np.empty(2)
    out[0] = -y[0] + 0.5 * y[1]
    out[1] = -y[1] + math.sin(2.0 * t)
    return out


@pytest.mark.parametrize(
    ("module", "factory", "fun", "y0"),
    [(ksc, "scalar_pece_loop", relax, [1.0]), (kad, "small_pece_loop", forced, [1.0, 0.5])],
)
@pytest.mark.parametrize("t_eval", [None, [0.25, 0.5, 1.0]])
def test_lattice_steps_compute_no_factors(monkeypatch, module, factory, fun, y0, t_eval):
    """A run's lattice steps read the table: ``absorb_factors`` runs once for each of its
    off-lattice intervals (the landings; their attempt, commit and the loop's row share it),
    where before every new lattice index computed them (229 calls in 4601 steps on D^0.5 y = -y),
    and the loop (its source as Python) is never called again for a missing row."""
    calls: list[float] = []
    real = adaptive.absorb_factors
    monkeypatch.setattr(adaptive, "absorb_factors", lambda lam, h: calls.append(h) or real(lam, h))
    covers: list[int] = []
    cover = kad.SmallPeceLoop._cover
    monkeypatch.setattr(kad.SmallPeceLoop, "_cover", lambda self, eng: covers.append(1) or cover(self, eng))
    state = spy_adaptive_loop(monkeypatch, module, factory)
    res = fode.solve(fun, (0.0, 1.0), y0, 0.5, method="pece", rtol=1e-8, atol=1e-9, t_eval=t_eval)
    eng = state["eng"]
    off = int(np.sum(eng.J[: eng.n] == adaptive._OFF_LATTICE))
    assert res.success and state["steps"] > 0.9 * res.nsteps > 1000
    assert 1 <= off <= 4 and len(calls) <= off, (off, len(calls))
    assert not covers


def test_a_run_does_not_depend_on_the_runs_before_it(monkeypatch):
    """The runs of a process share the table of their lattice spacing: a run on a fresh table and
    the same run after runs that grew it elsewhere (a first step far below min_lag, a longer span)
    are the same run bit for bit."""
    from conftest import assert_same_run

    import fode.solvers.history.lattice_table as lt

    plain = {"starting_correction": False}  # (the plain rule, whatever the default)

    def run():
        return fode.solve(relax, (0.0, 1.0), [1.0], 0.5, method="pece", rtol=1e-6, atol=1e-9, **plain)

    monkeypatch.setattr(lt, "_SHARED", {})
    fresh = run()
    (table,) = lt._SHARED.values()
    held = table.phi.shape[2]
    fode.solve(relax, (0.0, 1e4), [1.0], 0.5, method="pece", rtol=1e-6, atol=1e-9, first_step=1e-9, **plain)
    assert len(lt._SHARED) == 1 and table.phi.shape[2] > held
    assert_same_run(run(), fresh)


def _relax_run(a: float = 0.5, method: str = "pece", t_end: float = 1.0, fun=relax, y0=(1.0,)):
    return fode.solve(fun, (0.0, t_end), list(y0), a, method=method, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize(
    ("before", "after"),
    [
        ({"a": 0.5}, {"a": 0.6}),  # the weights of another order
        ({"a": 0.5}, {"a": 0.5, "method": "pi-rect"}),  # another rule's A = [A0 + A1, 0]
        ({"a": 0.5, "method": "pi-rect"}, {"a": 0.5}),
        ({"a": 0.5, "t_end": 2.0}, {"a": 0.5}),  # another kernel (k_lo)
        ({"a": 0.5, "fun": forced, "y0": (1.0, 0.5)}, {"a": 0.6, "fun": forced, "y0": (1.0, 0.5)}),
        ({"a": 1.5, "y0": ((1.0,), (0.0,))}, {"a": 1.6, "y0": ((1.0,), (0.0,))}),  # the halves' factors
    ],
)
def test_shared_rows_are_keyed_by_all_they_derive_from(monkeypatch, before, after):
    """The runs of a process share the rows derived from the table (``E``, ``A``, ``w E`` per
    lattice index, :func:`.lattice_table.shared_rows`): a run after a run of another order, rule
    or kernel over the same lattice indices is the same run bit for bit as on empty rows (with
    the weights or the rule left out of the key it reads the first run's rows; the weights'
    values fix the kernel's nodes too: leaving out them, ``k_lo`` and the size fails the kernel's
    case)."""
    from conftest import assert_same_run

    import fode.solvers.history.lattice_table as lt

    monkeypatch.setattr(lt, "_ROWS", {})
    fresh = _relax_run(**after)
    monkeypatch.setattr(lt, "_ROWS", {})
    _relax_run(**before)
    assert len(lt._ROWS) == 1
    assert_same_run(_relax_run(**after), fresh)
    assert len(lt._ROWS) == 2


def test_a_repeated_run_derives_no_rows(monkeypatch):
    """A second run on the same kernel, orders and rule reads every lattice row the first one
    derived: no call of :meth:`.LatticeTable.factors`, and the same run bit for bit. The rows
    are read only (a run that wrote them would change the runs after it)."""
    from conftest import assert_same_run

    import fode.solvers.history.lattice_table as lt

    monkeypatch.setattr(lt, "_ROWS", {})
    first = _relax_run()
    calls: list[int] = []
    real = lt.LatticeTable.factors
    monkeypatch.setattr(lt.LatticeTable, "factors", lambda self, *a: calls.append(a[2]) or real(self, *a))
    assert_same_run(_relax_run(), first)
    assert not calls
    ((rows, flat, _),) = lt._ROWS.values()
    E, A, wE, _ = next(iter(rows.values()))
    assert not any(x.flags.writeable for x in (E, A, *wE, *flat[next(iter(flat))]))


def test_shared_rows_keeps_at_most_its_bound(monkeypatch):
    import fode.solvers.history.lattice_table as lt

    monkeypatch.setattr(lt, "_ROWS", {})
    first = lt.shared_rows(("key", 0))
    for k in range(1, lt.SHARED_ROW_SETS + 3):
        lt.shared_rows(("key", k))
    assert len(lt._ROWS) == lt.SHARED_ROW_SETS and lt.shared_rows(("key", 0)) is not first


def test_shared_table_keeps_at_most_its_bound(monkeypatch):
    import fode.solvers.history.lattice_table as lt

    monkeypatch.setattr(lt, "_SHARED", {})
    first = lt.shared_table(0.01, 8)
    for k in range(1, lt.SHARED_TABLES + 3):
        lt.shared_table(0.01 * (k + 1), 8)
    assert len(lt._SHARED) == lt.SHARED_TABLES and lt.shared_table(0.01, 8) is not first


def test_threads_asking_for_a_new_table_share_one(monkeypatch):
    """Runs in threads that ask for the same new table at once get one table (made under the
    module's lock): with the construction slowed down, an unlocked ``shared_table`` makes one
    per thread."""
    import threading
    import time

    import fode.solvers.history.lattice_table as lt

    monkeypatch.setattr(lt, "_SHARED", {})
    real = lt.LatticeTable

    class Slow(real):  # type: ignore[misc, valid-type]
        def __init__(self, q, split):
            time.sleep(0.05)
            super().__init__(q, split)

    monkeypatch.setattr(lt, "LatticeTable", Slow)
    got: list = []
    start = threading.Barrier(4)

    def ask():
        start.wait()
        got.append(lt.shared_table(0.02, 8))

    threads = [threading.Thread(target=ask) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(got) == 4 and all(table is got[0] for table in got)
