"""fode.reproduce.table: the README's table is the module's output on the saved evidence; the
verdict rules; verdicts computed from (short) runs of the paper's scenes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from fode.reproduce import table

ROOT = Path(__file__).resolve().parents[1]


def _row(evidence: dict, key: str) -> table.Row:
    row = table.claim_row(evidence, key)
    assert row is not None, f"no row for {key}"
    return row


def test_readme_table_is_generated_from_the_saved_evidence():
    evidence = json.loads(table.EVIDENCE_FILE.read_text())
    readme = (ROOT / "README.md").read_text()
    assert table.readme_table(evidence) in readme
    # every claim of the paper has a row in the README
    assert {r.claim.key for r in table.table_rows(evidence)} == {c.key for c in table.CLAIMS}


def test_replace_readme_table_keeps_the_text_around_it():
    text = f"before\n{table.BEGIN}\nold\n{table.END}\nafter\n"
    new = table.replace_readme_table(text, {})
    assert new.startswith("before\n") and new.endswith("\nafter\n") and "old" not in new


# --------------------------------------------------------------------------- verdict rules
def _fig7_evidence(fractional, walton_braun, others=(0.95, 0.90)):
    rows = []
    for n, fr, wb in zip((2, 5, 50), fractional, walton_braun, strict=True):
        rows += [
            {"law": "fractional", "n_particles": n, "energy_ratio": fr},
            {"law": "walton-braun", "n_particles": n, "energy_ratio": wb},
            {"law": "linear", "n_particles": n, "energy_ratio": others[0]},
            {"law": "kuwabara-kono", "n_particles": n, "energy_ratio": others[1]},
            {"law": "event-driven", "n_particles": n, "energy_ratio": 0.9 / n},
        ]
    return {"fig7": {"rows": rows}}


@pytest.mark.parametrize(
    "wb, verdict",
    [
        ([0.86, 0.85, 0.87], "reproduced"),
        # at np = 50 Kuwabara-Kono (0.90) is nearer to the fractional 0.88 than Walton-Braun 0.80
        ([0.86, 0.85, 0.80], "reproduced to np = 5, differs beyond"),
        ([0.70, 0.85, 0.85], "differs"),
        # np = 1 does not count: every law has the calibrated e there
        ([0.70, 0.85, 0.87], "differs"),
    ],
)
def test_hysteretic_verdict_is_the_nearest_basic_law(wb, verdict):
    ev = _fig7_evidence([0.85, 0.84, 0.88], wb)
    assert _row(ev, "fig7_hysteretic").verdict == verdict


def test_power_law_verdict_needs_constant_local_slopes():
    def evidence(alphas):
        nps = (1, 2, 4, 8)
        rows = [{"n_particles": n, "target": 0.5, "alpha_match": a} for n, a in zip(nps, alphas, strict=True)]
        for a, b in zip(rows, rows[1:], strict=False):
            b["local_slope"] = math.log(b["alpha_match"] / a["alpha_match"]) / math.log(2)
        b_fit = math.log(alphas[-1] / alphas[0]) / math.log(8)
        return {"matching_overlap": {"rows": rows, "hi": 0.4, "fits": {"1-50": {"b": b_fit}}}}

    exact = [0.03 * n**0.468 for n in (1, 2, 4, 8)]
    assert _row(evidence(exact), "fig7_power").verdict == "reproduced"
    bent = [0.03, 0.05, 0.12, 0.13]  # slopes 0.74, 1.26, 0.12
    assert _row(evidence(bent), "fig7_power").verdict == "differs: no single power law"


@pytest.mark.parametrize(
    "touching, gapped, verdict",
    [
        ([0.40, 0.7, 0.8, 0.95], [0.46, 0.7, 0.8, 0.93], "reproduced"),
        ([0.55, 0.7, 0.8, 0.92], [0.46, 0.7, 0.8, 0.93], "differs: the reverse"),
        ([0.40, 0.7, 0.8, 0.92], [0.46, 0.7, 0.8, 0.93], "partly: bottom bead as the paper"),
    ],
)
def test_stack_energy_verdict_compares_top_and_bottom_beads(touching, gapped, verdict):
    stack = [
        {"alpha": 0.01, "gap": g, "v_after_first_cascade": v, "x_final": None}
        for g, v in ((0.0, touching), (5e-4, gapped))
    ]
    assert _row({"stack": stack}, "fig34_energy").verdict == verdict


def test_missing_data_leaves_the_claim_out():
    assert table.table_rows({}) == []
    assert table.collect_evidence(Path("/nonexistent")) == {}


# --------------------------------------------------------------------------- from runs
def test_fig5_verdict_from_runs_depends_on_the_order_scope(tmp_path):
    from fode.reproduce.scenes import fig5

    fig5(tmp_path, t_end=0.07, steps_per_contact=20, workers=1)
    row = _row(table.collect_evidence(tmp_path), "fig5")
    assert row.verdict == 'reproduced with order_scope = "cluster"'
    assert 'order_scope = "contact": the pair stays bonded' in row.fode


def test_stack_energy_verdict_from_runs_is_the_reverse_of_the_paper(tmp_path):
    # the first cascade ends near t = 0.072 s; alpha = 0.01 only
    from fode.reproduce.scenes import fig3_4

    fig3_4(tmp_path, alphas=(0.01,), t_end=0.08, steps_per_contact=25, workers=1)
    ev = table.collect_evidence(tmp_path)
    assert _row(ev, "fig34_energy").verdict == "differs: the reverse"


def test_step_error_of_the_column_ratio_falls_at_second_order():
    from fode.reproduce.scenes import step_check

    rows = step_check(steps=(25, 50), alphas=(0.2,))
    for law in ("linear", "walton-braun", "fractional"):
        coarse, fine = (r for r in rows if r["law"] == law)
        assert fine["error"] < coarse["error"] / 2.5, law  # order 2 gives a factor 4


@pytest.mark.slow
def test_fig2_verdicts_from_the_quick_study(tmp_path):
    from fode.reproduce.rebound import fig2

    fig2(tmp_path, quick=True)
    ev = table.collect_evidence(tmp_path)
    assert _row(ev, "fig2a").verdict == "reproduced"
    assert _row(ev, "fig2b").verdict == "not found for the pairs tried"
