import gymnasium as gym
import numpy as np
import pytest

from workers.core.envs import TaskSpec
from workers.core.transfer.skill_check import (
    REFERENCE_EPISODES,
    REFERENCES,
    SkillCheck,
    beats,
    beats_all,
    check_transferred_skill,
    reference_returns,
    returns_within,
)

PENDULUM = TaskSpec("InvertedPendulum-v5")  # +1 per step alive: a return is a length


def test_returns_within_keeps_only_episodes_wholly_inside_the_period() -> None:
    episodes = [
        (310, 1.0, 20),  # began at step 291, in the sampling period
        (330, 2.0, 20),  # steps 311-330
        (500, 3.0, 170),  # steps 331-500: the period's last step
        (520, 4.0, 20),  # ends after it
    ]
    assert returns_within(episodes, 310, 500) == [2.0, 3.0]
    assert returns_within(episodes, 290, 500) == [1.0, 2.0, 3.0]
    assert returns_within(episodes, 0, 100) == []


def test_beats_is_a_one_sided_test_that_needs_two_values_a_side() -> None:
    reference = [float(v) for v in range(10)]
    verdict, p = beats([100.0, 101.0, 99.0], reference)
    assert verdict is True and p is not None and p < 1e-3
    verdict, p = beats([4.0, 5.0, 4.5], reference)  # the reference's own level
    assert verdict is False and p is not None and p > 0.05
    verdict, p = beats([-50.0, -51.0], reference)  # worse: one-sided, not significant
    assert verdict is False and p is not None and p > 0.5
    assert beats([100.0], reference) == (None, None)
    assert beats([1.0, 2.0], [3.0]) == (None, None)
    assert beats([5.0, 5.0], [1.0, 1.0]) == (True, None)  # no spread: the means decide
    assert beats([1.0, 1.0], [1.0, 1.0]) == (False, None)


def test_beating_the_trivial_policies_means_beating_each() -> None:
    # HalfCheetah's case: acting less than a random policy beats it on control cost alone.
    references = {"random": [-260.0, -250.0, -270.0], "constant": [-1.0, -0.5, -1.5]}
    verdict, p = beats_all([-180.0, -170.0, -190.0], references)
    assert verdict is False and p is not None and p > 0.5  # the constant's p decides
    verdict, p = beats_all([300.0, 320.0, 310.0], references)
    assert verdict is True and p is not None and p < 0.05
    assert beats_all([300.0], references) == (None, None)


def test_the_references_are_seeded_state_blind_policies() -> None:
    random = reference_returns(PENDULUM, REFERENCES["random"], 5, seed=3)
    assert random == reference_returns(PENDULUM, REFERENCES["random"], 5, seed=3)
    assert random != reference_returns(PENDULUM, REFERENCES["random"], 5, seed=4)
    assert all(1 <= r < 100 for r in random)  # a random policy drops the pole within steps
    constant = reference_returns(PENDULUM, REFERENCES["constant"], 5, seed=3)
    assert all(1 <= r < 100 for r in constant)  # no force at all: the pole falls too
    centre = REFERENCES["constant"](_box(low=[-3.0, 0.0], high=[3.0, 1.0]))()
    np.testing.assert_array_equal(centre, [0.0, 0.5])


def _box(low: list[float], high: list[float]) -> gym.spaces.Box:
    return gym.spaces.Box(np.array(low, np.float32), np.array(high, np.float32))


def test_the_check_tells_a_skilled_seed_from_an_unskilled_one() -> None:
    period = (300, 3300)
    skilled = [(1300, 1000.0, 1000), (2300, 1000.0, 1000), (3300, 1000.0, 1000)]
    unskilled = [(300 + 5 * k, 5.0 + k % 3, 5) for k in range(1, 40)]
    check = check_transferred_skill(PENDULUM, [skilled, unskilled, []], period, seed=0)
    assert set(check.references) == {"random", "constant"}
    assert all(len(r) == REFERENCE_EPISODES for r in check.references.values())
    assert check.returns[0] == [1000.0] * 3 and len(check.returns[1]) == 39
    assert check.beats_trivial == [True, False, None]
    assert (check.measured, check.carried) == (2, 1)
    assert check.warning() is None  # one seed carried the skill
    record = check.to_dict()
    assert record["period"] == [300, 3300] and record["mean_returns"][2] is None
    assert record["seeds_beating_trivial"] == 1 and record["warning"] is None
    assert set(record["references"]["constant"]) == {"returns", "mean", "std"}


def test_the_warning_names_every_measured_seed_and_each_reference() -> None:
    references = {"random": [1.0, 2.0, 3.0], "constant": [0.0, 0.0]}
    check = SkillCheck((0, 10), [[1.0, 2.0], [3.0]], references, [False, None], [0.7, None])
    warning = check.warning()
    assert warning is not None and "no better than a trivial policy" in warning
    assert "1.5 per seed against random 2 ± 1, constant 0 ± 0" in warning
    none_measured = SkillCheck((0, 10), [[1.0]], references, [None], [None])
    assert none_measured.warning() is None and none_measured.to_dict()["seeds_measured"] == 0


@pytest.mark.parametrize("episodes", [0, 1])
def test_a_reference_needs_two_episodes(episodes: int) -> None:
    with pytest.raises(ValueError, match="at least 2 episodes"):
        check_transferred_skill(PENDULUM, [[]], (0, 30), seed=0, reference_episodes=episodes)
