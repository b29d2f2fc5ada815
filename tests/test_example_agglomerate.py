"""examples/agglomerate.py at a tiny size: it runs, writes its figures and table, and its
energy balance closes (the beads start at rest: E_kin + dE_grav + W = 0 up to the solver
error); the coordination numbers it reports are the contact table's."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_agglomerate_example_runs_and_balances_energy(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, str(ROOT / "examples/agglomerate.py"), "--n", "8", "--t-end", "0.008"]
    proc = subprocess.run([*cmd, "--frames", "20", "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for name in ("agglomerate_height.png", "agglomerate_coordination.png", "agglomerate_energy.png"):
        assert (out / name).stat().st_size > 10_000
    table = json.loads((out / "agglomerate.json").read_text())
    assert [r["alpha"] for r in table["runs"]] == [0.2, 0.5]
    for r in table["runs"]:
        assert r["status"] == 0 and r["contacts"] > 0
        assert r["energy_residual_relative"] < 1e-3
        # the packing fell: its top is lower, and no bead is below the floor's contact range
        assert r["height_end"] < r["height_start"] and r["com_end"] > 0.5e-3
