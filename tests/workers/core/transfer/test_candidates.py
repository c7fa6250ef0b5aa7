"""The identity as a candidate map beside ReBA's: scoring, recording, and acting through it."""

import dataclasses

import numpy as np
import pytest

from workers.core.correspondence.affine import AffineMap
from workers.core.dataset import DatasetBounds
from workers.core.envs import TaskSpec
from workers.core.envs.bounds import Bounds
from workers.core.knowledge import KnowledgeBase
from workers.core.reba.alignment import AlignmentHistory, SpaceAlignment
from workers.core.reba.config import ReBAConfig
from workers.core.similarity.dynamics import SimilarityResult
from workers.core.similarity.references import EnvIdentityMap, IdentityMap
from workers.core.transfer import TransferredPolicy, TransferRequest, run_transfer
from workers.core.transfer.candidates import CANDIDATES, best_map, prefer_best_map, transfer_maps
from workers.core.transfer.cells import cell_details
from workers.core.transfer.pairwise import PairAlignment, PairResult

TARGET = TaskSpec("InvertedPendulum-v5", reward="dense")
BOUNDS = DatasetBounds(*(Bounds(np.zeros(2), np.ones(2), ("data",) * 2) for _ in range(3)))
NETS = SpaceAlignment(2, 2, ReBAConfig(hidden_sizes=(4,)))
COLLAPSED = {
    "states": {"reconstruction_ratio": 1.0, "mapped_spread": 0.0, "code_cosine": 1.0,
               "collapsed": True},
    "actions": {"reconstruction_ratio": 0.1, "mapped_spread": 1.0, "code_cosine": 0.5,
                "collapsed": False},
    "collapsed": True,
}  # fmt: skip


def _similarity(
    score: float, identity: float | None, identity_env: float | None = None
) -> SimilarityResult:
    references = {"collapse": 0.7, "uniform": 0.3}
    if identity is not None:
        references["identity"] = identity
        references["identity_env"] = identity if identity_env is None else identity_env
    return SimilarityResult(score, 1.0 - score, 100, 10, references)


def _pair(score: float, identity: float | None, identity_env: float | None = None) -> PairResult:
    alignment = PairAlignment(NETS, NETS, AlignmentHistory(), AlignmentHistory(), 0.0, COLLAPSED)
    return PairResult("e", _similarity(score, identity, identity_env), alignment)


def test_the_env_identity_wins_where_it_scores_higher() -> None:
    better = best_map(_similarity(0.80, 0.95, 0.90))
    assert (better.mapping, better.score, better.learned_score) == ("identity_env", 0.90, 0.80)
    assert better.mean_reward_gap == pytest.approx(0.10)
    assert better.margin == pytest.approx(0.90 - 0.7)  # over the same collapse reference
    stretched = _similarity(0.80, 0.95, 0.75)  # the normalised identity is no candidate
    assert best_map(stretched) is stretched
    worse = _similarity(0.80, 0.75, 0.70)
    assert best_map(worse) is worse
    tied = _similarity(0.80, 0.80, 0.80)
    assert best_map(tied) is tied  # the learned map keeps a tie
    other_sizes = _similarity(0.80, None)
    assert best_map(other_sizes) is other_sizes
    assert best_map(better) is better  # already decided


def test_the_choice_is_recorded_and_read_back() -> None:
    better = best_map(_similarity(0.80, 0.90))
    values = better.to_dict()
    assert values["mapping"] == "identity_env" and values["learned_score"] == 0.80
    assert SimilarityResult.from_dict(values) == better
    learned = _similarity(0.80, 0.75)
    assert learned.to_dict()["learned_score"] == 0.80 and learned.to_dict()["mapping"] == "reba"
    assert SimilarityResult.from_dict(learned.to_dict()) == learned
    older = {k: v for k, v in learned.to_dict().items() if k not in ("mapping", "learned_score")}
    assert SimilarityResult.from_dict(older) == learned  # results recorded before the choice


