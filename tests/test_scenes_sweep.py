"""Sweep runner (in-process, process pool, guarded Dask), result files, `fode run`, report."""

import csv
import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from fode.scenes.paper import fig7_point
from fode.scenes.sweep import make_executor, run_sweep, write_results

DATA = Path(__file__).resolve().parents[1] / "fode" / "scenes" / "data"
TASKS = [{"law": "event-driven", "n_particles": n} for n in (1, 2, 3)] + [
    {"law": "walton-braun", "n_particles": 2, "steps_per_contact": 20}
]


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]


def test_same_rows_in_process_pool_and_any_executor():
    serial = run_sweep(fig7_point, TASKS, workers=1, progress=False)
    pooled = run_sweep(fig7_point, TASKS, workers=2, progress=False)
    with ThreadPoolExecutor(2) as ex:
        threaded = run_sweep(fig7_point, TASKS, executor=ex, progress=False)
    assert _strip(serial) == _strip(pooled) == _strip(threaded)
    assert [r["n_particles"] for r in serial] == [1, 2, 3, 2]  # task order kept
    assert serial[0]["energy_ratio"] == pytest.approx(0.949**2, rel=1e-14)


def test_dask_scheduler_without_dask_is_a_clear_error():
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        with pytest.raises(RuntimeError, match=r"pip install 'fode\[dask\]'"):
            with make_executor(scheduler="tcp://127.0.0.1:1"):
                pass
    else:  # pragma: no cover
        pytest.skip("dask.distributed is installed")
    with pytest.raises(ValueError, match="workers"):
        with make_executor(workers=0):
            pass


def test_write_results_csv_and_json(tmp_path):
    rows = [{"a": 1, "b": 0.5, "c": [1, 2]}, {"a": 2, "b": float("inf")}]
    csv_path, json_path = write_results(rows, tmp_path, "res", meta={"note": "m/2"})
    with csv_path.open() as fh:
        got = list(csv.DictReader(fh))
    assert got[0] == {"a": "1", "b": "0.5"} and got[1]["b"] == "inf"
    data = json.loads(json_path.read_text())
    assert data["meta"] == {"note": "m/2"} and data["rows"][0]["c"] == [1, 2]


def test_fode_run_cli(tmp_path, capsys):
    from fode.cli import main

    out = tmp_path / "out"
    rc = main(
        [
            "run",
            str(DATA / "fig7_column.toml"),
            "--t-end",
            "0.002",
            "--out",
            str(out),
            "--plot",
            str(tmp_path / "p.png"),
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0 and "column0-plates[0]" in text and "energy-balance residual" in text
    assert (out / "fig7_column.json").exists() and (out / "fig7_column_contacts.csv").exists()
    assert (tmp_path / "p.png").stat().st_size > 1000
    rc = main(["run", str(DATA / "fig7_column.toml"), "--t-end", "0.002", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert rc == 0 and data["summary"]["n_contacts"] >= 10


def test_fode_run_cli_errors(tmp_path, capsys):
    from fode.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("[[particles]]\nposition = [0.0]\n")
    assert main(["run", str(bad), "--t-end", "1"]) == 2
    assert "particles[0]: missing key(s)" in capsys.readouterr().err
    assert main(["run", str(DATA / "fig7_column.toml"), "--sweep", "alpha=0.1"]) == 2
    assert "needs fractional laws" in capsys.readouterr().err


def test_report_section_quick(tmp_path):
    from fode.reproduce.scenes import report_section

    md = report_section(tmp_path, quick=True)
    for name in (
        "fig3_stack.png",
        "fig4_stack_touching.png",
        "fig5_switching.png",
        "fig6_planar.png",
        "fig7_energy_ratio.png",
        "fig7_energy_ratio.csv",
    ):
        assert (tmp_path / name).stat().st_size > 0
        if name.endswith(".png"):
            assert f"]({name})" in md
    assert "b = " in md and "m/2 for two beads" in md
    # Figs. 3/4: the note on the highest order is said once, with the numbers of both gaps in it
    assert md.count("springpot's creep") == 1 and md.count("Outside the model's range") <= 1
    assert md.count("At alpha = 0.9 ") == 1 and "l_j = 5e-4 m: " in md and "l_j = 0 m: " in md


def test_sweep_on_a_dask_scheduler_when_dask_is_installed():
    distributed = pytest.importorskip("distributed")
    from fode.scenes.sweep import run_sweep

    # an in-process cluster: scheduler and worker in this process, no network beyond it
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        tasks = [{"x": float(x)} for x in range(5)]
        rows = run_sweep(_square, tasks, scheduler=cluster.scheduler_address, progress=False)
    assert [r["y"] for r in rows] == [x * x for x in range(5)]


def _square(x: float) -> dict:
    return {"y": x * x}


def test_matching_order_from_a_guess_brackets_and_stops_at_the_bound(monkeypatch):
    # a stand-in for the column (ratio 1 - alpha, monotone like the real one): the bracket
    # search from a guess must find the match when it lies far from the guess, and stop with
    # a ValueError (never loop) when the target needs an order above the upper bound
    from fode.scenes import paper

    calls = []

    def fake_point(law, n, alpha=None, **kw):
        calls.append(alpha)
        return {"final": True, "energy_ratio": 1.0 - alpha, "finality": "settled"}

    monkeypatch.setattr(paper, "fig7_point", fake_point)
    a = paper.matching_order(5, 1.0 - 0.3, guess=0.05, xtol=1e-8)
    assert a == pytest.approx(0.3, abs=1e-7)
    calls.clear()
    with pytest.raises(ValueError, match="not between"):
        paper.matching_order(5, 1.0 - 0.7, guess=0.39)
    assert len(calls) <= 4
