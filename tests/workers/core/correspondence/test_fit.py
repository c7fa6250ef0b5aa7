import numpy as np
import pytest

from tests.workers.core.correspondence.conftest import TwinData
from workers.core.correspondence.affine import AffineMap
from workers.core.correspondence.dynamics_error import dynamics_error
from workers.core.correspondence.fit import (
    DynamicsMapConfig,
    fit_dynamics_map,
    sampling_phase_of,
)
from workers.core.envs.twins import twin_transform
from workers.core.stopping import StoppedError

TWINS = "workers.core.envs.twins"
QUICK = DynamicsMapConfig(random_starts=1)


def _state_error(data: TwinData, variant: str, mapped: np.ndarray) -> float:
    """Mean gap to the twin's true map or to its mirror image, whichever is nearer.

    InvertedPendulum is symmetric: with every state and the action negated it is the same
    task, so the mirror of the true map respects the dynamics as well and carries the skill.
    """
    target, bounds = data.targets[variant], data.source.bounds.obs
    transform = twin_transform(f"{TWINS}:InvertedPendulum-{variant}-v0")
    env_units = transform.source_obs(target.bounds.obs.denormalise(target.obs))
    images = (bounds.normalise(env_units), bounds.normalise(-env_units))
    return min(float(np.abs(mapped - image).mean()) for image in images)


@pytest.mark.parametrize("variant", ["shuffled", "padded"])
def test_the_fit_finds_the_twins_map(pendulum_twins: TwinData, variant: str) -> None:
    target = pendulum_twins.targets[variant]
    fitted = fit_dynamics_map(pendulum_twins.source, pendulum_twins.models, target, QUICK, 0)
    error = _state_error(pendulum_twins, variant, fitted.states.y_to_x(target.obs))
    assert error < 0.1, fitted.summary()
    identity_like = {"identity"} & set(fitted.starts)
    assert fitted.start in fitted.starts and not identity_like - set(fitted.starts)
    assert fitted.error.ratio == min(s["ratio"] for s in fitted.starts.values() if s["ratio"])


def test_the_fit_beats_the_identity_on_the_shuffled_twin(pendulum_twins: TwinData) -> None:
    target = pendulum_twins.targets["shuffled"]
    fitted = fit_dynamics_map(pendulum_twins.source, pendulum_twins.models, target, QUICK, 0)
    models = pendulum_twins.models
    identity = dynamics_error(target, AffineMap.identity(4), AffineMap.identity(1), models)
    fitted_error = dynamics_error(target, fitted.states, fitted.actions, models)
    assert identity.ratio > 3 * fitted_error.ratio, (identity, fitted_error)
    assert fitted.error.ratio <= fitted.starts["identity"]["ratio"]


def test_the_fit_stops_when_asked(pendulum_twins: TwinData) -> None:
    with pytest.raises(StoppedError):
        fit_dynamics_map(
            pendulum_twins.source, pendulum_twins.models, pendulum_twins.targets["shuffled"],
            QUICK, 0, should_stop=lambda: True,
        )  # fmt: skip


def test_the_source_is_matched_on_its_own_sampling_phase(pendulum_twins: TwinData) -> None:
    source = pendulum_twins.source  # 4,000 rows, oldest first
    head = sampling_phase_of(source, 1000)
    np.testing.assert_array_equal(head.obs, source.obs[:1000])
    np.testing.assert_array_equal(head.next_obs, source.next_obs[:1000])
    assert sampling_phase_of(source, 2000) is source  # a short run is all early data


def test_a_refined_fit_still_runs_and_ranks_its_starts(pendulum_twins: TwinData) -> None:
    refined = DynamicsMapConfig(updates=20, random_starts=1)
    target = pendulum_twins.targets["shuffled"]
    fitted = fit_dynamics_map(pendulum_twins.source, pendulum_twins.models, target, refined, 0)
    assert set(fitted.starts) == {"matched", "matched-flipped", "identity", "random-0"}
    two_way = {name: s["two_way_ratio"] for name, s in fitted.starts.items()}
    assert two_way[fitted.start] == min(r for r in two_way.values() if r is not None)


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="holdout"):
        DynamicsMapConfig(holdout=1.0)
    assert DynamicsMapConfig.from_dict(QUICK.to_dict()) == QUICK
