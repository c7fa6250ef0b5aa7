"""Tables 4.2-4.4's protocol on small budgets (workers.core.value_tables)."""

from __future__ import annotations

import math

import numpy as np

from workers.core.envs import TaskSpec
from workers.core.similarity.values import value_similarity
from workers.core.tabular.qlearning import QLearningConfig, learn_from_scratch
from workers.core.value_tables import SEED_TASKS, runs_in, value_tables
from workers.reports.value_tables import render_value_tables

LAKES = {
    "FL": TaskSpec("FrozenLake-v1", {"is_slippery": False}),
    "F8": TaskSpec("FrozenLake-v1", {"map_name": "8x8", "is_slippery": False}),
    "MC": TaskSpec("MountainCar-v0", discretize="seed"),
}
SMALL = QLearningConfig(episodes=600, eval_every=100, eval_episodes=3)


def test_the_protocol_scores_ranks_and_transfers_every_pair() -> None:
    labels: list[str] = []
    tables = value_tables(LAKES, SMALL, (0, 1), (2,), labels.append)
    names = list(LAKES)
    assert len(labels) == runs_in(names) == 3 + 2 * 3 + 3 * 2
    assert labels[:3] == ["FL twins", "F8 twins", "MC twins"] and "MC -> FL" in labels
    for target in names:
        assert set(tables.state_scores[target]) == set(names)
        assert all(0.0 <= v <= 1.0 for v in tables.state_scores[target].values())
        assert sorted(tables.ranking(target)) == sorted(names)
        assert set(tables.transfer_area[target]) == set(names) - {target}
        assert "total_reward_ratio" in tables.control_reports[target]
    # The twins are learned independently: seed 0 is the source, seed 1 the target.
    twins = learn_from_scratch(LAKES["F8"], [0, 1], SMALL).q
    source_fl = learn_from_scratch(LAKES["FL"], [0], SMALL).q[0]
    expected = value_similarity(source_fl, twins[1]).state_score
    assert math.isclose(tables.state_scores["F8"]["FL"], expected)
    ranking = tables.ranking("MC", "action")
    scores = [tables.action_scores["MC"][s] for s in ranking]
    assert scores == sorted(scores, reverse=True)
    for target, row in tables.transfer_area.items():
        for source, area in row.items():
            ratio = tables.transfer_ratio(target, source)
            scratch = tables.scratch_area[target]
            assert ratio is None if scratch == 0 else math.isclose(ratio, area / scratch)
            eq = tables.eq_6_1(target, source)
            assert eq is None or math.isclose(eq, (area - scratch) / abs(scratch))


def test_the_protocol_is_reproducible_and_serialisable() -> None:
    small = {k: LAKES[k] for k in ("FL", "F8")}
    first = value_tables(small, SMALL).to_dict()
    again = value_tables(small, SMALL).to_dict()
    assert first == again
    assert first["rankings"]["FL"]["state"][0] in ("FL", "F8")
    assert np.isfinite(first["scratch_area"]["FL"])


def test_the_markdown_puts_the_seed_numbers_beside_ours() -> None:
    tables = value_tables({k: LAKES[k] for k in ("FL", "F8")}, SMALL)
    text = render_value_tables(tables)
    assert "Table 4.2" in text and "Table 4.3" in text and "Table 4.4" in text
    assert " / 0.46 |" in text  # the seed's FL-F8 state score, beside ours
    assert "| FL | FL " in text or "| FL | F8 " in text  # a ranking row
    assert "control" in text


def test_the_seed_tasks_have_the_sizes_of_table_4_1() -> None:
    from workers.core.envs import make_env

    sizes = {}
    for name, task in SEED_TASKS.items():
        env = make_env(task)
        sizes[name] = (int(env.observation_space.n), int(env.action_space.n))
        env.close()
    assert sizes == {
        "FL": (16, 4),
        "F8": (64, 4),
        "TA": (500, 6),
        "AC": (6400, 3),
        "MC": (400, 3),
        "PE": (640, 20),
    }
