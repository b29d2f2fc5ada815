"""Outputs that never lie: atomic files, output paths checked before the work, the manifest
written last, interrupted / killed / full-disk runs marked partial, sweeps that keep their good
points, progress bars only on a terminal, every path written printed."""

from __future__ import annotations

import csv
import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fode import outputs
from fode.cli import main
from fode.outputs import (
    OutputPathError,
    OutputSet,
    atomic_write,
    check_manifest,
    check_output_dir,
    check_output_file,
    write_text,
)
from fode.scenes.sweep import SchedulerUnreachable, check_scheduler, run_sweep, validate_points

ROOT = Path(__file__).resolve().parents[1]


# one linear rebound of the README (k = 5000, c = 0.4, m = 4.2 g, v = 0.2 m/s)
REBOUND_LINEAR = (
    "rebound",
    "--law",
    "linear",
    "--k",
    "5000",
    "--c",
    "0.4",
    "--mass",
    "0.0042",
    "--velocity",
    "0.2",
)


def _no_temporaries(folder: Path) -> bool:
    return not [p for p in folder.rglob("*") if p.name.endswith(".tmp")]


def _enospc(*_a, **_k):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


# --------------------------------------------------------------------------- atomic writes
def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "a.csv"
    target.write_text("old complete content\n")
    with pytest.raises(OSError, match="No space"):
        with atomic_write(target, "w") as fh:
            fh.write("new, half")
            _enospc()
    assert target.read_text() == "old complete content\n"
    assert _no_temporaries(tmp_path)


def test_an_interrupted_write_leaves_nothing_half_written(tmp_path):
    target = tmp_path / "b.json"
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(target, "w") as fh:
            fh.write('{"status": 0, ')
            raise KeyboardInterrupt
    assert not target.exists() and _no_temporaries(tmp_path)


def test_atomic_files_keep_the_umask_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        path = write_text(tmp_path / "c.txt", "x")
    finally:
        os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o644


# --------------------------------------------------------------------------- path checks
@pytest.mark.parametrize("bad", ["", "   ", None])
def test_empty_output_names_are_refused(bad):
    with pytest.raises(OutputPathError, match="--out must name a path"):
        check_output_dir(bad, "--out")


