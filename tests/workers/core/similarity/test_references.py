"""Reference scores on a synthetic twin, and the alignment regression of issue #12.

The twin: two independent samples of one task whose reward depends on the next state and the
action. The default alignment must pass the issue's criteria on it (target-code cosine < 0.95,
reconstruction ratio < 0.7, mapped spread in [0.5, 1.5], Sim ≥ collapse + 0.05); the
seed-literal variant, whose codes go parallel, must not.
"""

import dataclasses

import numpy as np
import pytest

from tests.workers.core.similarity.synthetic import synthetic_task
from workers.core.envs.bounds import Bounds
from workers.core.knowledge import PreparedData, prepare, train_source_models
from workers.core.models import ModelConfig, Regressors
from workers.core.reba.config import ReBAConfig
from workers.core.similarity.references import (
    ConstantMap,
    EnvIdentityMap,
    IdentityMap,
    UniformMap,
    reference_scores,
)
from workers.core.transfer.pairwise import PairInputs, align_and_score, train_target_models

MODELS = ModelConfig(hidden_sizes=(32, 32), lr=3e-3, batch_size=128, epochs=40, patience=None)


@dataclasses.dataclass
class Twin:
    source: PreparedData
    target: PreparedData
    source_models: Regressors
    target_models: Regressors


@pytest.fixture(scope="module")
def twin() -> Twin:
    source, target = prepare(synthetic_task(0)), prepare(synthetic_task(1))
    return Twin(
        source,
        target,
        train_source_models(source, MODELS, seed=0),
        train_target_models(target, MODELS, seed=0),
    )


def test_reference_maps() -> None:
    y = np.random.default_rng(0).random((7, 2))
    assert np.allclose(ConstantMap(np.array([0.1, 0.2, 0.3])).y_to_x(y), [[0.1, 0.2, 0.3]] * 7)
    assert np.array_equal(IdentityMap().y_to_x(y), y.astype(np.float32))
    assert np.array_equal(IdentityMap().x_to_y(y), y.astype(np.float32))
    uniform = UniformMap(4, seed=0).y_to_x(y)
    assert uniform.shape == (7, 4) and uniform.min() >= 0.0 and uniform.max() <= 1.0
    assert np.array_equal(uniform, UniformMap(4, seed=0).y_to_x(y))  # seeded


def test_the_identity_keeps_env_units_between_other_bounds() -> None:
    source = Bounds(np.array([-2.0, 0.0]), np.array([2.0, 10.0]), ("data", "data"))
    target = Bounds(np.array([-1.0, 5.0]), np.array([1.0, 6.0]), ("space", "data"))
    identity = EnvIdentityMap(source, target)
    env_points = np.array([[0.5, 5.5], [-1.0, 6.0]])
    y = target.normalise(env_points)
    x = identity.y_to_x(y)
    assert np.allclose(source.denormalise(x), env_points, atol=1e-6)  # the same env points
    assert not np.allclose(x, y)  # which normalised coordinates do not keep
    assert np.allclose(identity.x_to_y(x), y, atol=1e-6)
    assert identity.to("cuda") is identity
    with pytest.raises(ValueError, match="one size"):
        EnvIdentityMap(source, Bounds(np.zeros(3), np.ones(3), ("data",) * 3))


def test_references_of_a_twin_are_ordered(twin: Twin) -> None:
    scores = reference_scores(twin.source, twin.target, twin.source_models, twin.target_models)
    assert set(scores) == {"collapse", "uniform", "identity", "identity_env"}
    assert scores["identity"] > scores["collapse"] + 0.05
    assert scores["identity_env"] > scores["collapse"] + 0.05
    assert scores["identity"] > scores["uniform"] + 0.05


def test_no_identity_reference_between_spaces_of_other_sizes(twin: Twin) -> None:
    narrower = dataclasses.replace(
        twin.target, obs=twin.target.obs[:, :2], next_obs=twin.target.next_obs[:, :2]
    )
    models = train_target_models(narrower, dataclasses.replace(MODELS, epochs=2), seed=0)
    scores = reference_scores(twin.source, narrower, twin.source_models, models)
    assert set(scores) == {"collapse", "uniform"}


REGRESSION = {"hidden_sizes": (32, 32), "epochs": 1, "min_updates": 800, "batch_size": 256}


def _pair(twin: Twin, variant: str):
    config = ReBAConfig.variant(variant, **REGRESSION)
    inputs = PairInputs(twin.source, twin.source_models, twin.target, twin.target_models)
    return align_and_score("twin", inputs, config)


def test_the_default_alignment_carries_information_on_a_twin(twin: Twin) -> None:
    pair = _pair(twin, "informative")
    for space in ("states", "actions"):
        d = pair.alignment.diagnostics[space]
        assert d["code_cosine"] < 0.95, space
        assert d["reconstruction_ratio"] < 0.7, space
        assert 0.5 <= d["mapped_spread"] <= 1.5, space
    assert pair.alignment.diagnostics["collapsed"] is False
    assert pair.similarity.margin is not None and pair.similarity.margin >= 0.05
    assert pair.similarity.score <= pair.similarity.reference_scores["identity"] + 0.02


def test_the_seed_literal_alignment_fails_the_same_criteria(twin: Twin) -> None:
    # Easy synthetic data: its score keeps a margin, but its codes are near-parallel (on the
    # IDP data of docs/results.md it collapses outright).
    pair = _pair(twin, "seed-literal")
    cosines = [pair.alignment.diagnostics[space]["code_cosine"] for space in ("states", "actions")]
    assert max(cosines) >= 0.95
    assert pair.alignment.diagnostics["collapsed"] is True
