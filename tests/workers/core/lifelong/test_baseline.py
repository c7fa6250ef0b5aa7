"""Scratch-baseline keys and the folder store: what makes two baselines the same one."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from contract.baselines import baseline_key as service_key
from workers.core.envs import TaskSpec
from workers.core.lifelong import baseline as baseline_module
from workers.core.lifelong.baseline import (
    CONCURRENT_MIN_STEPS,
    FolderBaselines,
    StoredBaseline,
    baseline_inputs,
    baseline_key,
    code_version,
    default_cache_dir,
    trains_concurrently,
)
from workers.core.transfer import budget_for

IP = TaskSpec("InvertedPendulum-v5", reward="dense")
SMOKE = budget_for("smoke", "InvertedPendulumEnv")


def _key(spec: TaskSpec = IP, seeds: tuple[int, ...] = (0, 1), **budget: object) -> str:
    return baseline_key(
        baseline_inputs(spec, seeds, dataclasses.replace(SMOKE, **budget), "v1")  # type: ignore[arg-type]
    )


def test_the_key_changes_with_every_input_a_scratch_sac_reads() -> None:
    base = _key()
    assert _key() == base  # a pure function of the inputs
    assert _key(TaskSpec("InvertedPendulum-v5")) != base  # another reward variant
    assert _key(TaskSpec("InvertedPendulum-v5", {"reset_noise_scale": 0.1}, "dense")) != base
    assert _key(seeds=(1, 0)) != base  # seeds are stacked in order
    assert _key(seeds=(0,)) != base
    for field in ("sampling_steps", "transfer_steps", "total_steps", "eval_every"):
        assert _key(**{field: getattr(SMOKE, field) + 1}) != base, field
    assert _key(eval_episodes=SMOKE.eval_episodes + 1) != base
    other_code = baseline_inputs(IP, (0, 1), SMOKE, "v2")
    assert baseline_key(other_code) != base


def test_the_key_ignores_what_scratch_sac_never_reads() -> None:
    base = _key()
    assert _key(shortlist=0) == base
    assert _key(reba_variant="seed-literal", reba_epochs=7, fbo_updates=3) == base
    assert _key(model_epochs=9, similarity_actions=2) == base


def test_the_workers_and_the_service_compute_the_same_key() -> None:
    inputs = baseline_inputs(IP, (0, 1), SMOKE, code_version())
    assert baseline_key(inputs) == service_key(inputs)
    assert set(inputs) == {"task", "seeds", "budget", "sac", "code_version", "packages"}
    assert inputs["packages"]["torch"] is not None


def test_the_code_version_follows_every_source_file(tmp_path: Path) -> None:
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    first = code_version.__wrapped__(tmp_path)
    assert code_version.__wrapped__(tmp_path) == first
    (tmp_path / "sub" / "b.py").write_text("y = 3\n")
    assert code_version.__wrapped__(tmp_path) != first
    assert code_version() == code_version.__wrapped__(baseline_module.CORE_DIR)


def _stored(key: str, value: float = 1.0) -> StoredBaseline:
    curves = np.array([[value, 2.0], [3.0, 4.0]])
    return StoredBaseline(key, {"seeds": [0, 1]}, [0, 250], curves, {"position": 0})


def test_a_folder_keeps_the_first_baseline_of_a_key(tmp_path: Path) -> None:
    store = FolderBaselines(tmp_path / "baselines")
    assert store.find("k" * 64) is None  # the folder need not exist
    store.keep(_stored("k" * 64, 1.0))
    store.keep(_stored("k" * 64, 9.0))  # the same key again: the first one stays
    found = store.find("k" * 64)
    assert found is not None and found.steps == [0, 250] and found.origin == {"position": 0}
    np.testing.assert_array_equal(found.curves, [[1.0, 2.0], [3.0, 4.0]])
    assert not list((tmp_path / "baselines").glob("*.partial"))


def test_an_unreadable_or_foreign_file_counts_as_no_baseline(tmp_path: Path) -> None:
    store = FolderBaselines(tmp_path)
    (tmp_path / f"{'a' * 64}.json").write_text("{not json")
    assert store.find("a" * 64) is None
    store.keep(_stored("b" * 64))
    (tmp_path / f"{'b' * 64}.json").rename(tmp_path / f"{'c' * 64}.json")
    assert store.find("c" * 64) is None  # the file says it is another key's


def test_the_default_folder_follows_xdg_cache_home(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert default_cache_dir() == tmp_path / "simknot" / "baselines"


def test_auto_concurrency_needs_a_spare_core_and_a_long_enough_training(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    long = dataclasses.replace(SMOKE, total_steps=CONCURRENT_MIN_STEPS)
    monkeypatch.setattr(baseline_module, "spare_cores", lambda: 1)
    assert trains_concurrently(None, long) and not trains_concurrently(None, SMOKE)
    assert trains_concurrently(True, SMOKE) and not trains_concurrently(False, long)
    monkeypatch.setattr(baseline_module, "spare_cores", lambda: 0)
    assert not trains_concurrently(None, long)
