"""A step's sampling phase, trained once for its transfer run and its baseline in the lane."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.lifelong.ahead import SamplingAhead, train_sampling_phase
from workers.core.lifelong.background import BaselineLane
from workers.core.lifelong.baseline import train_from_scratch
from workers.core.lifelong.shared_sampling import (
    PublishedSampling,
    SharedSamplings,
    sampling_key,
)
from workers.core.sac.events import TrainingEvent
from workers.core.transfer import budget_for

IP = TaskSpec("InvertedPendulum-v5", reward="dense")
BUDGET = budget_for({"profile": "smoke", "sampling_steps": 400, "total_steps": 900},
                    "InvertedPendulumEnv")  # fmt: skip
SEEDS = (0, 1)


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


def _plain(events: list[TrainingEvent]) -> list[tuple[object, ...]]:
    return [
        (type(e).__name__, *(f.tolist() if isinstance(f, np.ndarray) else f for f in e))
        for e in events
    ]


def test_a_baseline_continued_from_a_published_phase_is_the_baseline_trained_through(
    tmp_path: Path,
) -> None:
    through: list[TrainingEvent] = []
    expected = train_from_scratch(IP, BUDGET, SEEDS, through.append)
    share, key = SharedSamplings(tmp_path), sampling_key(IP, BUDGET, SEEDS)
    assert share.take(key) is None
    phase = train_sampling_phase(IP, BUDGET, SEEDS, BUDGET.sac_config())
    assert phase is not None
    share.publish(key, phase)
    continued: list[TrainingEvent] = []
    result = train_from_scratch(IP, BUDGET, SEEDS, continued.append, sampled=share.take(key))
    assert expected is not None and result is not None
    assert result[0] == expected[0]
    np.testing.assert_array_equal(result[1], expected[1])
    assert _plain(continued) == _plain(through)


def test_a_phase_is_published_once_and_only_whole(tmp_path: Path) -> None:
    share, key = SharedSamplings(tmp_path / "share"), "k"
    share.directory.mkdir()
    (share.directory / f"{key}.123.partial").mkdir()  # another process still writing
    assert share.take(key) is None
    first = train_sampling_phase(IP, BUDGET, (0,), BUDGET.sac_config())
    other = train_sampling_phase(IP, BUDGET, (1,), BUDGET.sac_config())
    assert first is not None and other is not None
    share.publish(key, first)
    share.publish(key, other)  # a key published already keeps its phase
    taken = share.take(key)
    assert taken is not None and taken.trainer.seeds == [0]
    assert sampling_key(IP, BUDGET, (0,)) != sampling_key(IP, BUDGET, (1,))
    share.remove()
    share.remove()  # twice is harmless
    assert not share.directory.exists()


def test_the_lane_continues_from_the_steps_phase_and_publishes_its_own(tmp_path: Path) -> None:
    expected = train_from_scratch(IP, BUDGET, SEEDS)
    published = SharedSamplings(tmp_path / "published")
    published.directory.mkdir()
    with SamplingAhead(IP, BUDGET, SEEDS, BUDGET.sac_config(), published) as ahead:
        ahead.take()  # the step's sampling ahead published its phase on the way
    key = sampling_key(IP, BUDGET, SEEDS)
    assert published.take(key) is not None
    empty = SharedSamplings(tmp_path / "empty")
    empty.directory.mkdir()
    for share, shared in ((published, True), (empty, False)):
        with BaselineLane([(IP, BUDGET, SEEDS)], share.directory) as lane:
            job = lane.job(0)
            steps, curves = job.wait(lambda event: None)
        assert job.sampling_shared is shared
        assert expected is not None and steps == expected[0]
        np.testing.assert_array_equal(curves, expected[1])
    published = empty.take(key)  # the lane published the phase it trained, for the step
    assert published is not None
    taken = PublishedSampling(published)
    sampled = taken.take()
    assert sampled.trainer.num_steps == BUDGET.sampling_steps
    with pytest.raises(RuntimeError, match="taken already"):
        taken.take()
    sampled.trainer.close()
