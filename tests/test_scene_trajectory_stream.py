"""Streamed trajectories (``simulate(..., trajectory_dir=PATH)``, :mod:`fode.scenes.recording`):
the chunks on disk hold exactly the states an in-memory run keeps, the manifest says complete
only for a run that ended as asked, and the recorder holds at most one chunk."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_scene_recording import T_END, _scene

import fode.scenes.recording as recording
from fode.outputs import check_manifest
from fode.scenes import simulate
from fode.scenes.recording import Recorder, TrajectoryWriter, iter_trajectory, read_trajectory

N_BEADS = 30  # the beads of _scene(), 1-D
ROW_BYTES = 2 * N_BEADS * 1 * 8  # x and v of one kept state


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of 40 kept states, so that a 3 ms run writes several."""
    monkeypatch.setattr(recording, "CHUNK_BYTES", 40 * ROW_BYTES)


@pytest.mark.parametrize("events", ["global", "local"])
def test_streamed_trajectory_equals_the_in_memory_one(tmp_path, small_chunks, events):
    full = simulate(_scene(), T_END, record_every=7, events=events)
    res = simulate(_scene(), T_END, record_every=7, events=events, trajectory_dir=tmp_path / "traj")
    assert res.status == 0 and res.extra["trajectory_dir"] == str(tmp_path / "traj")
    # the result keeps the ledger of every kept state and the last state only
    assert np.array_equal(res.t, full.t) and res.x.shape == (1, N_BEADS, 1)
    assert np.array_equal(res.x[0], full.x[-1]) and np.array_equal(res.v[0], full.v[-1])
    assert all(np.array_equal(res.energies[k], full.energies[k]) for k in full.energies)
    tr = read_trajectory(tmp_path / "traj")
    assert tr.complete and tr.status == "complete" and "reached t_end" in tr.reason
    assert np.array_equal(tr.t, full.t)
    assert np.array_equal(tr.x, full.x) and np.array_equal(tr.v, full.v)
    assert all(np.array_equal(tr.energies[k], full.energies[k]) for k in full.energies)
    # several chunks of at most 40 rows, listed in order by the index
    index = json.loads((tmp_path / "traj" / "trajectory.json").read_text())
    rows = [c["rows"] for c in index["chunks"]]
    assert len(rows) == -(-len(full.t) // 40) >= 4 and max(rows) == 40 and sum(rows) == len(full.t)
    assert [c["t_first"] for c in index["chunks"]] == sorted(c["t_first"] for c in index["chunks"])
    chunks = list(iter_trajectory(tmp_path / "traj"))
    assert [c["t"].size for c in chunks] == rows
    # the manifest lists every chunk and the index, with sizes and hashes that check
    check = check_manifest(tmp_path / "traj" / "trajectory.manifest.json")
    assert check.complete and len(check.files) == len(rows) + 1


def test_a_failed_run_leaves_a_partial_stream_that_reads_only_when_asked(tmp_path, small_chunks):
    res = simulate(
        _scene(), T_END, record_every=1, max_steps=300, max_work=None, trajectory_dir=tmp_path / "traj"
    )
    assert res.status == -1 and "max_steps" in res.message
    with pytest.raises(ValueError, match="not complete.*allow_partial=True"):
        read_trajectory(tmp_path / "traj")
    tr = read_trajectory(tmp_path / "traj", allow_partial=True)
    assert not tr.complete and tr.status == "failed" and "max_steps" in tr.reason
    assert len(tr.t) == len(res.t) == 301 and np.array_equal(tr.x[-1], res.x[0])


def test_an_exception_during_the_run_marks_the_stream_failed(tmp_path, small_chunks):
    def boom(t, x, v, n_active):
        if t > 1e-3:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        simulate(_scene(), T_END, stop_when=boom, trajectory_dir=tmp_path / "traj")
    check = check_manifest(tmp_path / "traj" / "trajectory.manifest.json")
    assert not check.complete and check.status == "failed" and "stop here" in check.reason
    tr = read_trajectory(tmp_path / "traj", allow_partial=True)
    # whole chunks written before the exception, none cut: a multiple of 40 rows, t <= 1e-3 (+ one step)
    assert len(tr.t) > 0 and len(tr.t) % 40 == 0 and tr.t[-1] <= 1e-3 + 1e-5


def test_a_new_stream_replaces_an_earlier_one_in_the_same_folder(tmp_path, small_chunks):
    simulate(_scene(), T_END, record_every=1, trajectory_dir=tmp_path / "traj")
    many = len(list((tmp_path / "traj").glob("states_*.npz")))
    simulate(_scene(), T_END / 3, record_every=1, trajectory_dir=tmp_path / "traj")
    few = len(list((tmp_path / "traj").glob("states_*.npz")))
    assert few < many
    tr = read_trajectory(tmp_path / "traj")
    assert tr.complete and tr.t[-1] == pytest.approx(T_END / 3, rel=1e-12)


def test_the_recorder_holds_one_chunk_buffer(tmp_path):
    class NoContacts:
        n = 0

    n, d, chunk_rows = 5, 3, 8
    writer = TrajectoryWriter(tmp_path / "traj", n, d, chunk_bytes=chunk_rows * 2 * n * d * 8)
    rec = Recorder(np.ones(n), np.array([0.0, 0.0, -9.81]), writer)
    x = np.zeros((n, d))
    held = []
    for k in range(100):
        x[:, 2] = k  # height k: gravity energy 9.81 k per bead
        rec.record(0.1 * k, x, np.full((n, d), float(k)), np.zeros(0), np.zeros(0), NoContacts())
        held.append(rec.buffered)
    assert max(held) == chunk_rows and rec._bx.shape == (chunk_rows, n, d)  # one buffer, reused
    t, xs, _, E = rec.arrays()
    writer.finish(0, "done")
    assert xs.shape == (1, n, d) and np.allclose(E["gravity"], 9.81 * n * np.arange(100))
    tr = read_trajectory(tmp_path / "traj")
    assert np.array_equal(tr.t, t) and np.array_equal(tr.x[:, 0, 2], np.arange(100.0))
    assert np.allclose(tr.energies["kinetic"], 0.5 * n * d * np.arange(100.0) ** 2)


def test_bad_trajectory_dir_is_refused(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="trajectory_dir"):
        simulate(_scene(), T_END, trajectory_dir=tmp_path / "file")
    with pytest.raises(ValueError, match="no streamed trajectory"):
        read_trajectory(tmp_path)


def test_fode_run_stream_writes_the_trajectory_folder_instead_of_the_csv(tmp_path, capsys):
    from pathlib import Path

    from fode.cli import main

    root = Path(__file__).resolve().parents[1]
    scene = (root / "fode/scenes/data/fig5_switching.toml").read_text()
    path = tmp_path / "f.toml"
    path.write_text(scene.replace("t_end = 0.12", "t_end = 0.02\nrecord_every = 3"))
    argv = ["run", str(path), "--no-progress", "--json"]
    assert main([*argv, "--out", str(tmp_path / "csv")]) == 0
    capsys.readouterr()
    assert main([*argv, "--out", str(tmp_path / "npz"), "--stream"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert not (tmp_path / "npz" / "f_trajectories.csv").exists()
    tr = read_trajectory(tmp_path / "npz" / "f_trajectory")
    assert tr.names == ["bead1", "bead2", "bead3"]
    assert tr.x[-1, :, 0].tolist() == [p[0] for p in data["final_positions"]]
    # the same rows as the CSV of the run without --stream (repr of floats: exact)
    table = (tmp_path / "csv" / "f_trajectories.csv").read_text().splitlines()[1:]
    assert len(table) == len(tr.t)
    assert [float(v) for v in table[-2].split(",")] == [tr.t[-2], *np.ravel(np.c_[tr.x[-2], tr.v[-2]])]
    run_manifest = check_manifest(tmp_path / "npz" / "f.manifest.json")
    assert run_manifest.complete and tmp_path / "npz" / "f_trajectory" / "trajectory.manifest.json" in (
        run_manifest.files
    )


def test_fode_run_stream_needs_out(capsys):
    from fode.cli import main

    assert main(["run", "fig5_switching", "--stream", "--no-progress"]) == 2
    assert "--stream needs --out" in capsys.readouterr().err


# --------------------------------------------------------------------------- a streamed result
TRAJECTORY_KEYS = ("t", "x", "v", "energies", "final_positions", "final_velocities")


@pytest.mark.parametrize("events", ["global", "local"])
def test_a_streamed_result_as_dict_with_trajectories_reads_the_stream_back(tmp_path, small_chunks, events):
    full = simulate(_scene(), T_END, record_every=7, events=events)
    res = simulate(_scene(), T_END, record_every=7, events=events, trajectory_dir=tmp_path / "traj")
    assert res.trajectory_dir == str(tmp_path / "traj") and res.streamed and not full.streamed
    assert full.trajectory_dir is None and full.with_trajectory() is full
    got, want = res.as_dict(trajectories=True), full.as_dict(trajectories=True)
    assert got["trajectory_dir"] == str(tmp_path / "traj") and "trajectory_dir" not in want
    assert len(got["x"]) == len(got["t"]) == len(full.t) > 40  # every kept row, several chunks
    assert all(got[k] == want[k] for k in TRAJECTORY_KEYS)
    # without trajectories: the final state, no read-back needed
    assert res.as_dict()["final_positions"] == want["final_positions"] and "x" not in res.as_dict()
    back = res.with_trajectory()
    assert back.x.shape == full.x.shape and not back.streamed and back.with_trajectory() is back
    assert res.x.shape == (1, N_BEADS, 1)  # (the result itself is left as it was)


def test_a_streamed_failed_run_reads_back_what_it_kept(tmp_path, small_chunks):
    kw = {"record_every": 1, "max_steps": 300, "max_work": None}
    full = simulate(_scene(), T_END, **kw)
    res = simulate(_scene(), T_END, **kw, trajectory_dir=tmp_path / "traj")
    assert res.status == full.status == -1 and res.streamed
    got = res.as_dict(trajectories=True)
    assert len(got["t"]) == 301 and got["x"] == full.x.tolist() and got["v"] == full.v.tolist()


def test_a_streamed_result_refuses_a_folder_that_no_longer_holds_its_states(tmp_path, small_chunks):
    import shutil

    res = simulate(_scene(), T_END, record_every=7, trajectory_dir=tmp_path / "traj")
    simulate(_scene(), T_END / 3, record_every=7, trajectory_dir=tmp_path / "traj")  # same folder
    with pytest.raises(ValueError, match=r"trajectory_dir .*traj no longer holds this run's states"):
        res.as_dict(trajectories=True)
    shutil.rmtree(tmp_path / "traj")
    with pytest.raises(ValueError, match=r"cannot be read back from trajectory_dir .*no streamed trajectory"):
        res.with_trajectory()


def test_plot_scene_of_a_streamed_result_equals_the_in_memory_plot(tmp_path, small_chunks):
    pytest.importorskip("matplotlib")
    from fode.scenes.plot import plot_scene

    full = simulate(_scene(), T_END, record_every=7)
    res = simulate(_scene(), T_END, record_every=7, trajectory_dir=tmp_path / "traj")
    plot_scene(full, tmp_path / "full.png")
    plot_scene(res, tmp_path / "streamed.png")
    # the same picture, byte for byte (a plot of the last state only would differ)
    assert (tmp_path / "streamed.png").read_bytes() == (tmp_path / "full.png").read_bytes()
    later = simulate(_scene(), T_END / 3, record_every=7, trajectory_dir=tmp_path / "traj")
    assert later.status == 0
    with pytest.raises(ValueError, match="no longer holds this run's states"):
        plot_scene(res, tmp_path / "stale.png")
    assert not (tmp_path / "stale.png").exists()
