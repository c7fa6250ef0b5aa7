"""The realised-transfer matrix: Eq. 6.1 per (target, forced source), ρ and regret."""

import pytest

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.transfer.matrix import (
    SCRATCH,
    PairOutcome,
    realised_transfer,
    summarise_matrix,
    summarise_target,
    transfer_matrix,
)


def _pair(areas: list[float], similarity: list[float] | None) -> PairOutcome:
    margins = None if similarity is None else [s - 0.5 for s in similarity]
    collapsed = None if similarity is None else [False] * len(areas)
    return PairOutcome(areas, [1000.0] * len(areas), similarity, margins, collapsed)


def test_realised_transfer_is_eq_6_1_per_seed() -> None:
    scratch = _pair([100.0, -50.0], None)
    assert realised_transfer(_pair([150.0, -25.0], [0.9, 0.9]), scratch) == [0.5, 0.5]
    near_zero = _pair([0.0001, 10.0], None)  # |scratch| ≤ 1e-3 × scale: undefined
    assert realised_transfer(_pair([5.0, 20.0], [0.9, 0.9]), near_zero) == [None, 1.0]


def test_a_row_ranks_similarity_against_realised_transfer() -> None:
    pairs = {
        SCRATCH: _pair([100.0, 100.0], None),
        "a": _pair([200.0, 180.0], [0.9, 0.8]),  # most similar, gains 0.9 on average
        "b": _pair([300.0, 300.0], [0.7, 0.7]),  # gains the most: 2.0
        "c": _pair([50.0, 50.0], [0.4, 0.5]),  # least similar, hurts: -0.5
    }
    row = summarise_target("t", pairs)
    assert row["chosen"] == "a" and row["best"] == "b"
    assert row["regret"] == pytest.approx(2.0 - 0.9)
    assert row["cells"]["a"]["similarity"] == pytest.approx(0.85)
    assert row["cells"]["a"]["similarity_std"] == pytest.approx(0.05)
    assert row["cells"]["a"]["realised"] == pytest.approx(0.9)
    assert row["cells"]["a"]["margin"] == pytest.approx(0.35)
    assert row["spearman"] == pytest.approx(0.5)  # ranks (3, 2, 1) against (2, 3, 1)
    assert row["scratch_total_reward"] == 100.0
    assert row["cells"]["a"]["seeds_beating_trivial"] is None  # not measured by these pairs
    # The trivial reference: a source drawn at random regrets (1.1 + 0 + 2.5) / 3 on average
    # and is the best one time in three.
    assert row["random_choice_regret"] == pytest.approx(1.2)
    assert row["random_choice_is_best"] == pytest.approx(1 / 3)
    perfect = summarise_target("u", {**pairs, "b": _pair([300.0, 300.0], [0.95, 0.95])})
    assert perfect["spearman"] == pytest.approx(1.0) and perfect["regret"] == 0.0
    matrix = summarise_matrix([row, perfect])
    assert matrix["mean_spearman"] == pytest.approx(0.75)
    assert matrix["mean_regret"] == pytest.approx(0.55)
    assert matrix["chosen_is_best"] == 1 and matrix["targets"] == 2
    assert matrix["mean_random_choice_regret"] == pytest.approx(1.2)
    assert matrix["random_choice_is_best"] == pytest.approx(2 / 3)


def test_two_sources_have_no_rank_correlation() -> None:
    pairs = {SCRATCH: _pair([1.0], None), "a": _pair([2.0], [0.9]), "b": _pair([3.0], [0.8])}
    assert summarise_target("t", pairs)["spearman"] is None


def test_the_matrix_runs_every_pair_at_the_smoke_budget(pendulum_kb: KnowledgeBase) -> None:
    entries = pendulum_kb.entries()
    sources = {f"e{i}": e for i, e in enumerate(entries)}
    seen: list[tuple[str, str]] = []
    matrix = transfer_matrix(
        {"ip": TaskSpec("InvertedPendulum-v5", reward="dense")},
        sources,
        "smoke",
        [0, 1],
        on_pair=lambda target, source: seen.append((target, source)),
    )
    assert seen == [("ip", SCRATCH), ("ip", "e0"), ("ip", "e1")]
    (row,) = matrix["rows"]
    assert set(row["cells"]) == {"e0", "e1"}
    for cell in row["cells"].values():
        assert 0.0 < cell["similarity"] <= 1.0
        assert len(cell["realised_per_seed"]) == 2
        # Every forced source's transferred policy is checked against a random policy.
        assert set(cell["reference_returns"]) == {"random", "constant"}
        assert cell["seeds_beating_trivial"] in (0, 1, 2)
    assert row["chosen"] in sources
    # IP against its own entry (same spaces) may act through the identity; IDP's cannot.
    assert row["cells"]["e1"]["identity_seeds"] == 0
    assert row["cells"]["e0"]["identity_seeds"] in (0, 1, 2)


def test_a_cell_counts_the_seeds_whose_transferred_policy_beat_the_trivial_ones() -> None:
    skilled = PairOutcome(
        [200.0, 180.0], [1000.0] * 2, [0.9, 0.8], [0.1, 0.1], [False, False],
        [950.0, None], [True, None], {"random": 12.0, "constant": 30.0},
    )  # fmt: skip
    record = PairOutcome.from_dict(skilled.to_dict())  # as a child job's result holds it
    cell = summarise_target("t", {SCRATCH: _pair([100.0, 100.0], None), "a": record})
    assert cell["cells"]["a"]["transferred_return"] == 950.0
    assert cell["cells"]["a"]["reference_returns"] == {"random": 12.0, "constant": 30.0}
    assert cell["cells"]["a"]["seeds_beating_trivial"] == 1
    assert cell["cells"]["a"]["identity_seeds"] == 0  # recorded before the identity competed


def test_a_cell_counts_the_seeds_that_acted_through_the_identity() -> None:
    pair = PairOutcome(
        [200.0, 180.0], [1000.0] * 2, [0.9, 0.8], [0.1, 0.1], [False, True],
        None, None, None, ["identity", "reba"],
    )  # fmt: skip
    record = PairOutcome.from_dict(pair.to_dict())
    cell = summarise_target("t", {SCRATCH: _pair([100.0, 100.0], None), "a": record})
    assert cell["cells"]["a"]["identity_seeds"] == 1
    assert cell["cells"]["a"]["collapsed"] is True  # the learned map of the second seed
