"""Table 5.1's resumable cells are reused only when they ran as this run would run them."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import torch

from experiments.table51 import (
    SharedAlignments,
    cached_cell,
    period_returns_over_seeds,
    run_cell,
    summarise,
)
from experiments.table51_report import figure, markdown
from workers.core.envs import TaskSpec, task_family
from workers.core.knowledge import KnowledgeBase
from workers.core.models import ModelConfig
from workers.core.reba.config import ReBAConfig
from workers.core.sac import SACConfig, SACTrainer
from workers.core.transfer import budget_for
from workers.core.transfer.pairwise import PairInputs
from workers.core.transfer.simknot import ScoringRequest

SOURCES = ["Hopper-v5/default n=200000 return=310.355"]
OTHER = ["Hopper-v5/default n=200000 return=1661.000"]
BUDGET: dict[str, Any] = {"total_steps": 60000, "hidden_sizes": [256, 256]}
SEEDS = [0, 1, 2, 3, 4]


def _cell(tmp_path: Path, **fields: Any) -> Path:
    path = tmp_path / "cell.json"
    cell = {"kb": OTHER, "budget": BUDGET, "seeds": SEEDS, "curves": [[1.0]], **fields}
    path.write_text(json.dumps(cell))
    return path


def test_a_cell_of_other_sources_is_run_again_unless_it_reads_none(tmp_path: Path) -> None:
    path = _cell(tmp_path)
    assert cached_cell(path, "simknot", SOURCES, BUDGET, SEEDS) is None
    assert cached_cell(path, "apgt", SOURCES, BUDGET, SEEDS) is None
    assert cached_cell(path, "sac", SOURCES, BUDGET, SEEDS) == json.loads(path.read_text())
    assert cached_cell(path, "sac-fbo", SOURCES, BUDGET, SEEDS) is not None
    assert cached_cell(path, "simknot", OTHER, BUDGET, SEEDS) is not None


def test_a_cell_of_another_budget_or_other_seeds_is_run_again(tmp_path: Path) -> None:
    path = _cell(tmp_path)
    assert cached_cell(path, "sac", OTHER, {**BUDGET, "total_steps": 20000}, SEEDS) is None
    assert cached_cell(path, "sac", OTHER, BUDGET, [0, 1, 2]) is None
    assert cached_cell(path, "simknot", OTHER, BUDGET, [0, 1, 2]) is None


def test_a_missing_cell_is_run(tmp_path: Path) -> None:
    assert cached_cell(tmp_path / "absent.json", "sac", SOURCES, BUDGET, SEEDS) is None


def test_transfer_period_returns_count_only_episodes_wholly_inside_it() -> None:
    # (end step, return, length); the period is steps (100, 200]
    seed0 = [[90, 1.0, 90], [120, 5.0, 30], [150, 7.0, 30], [180, 9.0, 30], [230, 50.0, 50]]
    seed1 = [[150, 3.0, 60]]  # began at step 90: the sampling period's policy acted in it
    seed2 = [[110, 4.0, 10], [200, 6.0, 90]]  # one ending exactly at the period's end counts
    found = period_returns_over_seeds([seed0, seed1, seed2], 100, 200)
    assert found["episodes"] == [2, 0, 2]  # seed 0's episode ending at 120 began at 90
    assert found["per_seed"] == [8.0, None, 5.0]
    assert found["mean"] == 6.5 and found["std"] == pytest.approx(np.std([8.0, 5.0], ddof=1))
    assert period_returns_over_seeds([[]], 0, 10) == {
        "per_seed": [None], "episodes": [0], "mean": None, "std": None,
    }  # fmt: skip


def test_the_summary_gives_the_transfer_period_returns_of_cells_that_recorded_episodes() -> None:
    steps, curve = [0, 100, 200], [[0.0, 1.0, 2.0], [0.0, 1.0, 3.0]]
    cells = {
        "sac": {"steps": steps, "curves": curve, "chosen": [None, None]},  # an older cell
        "simknot": {
            "steps": steps,
            "curves": curve,
            "chosen": ["a", "b"],
            "episodes": [[[150, 2.0, 40]], [[190, 4.0, 80]]],
        },
    }
    summary = summarise(cells, (100, 200))
    assert list(summary["transfer_period_returns"]) == ["simknot"]
    assert summary["transfer_period_returns"]["simknot"]["mean"] == 3.0
    assert summarise(cells)["transfer_period_returns"] == {}


def test_the_markdown_table_shows_each_methods_best_period_and_the_seeds() -> None:
    period = {"method": "simknot", "start_step": 5000.0, "end_step": 9000.0, "points": 5}
    summary = {
        "mean": {"sac": [0.0], "simknot": [1.0]},
        "significant_periods": [
            {**period, "mean_return": 812.25},
            {**period, "start_step": 15000.0, "end_step": 16000.0, "mean_return": 700.0},
        ],
    }
    summary["scores"] = {
        "sac": {"area_mean": 2.0e6, "area_std": 0.5e6, "final_mean": 90.4, "final_std": 3.2,
                "eq61_vs_sac": None, "p_area_vs_sac": None},
        "simknot": {"area_mean": 3.0e6, "area_std": 0.25e6, "final_mean": 120.0, "final_std": 7.0,
                    "eq61_vs_sac": 0.5, "p_area_vs_sac": 0.012},
    }  # fmt: skip
    summary["random_policy_return"] = [-0.44, 4.6]
    alone = {"mean": {"sac": [0.0]}, "significant_periods": []}
    table = markdown({"targets": {"ip-dense": summary, "hopper": alone}})
    ours, seeds = table.split("The seed's")
    assert "| method | Hopper | IP |" in ours  # the seed's column order
    assert "| SimKnoT MSS | not run | **812.2 / 5, 9** (+1 more) |" in ours
    assert "| SAC | no other method run | — |" in ours
    assert "| APGT | not run | not run |" in ours
    assert "| SimKnoT MSS | **2014.9 / 944, 945** | **9998.6 / 302, 303** |" in seeds
    assert "| SAC+FBO | 182.9 / 45, 46 | 373.6 / 16, 21 |" in seeds
    assert markdown({"targets": {}}) == "No cell has run yet."
    areas = table.split("Area under the curve")[1]
    assert "| SimKnoT MSS | not run | 3.0 ± 0.2 (120 ± 7); +0.50, p 0.01 |" in areas
    assert "| SAC | not run | 2.0 ± 0.5 (90.4 ± 3.2) |" in areas
    assert "| a uniform-random policy |  | (-0.4 ± 4.6) |" in areas
    assert "transfer period" not in table  # no cell recorded its episodes
    summary["transfer_period_returns"] = {
        "simknot": {"per_seed": [250.0, 350.0], "episodes": [3, 4], "mean": 300.0, "std": 70.7},
        "sac-fbo": {"per_seed": [None, None], "episodes": [0, 0], "mean": None, "std": None},
    }
    during = markdown({"targets": {"ip-dense": summary, "hopper": alone}}).split("transfer period")
    assert "| SimKnoT MSS | not recorded | 300 ± 71 (7 episodes) |" in during[1]
    assert "| SAC+FBO | not recorded | no whole episode |" in during[1]
    assert "| SAC |" not in during[1]  # no cell of it recorded one


def _request(target_obs: list[np.ndarray], seeds: list[int]) -> ScoringRequest:
    entries = [
        SimpleNamespace(id=name, prepared=lambda neighbours: "data", source_models=lambda: "m")
        for name in ("a", "b")
    ]
    targets = [
        SimpleNamespace(obs=obs, actions=obs[:, :1], rewards=obs[:, 0], next_obs=obs)
        for obs in target_obs
    ]
    models = [SimpleNamespace(nets=SimpleNamespace(flat=torch.ones(3))) for _ in seeds]
    return ScoringRequest(
        entries, [], targets, models, seeds, ReBAConfig(),  # type: ignore[arg-type]
        SimpleNamespace(  # type: ignore[arg-type]
            similarity_actions=10, dynamics_map_config=lambda: None, hand_written_maps=True
        ),
    )  # fmt: skip


def test_shared_alignments_reuse_a_pair_only_when_its_inputs_are_the_same() -> None:
    calls: list[tuple[str, int]] = []

    def score_pair(entry_id: str, inputs: PairInputs, *args: Any) -> Any:
        calls.append((entry_id, inputs.seed))
        return SimpleNamespace(entry_id=entry_id, seed=inputs.seed)

    shared = SharedAlignments(score_pair)
    data = [np.arange(6, dtype=np.float32).reshape(3, 2), np.ones((3, 2), dtype=np.float32)]
    first = shared(_request(data, [0, 1]), lambda *a: None, lambda: False)
    assert sorted(calls) == [("a", 0), ("a", 1), ("b", 0), ("b", 1)] and shared.reused == 0
    again = shared(_request([d.copy() for d in data], [0, 1]), lambda *a: None, lambda: False)
    assert len(calls) == 4 and shared.reused == 4
    assert all(again[i][e] is first[i][e] for i in (0, 1) for e in ("a", "b"))
    changed = [data[0], data[1].copy()]
    changed[1][2, 1] = np.nextafter(np.float32(1), np.float32(2))  # one bit of seed 1's data
    shared(_request(changed, [0, 1]), lambda *a: None, lambda: False)
    assert sorted(calls[4:]) == [("a", 1), ("b", 1)] and shared.reused == 6


@pytest.mark.slow
def test_lss_reusing_mss_alignments_from_memory_or_disk_learns_as_alone(tmp_path: Path) -> None:
    kb = KnowledgeBase(tmp_path / "kb")
    sources = [TaskSpec("InvertedPendulum-v5", reward="dense"), TaskSpec("Swimmer-v5")]
    for i, task in enumerate(sources):
        trainer = SACTrainer(task, [100 + i], SACConfig(eval_every=400, eval_episodes=1))
        trainer.train(400)
        kb.add(trainer.dataset(0), trainer.policy(0), task, trainer.env_info, 0.0,
               ModelConfig(epochs=2))  # fmt: skip
        trainer.close()
    entries, target = kb.entries("continuous"), TaskSpec("InvertedDoublePendulum-v5")
    budget, seeds = budget_for("smoke", task_family(target)), [0, 1]
    shared = SharedAlignments(directory=tmp_path / "pairs")
    mss = run_cell(target, "simknot", entries, budget, seeds, shared=shared)
    lss = run_cell(target, "simknot-lss", entries, budget, seeds, shared=shared)
    # A later process (a resumed run) reads them back from the directory.
    resumed = run_cell(target, "simknot-lss", entries, budget, seeds,
                       shared=SharedAlignments(directory=tmp_path / "pairs"))  # fmt: skip
    alone = run_cell(target, "simknot-lss", entries, budget, seeds)
    assert mss["reused_alignments"] == 0 and lss["reused_alignments"] == 4
    assert alone["reused_alignments"] == 0
    assert lss["curves"] == alone["curves"] and lss["chosen"] == alone["chosen"]
    assert resumed["reused_alignments"] == 4
    assert resumed["curves"] == alone["curves"] and resumed["chosen"] == alone["chosen"]
    assert lss["curves"] != mss["curves"]  # least and most similar: the check compares something
    # Every seed's training episodes are kept: the transferred policy's returns can be read.
    start = budget.sampling_steps
    assert len(mss["episodes"]) == len(seeds)
    assert all(sum(e[2] for e in seed) <= budget.total_steps for seed in mss["episodes"])
    inside = period_returns_over_seeds(mss["episodes"], start, start + budget.transfer_steps)
    assert all(n > 0 for n in inside["episodes"]) and inside["mean"] is not None
    # A pair whose record was not written whole (a process killed while writing) is aligned again.
    records = sorted((tmp_path / "pairs").glob("*/pair.json"))
    assert len(records) == 4 and not list((tmp_path / "pairs").rglob("*.partial"))
    records[0].rename(records[0].with_suffix(".json.partial"))
    again = run_cell(target, "simknot-lss", entries, budget, seeds,
                     shared=SharedAlignments(directory=tmp_path / "pairs"))  # fmt: skip
    assert again["reused_alignments"] == 3 and again["curves"] == alone["curves"]
    assert records[0].exists()


def test_the_figure_draws_every_target_run(tmp_path: Path) -> None:
    summary = {
        "steps": [0, 1000, 2000],
        "mean": {"sac": [0.0, 5.0, 9.0], "simknot": [1.0, 6.0, 9.5]},
        "std": {"sac": [0.1, 1.0, 1.0], "simknot": [0.1, 0.5, 0.2]},
        "chosen": {"simknot": ["Swimmer-v5/default", None]},
        "periods_end": [500, 1000],
        "random_policy_return": [-1.0, 0.5],
    }
    figure({"targets": {"ip-dense": summary, "swimmer": summary}}, tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    figure({"targets": {}}, tmp_path / "none.png")
    assert not (tmp_path / "none.png").exists()