def test_a_cell_counts_identity_seeds_and_their_collapse_does_not_warn() -> None:
    pairs = [prefer_best_map(_pair(0.80, 0.90)), prefer_best_map(_pair(0.70, 0.60))]
    assert [p.similarity.mapping for p in pairs] == ["identity_env", "reba"]
    details = cell_details(pairs)
    assert details["identity_seeds"] == 1
    assert details["collapsed"] is True  # the second seed acts through its collapsed map
    alone = cell_details(pairs[:1])
    assert alone["identity_seeds"] == 1
    assert alone["collapsed"] is False  # nothing acts through the collapsed alignment
    assert alone["diagnostics"]["states"]["collapsed"] is True  # which is still reported


def test_algorithm_2_acts_through_the_map_that_won(pendulum_kb: KnowledgeBase) -> None:
    entry = pendulum_kb.entries()[0]  # InvertedPendulum (dense), as the target
    source_bounds = entry.bounds()
    target_bounds = dataclasses.replace(
        source_bounds,
        obs=Bounds(source_bounds.obs.low * 2 - 0.1, source_bounds.obs.high * 3 + 0.2,
                   source_bounds.obs.source),
    )  # fmt: skip  # the target's own data range: another normalisation
    obs = entry.dataset().obs[:50]
    env = prefer_best_map(_pair(0.80, 0.82, 0.90))
    states, actions = transfer_maps(env, source_bounds, target_bounds)
    assert isinstance(states, EnvIdentityMap) and isinstance(actions, EnvIdentityMap)
    acting = TransferredPolicy(entry.policy(), states, actions, source_bounds, target_bounds)
    assert np.allclose(acting(obs), entry.policy().act(obs), atol=1e-5)  # the source's own
    rescaled = dataclasses.replace(env, similarity=dataclasses.replace(
        env.similarity, mapping="identity"))  # fmt: skip  # recorded by bd8a71a's rule
    states, actions = transfer_maps(rescaled, source_bounds, target_bounds)
    assert isinstance(states, IdentityMap) and isinstance(actions, IdentityMap)
    acting = TransferredPolicy(entry.policy(), states, actions, source_bounds, target_bounds)
    stretched = source_bounds.obs.denormalise(target_bounds.obs.normalise(obs))
    assert np.allclose(acting(obs), entry.policy().act(stretched), atol=1e-5)
    learned = _pair(0.80, 0.75)
    assert transfer_maps(learned, source_bounds, target_bounds) == (NETS, NETS)
    unknown = dataclasses.replace(learned, similarity=dataclasses.replace(
        learned.similarity, mapping="oracle"))  # fmt: skip
    with pytest.raises(ValueError, match="unknown mapping 'oracle'"):
        transfer_maps(unknown, source_bounds, target_bounds)


def test_a_transfer_run_scores_each_pair_with_the_better_map(pendulum_kb: KnowledgeBase) -> None:
    """Without dynamics maps, Eq. 5.12 picks between the learned map and the identity."""
    by_score = {"profile": "smoke", "dynamics_map": False}
    both = run_transfer(TransferRequest(TARGET, pendulum_kb.entries(), "simknot", by_score, [0, 1]))
    learned = run_transfer(
        TransferRequest(
            TARGET,
            pendulum_kb.entries(),
            "simknot",
            {**by_score, "identity_candidate": False},
            [0, 1],
        )
    )
    twin, other = (e.id for e in pendulum_kb.entries())  # IP (4 / 1 variables), IDP (9 / 1)
    for row_both, row_learned, chosen in zip(
        both.similarity, learned.similarity, both.chosen, strict=True
    ):
        assert row_learned[twin].similarity.mapping == "reba"
        plain = row_learned[twin].similarity
        candidates = {"reba": plain.score, "identity_env": plain.reference_scores["identity_env"]}
        expected = max(candidates, key=lambda n: (candidates[n], n == "reba"))
        assert row_both[twin].similarity.mapping == expected
        assert row_both[twin].similarity.score == candidates[expected]
        assert row_both[other].similarity == row_learned[other].similarity  # no identity: 9 ≠ 4
        scores = {k: r.similarity.score for k, r in row_both.items()}
        assert chosen == max(scores, key=scores.__getitem__)
    summary = both.summary()["similarity"][0][twin]
    assert summary["mapping"] in ("reba", "identity_env")
    assert "learned_score" in summary
    assert both.budget.identity_candidate and not learned.budget.identity_candidate


