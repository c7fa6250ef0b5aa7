"""The transfer matrix: sources keyed and drawn by task name, no two labels touching."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from contract.specs import TransferMatrixSpec
from tests.workers.reports.text_boxes import collisions
from workers.core.transfer.matrix import PairOutcome
from workers.jobs.runner import JobRun
from workers.jobs.transfer_matrix import transfer_matrix_job
from workers.reports.layout import contrast
from workers.reports.transfer_matrix import (
    draw_transfer_matrix,
    transfer_matrix_figure,
    transfer_matrix_markdown,
)
from workers.settings import WorkerSettings

TARGETS = ["InvertedPendulum-v5", "InvertedDoublePendulum-v5", "HalfCheetah-v5", "Hopper-v5",
           "Walker2d-v5", "Swimmer-v5"]  # fmt: skip
SOURCES = [*TARGETS[:4], "ip-dense #3", "ip-dense #5"]
"""Entry labels as a transfer-matrix job gives them (two entries of one task: ``#id``)."""


def _matrix(seed: int = 0) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    rows = []
    for target in TARGETS:
        cells = {
            s: {"similarity": float(rng.uniform(0.3, 1.0)), "similarity_std": 0.01,
                "realised": float(rng.normal()), "realised_std": 0.1, "collapsed": False}
            for s in SOURCES
        }  # fmt: skip
        chosen = max(SOURCES, key=lambda s: cells[s]["similarity"])
        best = max(SOURCES, key=lambda s: cells[s]["realised"])
        rows.append({"target": target, "cells": cells, "chosen": chosen, "best": best,
                     "spearman": 0.31, "regret": 0.12, "random_choice_regret": 0.47,
                     "random_choice_is_best": 1 / 6})  # fmt: skip
    return {"rows": rows, "mean_spearman": 0.31, "mean_regret": 0.12, "chosen_is_best": 1,
            "mean_random_choice_regret": 0.47, "random_choice_is_best": 1.0,
            "targets": len(rows)}  # fmt: skip


def test_both_panels_carry_the_sources_and_targets_by_name() -> None:
    figure = draw_transfer_matrix(_matrix(), "job 5")
    similarity, realised = figure.axes[:2]
    for axes in (similarity, realised):
        assert [t.get_text() for t in axes.get_xticklabels()] == SOURCES
    assert [t.get_text() for t in realised.get_yticklabels()] == TARGETS
    rows = [t.get_text() for t in similarity.get_yticklabels()]
    assert [r.split("  (ρ")[0] for r in rows] == TARGETS
    assert all("regret 0.12" in r for r in rows)


def test_no_two_labels_of_the_matrix_collide() -> None:
    assert collisions(draw_transfer_matrix(_matrix(), "job 5")) == []


def test_cell_values_contrast_with_their_cells() -> None:
    figure = draw_transfer_matrix(_matrix(1), "job 5")
    for axes in figure.axes[:2]:
        image = axes.images[0]
        cells: Any = image.get_array()
        assert len(axes.texts) == len(TARGETS) * len(SOURCES)
        for text in axes.texts:
            j, i = (round(v) for v in text.get_position())
            background = image.cmap(image.norm(cells[i, j]))
            assert contrast(text.get_color(), background) >= 4.5, text.get_text()


def test_the_figure_and_table_are_written(tmp_path: Path) -> None:
    path = transfer_matrix_figure(_matrix(), tmp_path / "matrix.png", "job 5")
    assert path.read_bytes()[:4] == b"\x89PNG"
    table = transfer_matrix_markdown(_matrix())
    assert "| ip-dense #3 | ip-dense #5 |" in table.splitlines()[0]
    assert "> trivial" not in table.splitlines()[2]  # a matrix without skill checks
    # Each regret beside a random choice's, and the means beside their trivial references.
    assert "regret (a random choice's)" in table.splitlines()[0]
    assert table.splitlines()[2].endswith("| 0.12 (0.47) |")
    assert "mean regret 0.120 (a random choice's: 0.470)" in table
    assert "chosen = best for 1 of 6 targets (a random choice: 1.00)" in table
    older = _matrix()  # a matrix written before the references: n/a, not an error
    del older["mean_random_choice_regret"], older["rows"][0]["random_choice_regret"]
    assert "| 0.12 (n/a) |" in transfer_matrix_markdown(older)
    checked = _matrix()
    checked["rows"][0]["cells"]["Hopper-v5"]["seeds_beating_trivial"] = 2
    first_row = transfer_matrix_markdown(checked).splitlines()[2]
    assert first_row.count("> trivial") == 1 and ", 2 > trivial" in first_row


class MatrixClient:
    """A knowledge base of four entries (two of one task), children that finished already."""

    TASKS: ClassVar[dict[int, dict[str, Any]]] = {
        2: {"id": 2, "name": "ip-dense", "env_id": "InvertedPendulum-v5"},
        3: {"id": 3, "name": "Hopper-v5", "env_id": "Hopper-v5"},
    }

    def __init__(self) -> None:
        self.children: dict[int, str] = {}  # child id → source key
        self.uploads: list[str] = []

    def entries(self, knowledge_base_id: int) -> list[dict[str, Any]]:
        return [
            {"id": 3, "task_id": 2, "kind": "continuous", "metadata": {"seed": 0}},
            {"id": 4, "task_id": 3, "kind": "continuous", "metadata": {"seed": 0}},
            {"id": 5, "task_id": 2, "kind": "continuous", "metadata": {"name": "ip-dense"}},
            {"id": 6, "task_id": 2, "kind": "discrete", "metadata": {"name": "frozen"}},
        ]

    def request(self, method: str, path: str, **kwargs: Any) -> dict[str, Any]:
        return self.TASKS[int(path.rsplit("/", 1)[1])]

    def create_child(self, kind: str, parent: int, spec: Any, task: Any, key: str) -> Any:
        child_id = 100 + len(self.children)
        self.children[child_id] = key.rsplit(":", 1)[1]
        return {"id": child_id}

    def job(self, child_id: int) -> dict[str, Any]:
        source = self.children[child_id]
        good = {"scratch": 10.0, "3": 12.0, "4": 8.0, "5": 15.0}[source]
        pair = PairOutcome([good, good], [100.0, 100.0],
                           None if source == "scratch" else [0.5 + good / 100] * 2,
                           None if source == "scratch" else [0.1, 0.1],
                           None if source == "scratch" else [False, False])  # fmt: skip
        return {"id": child_id, "status": "succeeded", "result": {"matrix_pair": pair.to_dict()}}

    def upload(self, path: Path, kind: str, key: str, *args: Any) -> int:
        assert path.read_bytes()[:4] == b"\x89PNG"
        self.uploads.append(key)
        return 77


def test_a_matrix_job_keys_its_sources_by_task_name(tmp_path: Path) -> None:
    spec = TransferMatrixSpec(
        targets=[{"id": 9, "name": "Walker2d-v5", "env_id": "Walker2d-v5"}],
        knowledge_base_id=1, seeds=[0, 1],
    )  # fmt: skip
    client = MatrixClient()
    job = {"id": 11, "kind": "transfer-matrix", "spec": spec.model_dump(mode="json")}
    run = JobRun(job, 1, client, WorkerSettings(data_dir=tmp_path), "w")  # type: ignore[arg-type]
    matrix = transfer_matrix_job(run)
    assert matrix["entry_ids"] == {"ip-dense #3": 3, "Hopper-v5": 4, "ip-dense #5": 5}
    (row,) = matrix["rows"]
    assert row["target"] == "Walker2d-v5"
    assert set(row["cells"]) == set(matrix["entry_ids"])
    assert row["chosen"] == row["best"] == "ip-dense #5"  # entry 5: most similar, best
    assert matrix["figure_artifact_id"] == 77 and client.uploads
