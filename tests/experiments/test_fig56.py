"""The Fig. 5.6 benchmark's shortlist retention, on hand-made cells."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from experiments.fig56 import TASKS, cell, markdown, shortlist_retention, summary


def write_row(
    cells: Path, target: str, seed: int, scores: list[float], screening: list[float]
) -> None:
    """One (target, seed) case: every source's full score and screening score."""
    for source, score, screened in zip(TASKS, scores, screening, strict=True):
        path = cell(cells, target, source, seed)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"score": score, "screening": screened}))


def test_retention_counts_the_full_scans_top1_in_the_screening_top_k(tmp_path: Path) -> None:
    # Seed 0: the screening ranks the full scan's best source (index 0) first.
    write_row(tmp_path, "hopper", 0, [0.9, 0.8, 0.7, 0.6, 0.5, 0.4], [0.6, 0.5, 0.4, 0.3, 0.2, 0.1])
    # Seed 1: it ranks it third (behind sources 1 and 2).
    write_row(tmp_path, "hopper", 1, [0.9, 0.8, 0.7, 0.6, 0.5, 0.4], [0.3, 0.5, 0.4, 0.2, 0.1, 0.0])
    report = shortlist_retention(tmp_path, [0, 1])
    assert report["cases"] == 2
    assert report["per_seed"] == {"1": 0.5, "2": 0.5, "3": 1.0, "4": 1.0, "5": 1.0}
    # Mean screening: source 1 0.5, source 0 0.45, source 2 0.4: the step's list has it second.
    assert report["step"] == {"1": 0.0, "2": 1.0, "3": 1.0, "4": 1.0, "5": 1.0}
    assert report["random"]["2"] == pytest.approx(2 / 6)
    assert report["top1_misses"] == [
        {"target": "hopper", "seed": 1, "full_top1": "ip-dense", "screening_top1": "idp"}
    ]


def test_a_case_missing_a_screening_score_is_not_counted(tmp_path: Path) -> None:
    write_row(
        tmp_path, "swimmer", 0, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    )
    (tmp_path / "swimmer--idp--seed0.json").write_text(json.dumps({"score": 0.2}))
    assert shortlist_retention(tmp_path, [0])["cases"] == 0


def test_the_markdown_report_holds_the_retention_table(tmp_path: Path) -> None:
    write_row(tmp_path, "hopper", 0, [0.9, 0.8, 0.7, 0.6, 0.5, 0.4], [0.3, 0.5, 0.4, 0.2, 0.1, 0.0])
    report = {"rows": {}, "twin_first": 0, "twin_top2": 0, "targets": 0,
              "shortlist_retention": shortlist_retention(tmp_path, [0])}  # fmt: skip
    text = markdown(report)
    assert "over 1 (target, seed) cases" in text
    assert "| per_seed | 0.00 | 0.00 | 1.00 | 1.00 | 1.00 |" in text
    assert "| random | 0.17 | 0.33 | 0.50 | 0.67 | 0.83 |" in text


def test_the_summary_ranks_the_winning_maps_or_the_learned_ones(tmp_path: Path) -> None:
    # Hopper against each source, one seed: the twin's env-unit identity (0.95) beat its
    # learned map (0.80), which alone ranks below Walker2d's 0.90. The cell was cached under
    # the earlier rule, whose normalised identity (0.97) no longer competes.
    for source in TASKS:
        learned = {"hopper": 0.80, "walker2d": 0.90}.get(source, 0.5)
        values = {"score": learned, "margin": learned - 0.7,
                  "reference_scores": {"collapse": 0.7},
                  "diagnostics": {"collapsed": source == "hopper"}}  # fmt: skip
        if source == "hopper":
            values.update(score=0.97, margin=0.27, mapping="identity", learned_score=0.80)
            values["reference_scores"] = {"collapse": 0.7, "identity": 0.97, "identity_env": 0.95}
        cell(tmp_path, "hopper", source, 0).write_text(json.dumps(values))
    both = summary(tmp_path, [0])["rows"]["hopper"]
    assert both["twin_rank"] == 1 and both["twin_gap"] == pytest.approx(0.05)
    twin = both["cells"]["hopper"]
    assert twin["identity_seeds"] == 1 and twin["collapsed"] == 0  # not acted through
    assert twin["margin_over_collapse"] == pytest.approx(0.25)
    learned = summary(tmp_path, [0], learned_only=True)["rows"]["hopper"]
    assert learned["twin_rank"] == 2 and learned["twin_gap"] == pytest.approx(-0.10)
    assert learned["cells"]["hopper"]["identity_seeds"] == 0
    assert learned["cells"]["hopper"]["collapsed"] == 1
    assert learned["cells"]["hopper"]["margin_over_collapse"] == pytest.approx(0.10)
    assert "(id 1)" in markdown(summary(tmp_path, [0]))


def test_a_cell_of_the_identity_era_screens_with_its_identity_maps() -> None:
    from experiments.fig56 import screening_of

    references = {"collapse": 0.7, "identity": 0.95, "identity_env": 0.9}
    assert (
        screening_of({"screening": 0.8, "mapping": "reba", "reference_scores": references}) == 0.9
    )
    assert screening_of({"screening": 0.8, "reference_scores": references}) == 0.8  # cached before
    assert screening_of({"screening": 0.8, "mapping": "reba", "reference_scores": {}}) == 0.8


def test_a_cell_with_dynamics_errors_is_scored_through_the_map_the_dynamics_pick(
    tmp_path: Path,
) -> None:
    for source in TASKS:
        learned = {"hopper": 0.80, "walker2d": 0.90}.get(source, 0.5)
        values = {"score": learned, "mean_reward_gap": 1 - learned, "n_rows": 10,
                  "n_actions": 2, "margin": learned - 0.7, "mapping": "reba",
                  "learned_score": learned, "reference_scores": {"collapse": 0.7},
                  "diagnostics": {"collapsed": False}}  # fmt: skip
        if source == "hopper":  # the twin: the dynamics fit agrees with Φ̂_X, ReBA's does not
            values["reference_scores"] = {"collapse": 0.7, "identity_env": 0.99, "dynamics": 0.95}
            values["dynamics_errors"] = {"reba": 3.0, "identity_env": 0.12, "dynamics": 0.1}
        cell(tmp_path, "hopper", source, 0).write_text(json.dumps(values))
    both = summary(tmp_path, [0])["rows"]["hopper"]["cells"]["hopper"]
    assert both["mean"] == pytest.approx(0.99) and both["identity_seeds"] == 1  # 0.12 ≤ 1.25 · 0.1
    learned = summary(tmp_path, [0], learned_only=True)["rows"]["hopper"]
    assert learned["twin_rank"] == 1 and learned["cells"]["hopper"]["dynamics_seeds"] == 1
    assert learned["cells"]["hopper"]["mean"] == pytest.approx(0.95)