def test_with_dynamics_maps_the_map_that_respects_the_dynamics_wins(
    pendulum_kb: KnowledgeBase,
) -> None:
    result = run_transfer(
        TransferRequest(TARGET, pendulum_kb.entries(), "simknot", "smoke", [0, 1])
    )
    assert result.budget.dynamics_map
    twin = pendulum_kb.entries()[0].id  # IP, the target's own task
    for row in result.similarity:
        for entry_id, pair in row.items():
            similarity = pair.similarity
            # the twin has the env-unit identity, IDP the mappings file's hand-written maps
            other = "identity_env" if entry_id == twin else "hand_written"
            assert set(similarity.dynamics_errors) == {"reba", "dynamics", other}
            assert pair.alignment.dynamics is not None
            assert "dynamics" in similarity.reference_scores
            errors = {k: v for k, v in similarity.dynamics_errors.items() if v is not None}
            winner = similarity.mapping
            if entry_id == twin:
                assert winner == "identity_env" or errors[winner] == min(errors.values())
            else:  # a hand-written map between two bodies wins its pair
                assert winner == "hand_written" and pair.alignment.hand_written is not None
            if winner != "reba":
                assert similarity.score == similarity.reference_scores[winner]
    summary = result.summary()["similarity"][0][twin]
    assert "dynamics_errors" in summary and summary["mapping"] in (
        "reba",
        "identity_env",
        "dynamics",
    )


def test_a_hand_written_map_wins_its_pair_unless_the_env_identity_does(tmp_path) -> None:
    maps = (AffineMap.identity(2), AffineMap(np.full((2, 2), 0.5), np.zeros(2)))
    alignment = PairAlignment(
        NETS, NETS, AlignmentHistory(), AlignmentHistory(), 0.0, COLLAPSED, hand_written=maps
    )
    references = {"collapse": 0.7, "uniform": 0.3, "dynamics": 0.9, "hand_written": 0.6}
    errors = {"reba": 0.9, "dynamics": 0.1, "hand_written": 1.4}  # worse than "nothing moves"
    similarity = SimilarityResult(0.8, 0.2, 100, 10, references, dynamics_errors=errors)
    pair = prefer_best_map(PairResult("e", similarity, alignment), CANDIDATES)
    assert (pair.similarity.mapping, pair.similarity.score) == ("hand_written", 0.6)
    assert transfer_maps(pair, BOUNDS, BOUNDS) == maps
    assert best_map(similarity, ("dynamics",)).mapping == "dynamics"  # not allowed: the fit
    twin = {**references, "identity_env": 0.7}
    with_identity = {**errors, "identity_env": 0.11}
    identity = SimilarityResult(0.8, 0.2, 100, 10, twin, dynamics_errors=with_identity)
    assert best_map(identity, CANDIDATES).mapping == "identity_env"
    loaded = PairAlignment.load(alignment.save(tmp_path))
    assert loaded.hand_written is not None
    for kept, made in zip(loaded.hand_written, maps, strict=True):
        assert np.array_equal(kept.matrix, made.matrix) and np.array_equal(kept.bias, made.bias)
    without = PairAlignment.load(
        PairAlignment(NETS, NETS, AlignmentHistory(), AlignmentHistory(), 0.0).save(tmp_path / "b")
    )
    assert without.hand_written is None
    with pytest.raises(ValueError, match="hand-written maps its alignment lacks"):
        transfer_maps(dataclasses.replace(pair, alignment=without), BOUNDS, BOUNDS)
