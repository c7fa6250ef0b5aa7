"""``CurveRecorder``: what a training's events become in requests, against a fake client."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.workers.jobs.fake_client import FakeClient, fake_run
from workers.client import METRIC_CHUNK
from workers.core.sac.events import EpisodeEvent, EvaluationEvent, ProgressEvent
from workers.jobs.recording import CurveRecorder, MetricsSender


def evaluation(step: int, returns: list[list[float]]) -> EvaluationEvent:
    values = np.array(returns, dtype=np.float64)
    return EvaluationEvent(step, values, np.ones_like(values, dtype=np.int64))


def test_one_run_per_seed_records_its_seed_config_and_versions(tmp_path: Path) -> None:
    run, client = fake_run({"kind": "train"}, tmp_path)
    with CurveRecorder(run, "train", [3, 4], 100, {"lr": 0.1}) as recorder:
        pass
    runs = client.named("run")
    assert recorder.run_ids == [1, 2] and [r["seed"] for r in runs] == [3, 4]
    assert all(r["config"] == {"lr": 0.1, "seed": r["seed"]} for r in runs)
    assert all({"git", "packages", "python"} <= set(r["info"]) for r in runs)
    assert all((r["info"]["kind"], r["info"]["job_id"]) == ("train", 7) for r in runs)


def test_evaluations_post_the_curve_and_flush_the_episodes_seen_so_far(tmp_path: Path) -> None:
    run, client = fake_run({"kind": "train"}, tmp_path)
    with CurveRecorder(run, "train", [0, 1], 100, {}) as recorder:
        recorder(EpisodeEvent(0, 0, 10, 5.0, 10))
        recorder(EpisodeEvent(1, 1, 12, 7.0, 12))
        recorder(EpisodeEvent(0, 0, 10, 6.0, 10))  # the same step twice: the last one counts
        recorder(evaluation(20, [[1.0, 3.0], [4.0, 4.0]]))
        recorder(EpisodeEvent(0, 0, 30, 8.0, 20))  # after the last evaluation: sent on close
    posted = client.series()
    assert posted[(1, "episode_return")] == [(20, 2.0)]
    assert posted[(2, "episode_return")] == [(20, 4.0)]
    assert posted[(1, "episode_return_std")] == [(20, 1.0)]
    assert posted[(1, "train_episode_return")] == [(10, 6.0), (30, 8.0)]
    assert posted[(2, "train_episode_return")] == [(12, 7.0)]


def test_progress_adds_up_the_training_segments(tmp_path: Path) -> None:
    run, _ = fake_run({"kind": "transfer"}, tmp_path)
    with CurveRecorder(run, "transfer", [0], 1000, {}, progress_span=(0.2, 1.0)) as recorder:
        recorder(ProgressEvent("sampling", 300, 300))
        assert (run.phase, run.progress) == ("sampling", pytest.approx(0.2 + 0.8 * 0.3))
        recorder(ProgressEvent("aligning", 1, 2))  # not a training phase: no env steps
        assert (run.phase, run.progress) == ("aligning", pytest.approx(0.2 + 0.8 * 0.3))
        recorder(ProgressEvent("transfer", 200, 200))
        assert run.progress == pytest.approx(0.2 + 0.8 * 0.5)


def test_a_batch_over_the_chunk_goes_through_the_chunking_client(tmp_path: Path) -> None:
    run, client = fake_run({"kind": "train"}, tmp_path)
    sender = MetricsSender(run)
    steps = list(range(METRIC_CHUNK + 1))
    sender.post(5, [{"key": "loss", "steps": steps, "values": [0.0] * len(steps)}])
    sender.post(5, [{"key": "loss", "steps": [METRIC_CHUNK + 1], "values": [1.0]}])
    sender.close()
    assert [name for name, _ in client.calls] == ["metrics", "request"]  # in order


class BrokenClient(FakeClient):
    def request(self, method: str, path: str, **kwargs: Any) -> Any:
        raise ConnectionError("the service is down")


def test_a_failed_post_is_raised_on_the_training_thread(tmp_path: Path) -> None:
    run, _ = fake_run({"kind": "train"}, tmp_path)
    run.client = BrokenClient()  # type: ignore[assignment]
    sender = MetricsSender(run)
    sender.post(1, [{"key": "loss", "steps": [1], "values": [0.5]}])
    with pytest.raises(RuntimeError, match="posting metrics failed: the service is down"):
        sender.close()
