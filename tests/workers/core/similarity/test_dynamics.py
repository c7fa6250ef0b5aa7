"""Eq. 5.12 end to end on a synthetic continuous task: data → models → ReBA → similarity."""

import dataclasses

import numpy as np
import pytest

from tests.workers.core.similarity.synthetic import N_ROWS, synthetic_task
from workers.core.knowledge import PreparedData, prepare, train_source_models
from workers.core.models import ModelConfig, Regressors
from workers.core.reba.config import ReBAConfig
from workers.core.seeding import Stream, numpy_generator
from workers.core.similarity import dynamics, dynamics_similarity
from workers.core.similarity.dynamics import SimilarityResult
from workers.core.transfer.pairwise import PairAlignment, align, train_target_models

MODELS = ModelConfig(hidden_sizes=(32, 32), lr=3e-3, batch_size=128, epochs=40, patience=None)
# Short ReBA runs map target states poorly into the source unless the latent-norm term is off
# (measured: the self-vs-shuffled margin is >= 0.15 over 4 data x 3 training seeds like this).
REBA = ReBAConfig(hidden_sizes=(32, 32), epochs=10, batch_size=128, lambdas=(1, 1, 1, 0.5, 0))


@dataclasses.dataclass
class World:
    source: PreparedData
    shuffled: PreparedData
    source_models: Regressors
    self_models: Regressors
    shuffled_models: Regressors
    self_alignment: PairAlignment
    shuffled_alignment: PairAlignment

    def self_score(self, seed: int = 0, n_actions: int = 10):
        a = self.self_alignment
        return dynamics_similarity(
            self.source, a.states, a.actions, self.source_models, self.self_models, n_actions, seed
        )

    def shuffled_score(self, seed: int = 0):
        a = self.shuffled_alignment
        return dynamics_similarity(
            self.shuffled, a.states, a.actions, self.source_models, self.shuffled_models, 10, seed
        )


@pytest.fixture(scope="module")
def world() -> World:
    source = prepare(synthetic_task())
    shuffled = prepare(synthetic_task(0, np.random.default_rng(1).permutation(N_ROWS)))
    return World(
        source,
        shuffled,
        train_source_models(source, MODELS, seed=0),
        train_target_models(source, MODELS, seed=0),
        train_target_models(shuffled, MODELS, seed=0),
        align(source, source, REBA, seed=0),
        align(source, shuffled, REBA, seed=0),
    )


def test_the_prepared_task_is_normalised(world: World) -> None:
    for data in (world.source, world.shuffled):
        assert len(data) == N_ROWS and data.obs_dim == 3 and data.act_dim == 2
        assert data.bounds.actions.source == ("space", "space")
        assert data.bounds.obs.source == ("data",) * 3
        for values in (data.obs, data.actions, data.rewards, data.next_obs):
            assert values.min() >= 0.0 and values.max() <= 1.0
    assert sorted(world.source.rewards.tolist()) == sorted(world.shuffled.rewards.tolist())


def test_a_task_is_more_similar_to_itself_than_to_its_reward_shuffled_copy(world: World) -> None:
    same, shuffled = world.self_score(), world.shuffled_score()
    assert same.score > shuffled.score + 0.05
    assert 0.0 < shuffled.score < same.score <= 1.0


def test_result_fields(world: World) -> None:
    result = world.self_score(n_actions=4)
    assert result.score == 1.0 - result.mean_reward_gap
    assert result.n_rows == N_ROWS and result.n_actions == 4
    assert result.to_dict() == {
        "score": result.score,
        "mean_reward_gap": result.mean_reward_gap,
        "n_rows": N_ROWS,
        "n_actions": 4,
        "reference_scores": {},
        "margin": None,
        "mapping": "reba",
        "learned_score": result.score,
        "dynamics_errors": {},
    }
    assert SimilarityResult.from_dict(result.to_dict()) == result
    with_errors = dataclasses.replace(result, dynamics_errors={"reba": 0.9, "dynamics": None})
    assert SimilarityResult.from_dict(with_errors.to_dict()) == with_errors
    with_references = dataclasses.replace(result, reference_scores={"collapse": 0.25})
    assert with_references.margin == pytest.approx(result.score - 0.25)
    assert SimilarityResult.from_dict(with_references.to_dict()) == with_references


def test_the_gap_is_eq_5_12_recomputed_action_by_action(world: World) -> None:
    states, actions = world.self_alignment.states, world.self_alignment.actions
    target, seed, n_actions = world.source, 3, 5
    sampled_y = numpy_generator(seed, Stream.EVALUATION).random((n_actions, 2), dtype=np.float32)
    sampled_x = actions.y_to_x(sampled_y)  # A_x = f_A⁻¹(g_A(A_y))
    s_x, a_x = states.y_to_x(target.obs), actions.y_to_x(target.actions)
    next_x = world.source_models.predict("transition", np.concatenate([s_x, a_x], axis=1))
    gaps = []
    for a_prime_x, a_prime_y in zip(sampled_x, sampled_y, strict=True):
        r_x = world.source_models.predict(
            "reward", np.concatenate([next_x, np.tile(a_prime_x, (N_ROWS, 1))], axis=1)
        )
        r_y = world.self_models.predict(
            "reward", np.concatenate([target.next_obs, np.tile(a_prime_y, (N_ROWS, 1))], axis=1)
        )
        gaps.append(np.abs(r_x.astype(np.float64) - r_y).mean())
    result = world.self_score(seed=seed, n_actions=n_actions)
    assert result.mean_reward_gap == pytest.approx(float(np.mean(gaps)), rel=1e-4)


def test_chunking_does_not_change_the_result(world: World, monkeypatch) -> None:
    whole = world.self_score()
    monkeypatch.setattr(dynamics, "ROWS_PER_CHUNK", 333)
    chunked = world.self_score()
    assert chunked.mean_reward_gap == pytest.approx(whole.mean_reward_gap, rel=1e-5)


def test_deterministic_for_a_fixed_seed(world: World) -> None:
    assert world.self_score(seed=5) == world.self_score(seed=5)
    assert world.self_score(seed=5).mean_reward_gap != world.self_score(seed=6).mean_reward_gap


def test_invalid_arguments(world: World) -> None:
    with pytest.raises(ValueError, match="n_actions"):
        world.self_score(n_actions=0)
    empty = dataclasses.replace(
        world.source,
        obs=world.source.obs[:0],
        actions=world.source.actions[:0],
        rewards=world.source.rewards[:0],
        next_obs=world.source.next_obs[:0],
    )
    a = world.self_alignment
    with pytest.raises(ValueError, match="empty"):
        dynamics_similarity(empty, a.states, a.actions, world.source_models, world.self_models)