def test_output_folder_checks(tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    with pytest.raises(OutputPathError, match="is a file, not a folder"):
        check_output_dir(a_file, "--out")
    with pytest.raises(OutputPathError, match="cannot be created"):
        check_output_dir(a_file / "sub", "--out")
    assert check_output_dir(tmp_path / "new" / "deeper", "--out") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # a check creates nothing


def test_unwritable_output_folder_is_refused(tmp_path, monkeypatch):
    # (the tests may run as root, where chmod does not stop writing: the probe is simulated)
    monkeypatch.setattr(outputs, "_probe_writable", lambda folder: False)
    with pytest.raises(OutputPathError, match="not writable"):
        check_output_dir(tmp_path, "--out")


def test_output_file_checks(tmp_path):
    with pytest.raises(OutputPathError, match="is a folder"):
        check_output_file(tmp_path, "--plot")
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    with pytest.raises(OutputPathError, match="the folder of --plot"):
        check_output_file(blocker / "p.png", "--plot")
    assert check_output_file(tmp_path / "missing" / "p.png", "--plot").name == "p.png"


def test_fode_run_refuses_bad_out_before_the_work(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for out in ("", str(a_file)):
        assert main(["run", "six_beads", "--t-end", "0.01", "--out", out, "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert "--out" in err and "simulating" not in err  # refused before the simulation
    assert main(["run", "six_beads", "--t-end", "0.01", "--plot", str(tmp_path), "--no-progress"]) == 2
    assert "--plot" in capsys.readouterr().err


def test_other_commands_check_out_before_the_work(tmp_path, capsys, monkeypatch):
    import importlib

    def no_work(*a, **k):
        raise AssertionError("the study ran before the output path was checked")

    for module, name in (
        ("fode.reproduce.verification", "run_verification"),
        ("fode.studies.work_precision", "measure_work_precision"),
        ("fode.studies.convergence", "convergence"),
    ):
        monkeypatch.setattr(importlib.import_module(module), name, no_work)
    a_file = tmp_path / "file"
    a_file.write_text("x")
    problem = ROOT / "examples" / "my_problem.py"
    for argv in (
        ["verify", "--quick", "--out", str(a_file)],
        ["bench", "--quick", "--out", ""],
        ["report", "--quick", "--out", str(a_file)],
        ["convergence", f"{problem}:problem", "--out", str(a_file)],
        ["rebound", "--law", "linear", "--k", "5000", "--c", "0.4", "--mass", "0.0042"]
        + ["--velocity", "0.2", "--plot", str(tmp_path)],
    ):
        assert main(argv) == 2, argv
        cap = capsys.readouterr()
        assert "--out" in cap.err or "--plot" in cap.err, cap.err
        assert "[1/" not in cap.out  # no report section started


# --------------------------------------------------------------------------- manifests
def test_manifest_tells_complete_from_partial_and_stale(tmp_path):
    out = tmp_path / "o"
    first = OutputSet(out, "run", expected=["run.json", "run.csv"])
    first.begin()
    assert not check_manifest(first.manifest)  # "running"
    with first:
        write_text(out / "run.json", "{}")
        write_text(out / "run.csv", "a\n1\n")
    first.finish(complete=True)
    assert check_manifest(first.manifest).complete
    (out / "run.csv").write_text("a\n2\n")  # changed afterwards: no longer this run's file
    check = check_manifest(first.manifest)
    assert not check.complete and "differs" in check.problems[0]
    (out / ".run.csv.x1y2z3.tmp").write_text("a\n")  # what a SIGKILL mid-write leaves
    second = OutputSet(out, "run", expected=["run.json", "run.csv"])
    second.begin()  # the earlier run's files can no longer pass for this run's
    assert not (out / "run.json").exists() and not (out / "run.csv").exists()
    assert _no_temporaries(out)
    with second:
        write_text(out / "run.json", "{}")
    second.finish(complete=True)  # run.csv was never written: not complete
    check = check_manifest(second.manifest)
    assert not check.complete and check.status == "incomplete"
    assert any("run.csv" in p for p in check.problems)
    assert check_manifest(out / "nothing.manifest.json").status == "missing"


def _result_files(out: Path, stem: str) -> dict:
    data = json.loads((out / f"{stem}.manifest.json").read_text())
    return {f["name"]: f for f in data["files"]}


def test_fode_run_writes_the_listed_files_and_a_complete_manifest(tmp_path, capsys):
    out = tmp_path / "out"
    png = tmp_path / "p.png"
    argv = ["run", "six_beads", "--t-end", "0.01", "--out", str(out), "--plot", str(png)]
    assert main([*argv, "--no-progress"]) == 0
    text = capsys.readouterr().out
    from fode.commands.run_scene import output_names

    for name in output_names("six_beads"):
        assert f"wrote {out / name}" in text
    assert f"wrote {png}" in text and "six_beads.manifest.json" in text
    check = check_manifest(out / "six_beads.manifest.json")
    assert check.complete and check.status == "complete"
    assert set(_result_files(out, "six_beads")) >= set(output_names("six_beads"))
    assert _no_temporaries(tmp_path)


def test_full_disk_prints_the_summary_and_marks_the_set_partial(tmp_path, monkeypatch, capsys):
    real_fsync = os.fsync
    out = tmp_path / "out"

    def fsync(fd):  # the trajectories CSV hits a full disk
        if "trajectories" in os.readlink(f"/proc/self/fd/{fd}"):
            _enospc()
        real_fsync(fd)

    monkeypatch.setattr(outputs.os, "fsync", fsync)
    assert main(["run", "six_beads", "--t-end", "0.01", "--out", str(out), "--no-progress"]) == 1
    cap = capsys.readouterr()
    assert "dissipated by the contacts" in cap.out  # the summary is still printed
    assert "Traceback" not in cap.err
    assert "not written" in cap.err and "six_beads_trajectories.csv" in cap.err
    assert not (out / "six_beads_trajectories.csv").exists() and _no_temporaries(tmp_path)
    check = check_manifest(out / "six_beads.manifest.json")
    assert not check.complete and check.status == "write-failed"
    assert "six_beads_trajectories.csv" in check.reason


def test_a_ctrl_c_during_the_writing_leaves_a_marked_partial_set(tmp_path, monkeypatch, capsys):
    from fode.commands import run_scene

    def interrupted(res, path):
        with atomic_write(path, "w") as fh:
            fh.write("t,x\n0.0,")
            raise KeyboardInterrupt  # the second Ctrl-C, in the middle of the CSV

    monkeypatch.setattr(run_scene, "write_trajectories", interrupted)
    out = tmp_path / "out"
    assert main(["run", "six_beads", "--t-end", "0.01", "--out", str(out), "--no-progress"]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and "marked partial" in err
    check = check_manifest(out / "six_beads.manifest.json")
    assert not check.complete and check.status == "interrupted"
    assert not (out / "six_beads_trajectories.csv").exists() and _no_temporaries(tmp_path)
    assert (out / "six_beads.json").exists()  # written before, whole, listed in the manifest
    assert "six_beads.json" in _result_files(out, "six_beads")


# --------------------------------------------------------------------------- signals (subprocess)
def _start_run(tmp_path: Path, out: Path) -> subprocess.Popen:
    def terminal_sigint():  # SIGINT as on a terminal (a background job inherits it ignored)
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    proc = subprocess.Popen(
        [sys.executable, "-m", "fode.cli", "run", "six_beads", "--t-end", "20", "--yes", "--out", str(out)]
        + ["--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
        cwd=tmp_path,
        preexec_fn=terminal_sigint,
    )
    line = proc.stderr.readline()  # printed just before the simulation starts
    assert "simulating" in line, line
    return proc


def _old_complete_set(out: Path) -> None:
    assert main(["run", "six_beads", "--t-end", "0.005", "--out", str(out), "--no-progress"]) == 0
    assert check_manifest(out / "six_beads.manifest.json").complete


def test_sigkill_mid_run_leaves_no_earlier_run_passing_for_this_one(tmp_path, capsys):
    out = tmp_path / "out"
    _old_complete_set(out)
    capsys.readouterr()
    proc = _start_run(tmp_path, out)
    try:
        time.sleep(0.5)
        proc.kill()
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not (out / "six_beads.json").exists()  # the earlier run's files are gone
    check = check_manifest(out / "six_beads.manifest.json")
    assert not check.complete and check.status == "running"
    assert "process is gone" in check.problems[0]


@pytest.mark.parametrize(
    "signals", [(signal.SIGTERM,), (signal.SIGINT, signal.SIGINT)], ids=["sigterm", "ctrl-c-twice"]
)
def test_sigterm_and_a_double_ctrl_c_leave_a_consistent_partial_set(tmp_path, signals):
    out = tmp_path / "out"
    proc = _start_run(tmp_path, out)
    try:
        time.sleep(1.0)
        for s in signals:
            proc.send_signal(s)
            time.sleep(0.05)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr.lower()
    data = json.loads((out / "six_beads.manifest.json").read_text())
    assert data["complete"] is False and data["status"] == "interrupted" and data["reason"]
    check = check_manifest(out / "six_beads.manifest.json")
    assert not check.complete and not [p for p in check.problems if "was not written" not in p]
    data = json.loads((out / "six_beads.json").read_text())
    assert data["summary"]["interrupted"] is True
    # the engine gave its partial result back on the second signal too (not the stub JSON)
    assert "did not return the partial trajectories" not in data["summary"]["message"]
    assert "final_positions" in data
    if (out / "six_beads_trajectories.csv").exists():  # the CSV ends where the JSON's state is
        with (out / "six_beads_trajectories.csv").open() as fh:
            last = list(csv.reader(fh))[-1]
        dim = len(data["final_positions"][0])
        got = [float(v) for p in range(len(data["final_positions"])) for v in last[1 + 2 * dim * p :][:dim]]
        assert got == [v for pos in data["final_positions"] for v in pos]
    assert _no_temporaries(tmp_path)


# --------------------------------------------------------------------------- sweeps
def _fails_at_two(x: float) -> dict:
    if x == 2:
        raise ValueError("x = 2 diverged")
    return {"y": x * x}


def test_a_failed_point_is_kept_with_its_reason_and_the_others_are_written(tmp_path):
    tasks = [{"x": float(x)} for x in range(4)]
    for kw in ({"workers": 1}, {"workers": 2}):
        rows = run_sweep(_fails_at_two, tasks, on_error="record", progress=False, **kw)
        assert [r.get("y") for r in rows] == [0.0, 1.0, None, 9.0]
        assert rows[2]["error"] == "ValueError: x = 2 diverged"
    with pytest.raises(ValueError, match="diverged"):
        run_sweep(_fails_at_two, tasks, workers=1, progress=False)


def test_every_point_is_validated_before_any_is_run():
    calls = []

    def func(x):
        calls.append(x)
        return {}

    def validate(x):
        if not 0 <= x <= 1:
            raise ValueError(f"x must be in [0, 1], got {x}")

    tasks = [{"x": 0.1}, {"x": 0.2}, {"x": 1.5}, {"x": 0.3}]
    with pytest.raises(ValueError, match=r"1 of 4 .*point 2 \(x=1.5\): x must be in \[0, 1\]"):
        run_sweep(func, tasks, workers=1, validate=validate, progress=False)
    assert calls == []
    with pytest.raises(ValueError, match="nothing was run"):
        validate_points(validate, tasks)


def _dies_once(x: float, marker: str) -> dict:
    """Kills its worker process the first time it runs x = 1 (a pool crash), then succeeds."""
    if x == 1 and not os.path.exists(marker):
        Path(marker).write_text("died")
        os.kill(os.getpid(), signal.SIGKILL)
    return {"y": 2 * x}


def _always_dies(x: float) -> dict:
    if x == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return {"y": 2 * x}


def test_a_killed_pool_worker_is_retried_once_then_reported_per_point(tmp_path):
    marker = str(tmp_path / "marker")
    rows = run_sweep(
        _dies_once, [{"x": float(x), "marker": marker} for x in range(3)], workers=2, progress=False
    )
    assert [r["y"] for r in rows] == [0.0, 2.0, 4.0]
    rows = run_sweep(
        _always_dies, [{"x": float(x)} for x in range(3)], workers=2, on_error="record", progress=False
    )
    assert rows[0]["y"] == 0.0 and rows[2]["y"] == 4.0
    assert "died twice" in rows[1]["error"]


def test_an_unreachable_scheduler_fails_fast_with_a_named_error(monkeypatch):
    with pytest.raises(SchedulerUnreachable, match="cannot reach the Dask scheduler at tcp://127.0.0.1:1"):
        check_scheduler("tcp://127.0.0.1:1")  # nothing listens on port 1: refused at once
    import socket

    asked = []

    def silent_host(address, timeout):  # a host that never answers: the connect times out
        asked.append(timeout)
        raise TimeoutError("timed out")

    monkeypatch.setattr(socket, "create_connection", silent_host)
    with pytest.raises(SchedulerUnreachable, match="timed out"):
        check_scheduler("tcp://10.255.255.1:8786")
    from fode.scenes.sweep import SCHEDULER_TIMEOUT

    assert asked == [SCHEDULER_TIMEOUT] and SCHEDULER_TIMEOUT <= 10  # not Dask's 30 s
    with pytest.raises(ValueError, match="port"):
        check_scheduler("tcp://localhost:notaport")


def test_fode_run_sweep_keeps_good_points_and_refuses_bad_ones(tmp_path, monkeypatch, capsys):
    from fode.commands import run_scene

    out = tmp_path / "out"
    argv = ["run", "six_beads", "--t-end", "0.005", "--out", str(out), "--workers", "1", "--no-progress"]
    assert main([*argv, "--sweep", "alpha=0.1,0.2,1.5,0.3"]) == 2
    assert "point 2 (alpha=1.5): alpha must be in [0, 1]" in capsys.readouterr().err
    assert not (out / "six_beads_sweep.csv").exists()
    real = run_scene.sweep_point

    def point(path, alpha, t_end, options):
        if alpha == 0.2:
            raise RuntimeError("the run diverged")
        return real(path, alpha, t_end, options)

    monkeypatch.setattr(run_scene, "sweep_point", point)
    assert main([*argv, "--sweep", "alpha=0.1,0.2,0.3"]) == 1
    cap = capsys.readouterr()
    assert "FAILED RuntimeError: the run diverged" in cap.out and "1 of 3 sweep points failed" in cap.err
    assert f"wrote {out / 'six_beads_sweep.csv'}" in cap.out
    with (out / "six_beads_sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["alpha"] for r in rows] == ["0.1", "0.2", "0.3"]
    assert rows[1]["error"] and rows[0]["status"] == "0" and not rows[0]["error"]
    assert check_manifest(out / "six_beads_sweep.manifest.json").complete


def test_rebound_sweep_with_a_zero_mass_is_a_named_error(tmp_path, capsys):
    argv = list(REBOUND_LINEAR)
    assert main([*argv, "--sweep", "mass=0:1:3", "--plot", str(tmp_path / "s.png")]) == 2
    err = capsys.readouterr().err
    assert "point 0 (mass=0.0): mass must be finite and in (0, inf)" in err and "Traceback" not in err
    assert not (tmp_path / "s.png").exists()


# --------------------------------------------------------------------------- issue 21
def test_progress_bars_only_on_a_terminal(capsys):
    run_sweep(_fails_at_two, [{"x": 1.0}], workers=1)  # stderr is captured: not a terminal
    assert capsys.readouterr().err == ""


def test_fode_run_plot_says_where_the_png_went(tmp_path, capsys):
    png = tmp_path / "sub" / "p.png"
    assert main(["run", "six_beads", "--t-end", "0.005", "--plot", str(png), "--no-progress"]) == 0
    assert f"fode run: wrote {png}" in capsys.readouterr().out and png.stat().st_size > 1000


def test_readme_lists_every_output_file():
    from fode.commands.run_scene import output_names

    readme = (ROOT / "README.md").read_text()
    for name in [*output_names("<name>"), "<name>.manifest.json", "<name>_sweep.csv", "<name>_sweep.json"]:
        assert f"`{name}`" in readme, name
    for name in ("index.md", "bench.csv", "bench.png", "verification.md", "verification.json"):
        assert name in readme, name


def test_an_interrupted_rebound_sweep_keeps_its_finished_points(tmp_path, monkeypatch, capsys):
    from fode.commands import rebound

    real, calls = rebound.analyse, []

    def analyse(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt  # Ctrl-C (or SIGTERM) during the second point
        return real(*a, **k)

    monkeypatch.setattr(rebound, "analyse", analyse)
    png = tmp_path / "s.png"
    argv = list(REBOUND_LINEAR)
    assert main([*argv, "--sweep", "c=0.2:0.6:3", "--steps", "200", "--plot", str(png), "--json"]) == 130
    cap = capsys.readouterr()
    rows = json.loads(cap.out)
    assert rows[0]["restitution"] > 0 and [r.get("error") for r in rows[1:]] == ["not run: interrupted"] * 2
    assert len(calls) == 2 and png.stat().st_size > 1000 and "Traceback" not in cap.err


def _sleeps(x: float) -> dict:
    if x > 0:
        time.sleep(120)
    return {"y": x}


def test_an_interrupted_pool_sweep_stops_its_workers_and_keeps_finished_points():
    import multiprocessing

    from fode.scenes.sweep import SweepInterrupted

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    signal.setitimer(signal.ITIMER_REAL, 2.0)  # "Ctrl-C" while the pool runs the slow points
    try:
        with pytest.raises(SweepInterrupted) as stop:
            run_sweep(
                _sleeps, [{"x": 0.0}, {"x": 1.0}, {"x": 2.0}], workers=2, on_error="record", progress=False
            )
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    rows = stop.value.rows
    assert rows[0] == {"x": 0.0, "y": 0.0}
    assert [r["error"] for r in rows[1:]] == ["not run: interrupted"] * 2
    for _ in range(100):  # the killed workers are reaped (they do not sleep on for 120 s)
        if not multiprocessing.active_children():
            break
        time.sleep(0.05)
    assert not multiprocessing.active_children()
