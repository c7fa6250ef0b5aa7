import numpy as np
import pytest
import torch

from workers.core.dataset import DATASET_KEYS, Dataset
from workers.core.envs import TaskSpec
from workers.core.sac import (
    EpisodeEvent,
    EvaluationEvent,
    ProgressEvent,
    SACConfig,
    SACTrainer,
    TrainingEvent,
    UnsupportedTaskError,
)


def _params(trainer: SACTrainer, seed_index: int) -> list[torch.Tensor]:
    agent = trainer.agent
    critic = [p[2 * seed_index : 2 * seed_index + 2] for p in agent.critic]
    return [p[seed_index] for p in agent.actor] + critic + [agent.log_alpha[seed_index]]


def test_same_seed_gives_same_curve(pendulum: TaskSpec, small_config: SACConfig) -> None:
    runs = []
    for _ in range(2):
        trainer = SACTrainer(pendulum, [5], small_config)
        trainer.train(300)
        runs.append(trainer)
    a, b = runs
    assert a.curve.steps == b.curve.steps == [0, 100, 200, 300]
    np.testing.assert_array_equal(a.curve.mean_returns(), b.curve.mean_returns())
    assert a.episodes == b.episodes
    for p, q in zip(_params(a, 0), _params(b, 0), strict=True):
        assert torch.equal(p, q)


def test_different_seeds_differ(pendulum: TaskSpec, small_config: SACConfig) -> None:
    trainer = SACTrainer(pendulum, [0, 1], small_config)
    trainer.train(120)
    assert not torch.equal(trainer.agent.actor[0][0], trainer.agent.actor[0][1])
    assert trainer.episodes[0] != trainer.episodes[1]


def test_resume_equals_uninterrupted(pendulum: TaskSpec, small_config: SACConfig, tmp_path) -> None:
    whole = SACTrainer(pendulum, [1, 2], small_config)
    whole.train(260)

    first = SACTrainer(pendulum, [1, 2], small_config)
    first.train(130)  # mid-episode, mid-pool, off the evaluation grid
    first.save_checkpoint(tmp_path / "ckpt")
    del first
    resumed = SACTrainer.load_checkpoint(tmp_path / "ckpt")
    assert resumed.num_steps == 130
    resumed.train(130)

    assert resumed.curve.steps == whole.curve.steps
    np.testing.assert_array_equal(resumed.curve.mean_returns(), whole.curve.mean_returns())
    assert resumed.episodes == whole.episodes
    assert resumed.num_updates == whole.num_updates
    for i in range(2):
        for p, q in zip(_params(resumed, i), _params(whole, i), strict=True):
            assert torch.equal(p, q)
    np.testing.assert_array_equal(resumed.dataset(1).obs, whole.dataset(1).obs)


def test_batched_seeds_equal_unbatched(pendulum: TaskSpec, small_config: SACConfig) -> None:
    batched = SACTrainer(pendulum, [3, 4, 9], small_config)
    batched.train(200)
    alone = SACTrainer(pendulum, [4], small_config)
    alone.train(200)
    for p, q in zip(_params(batched, 1), _params(alone, 0), strict=True):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(
        batched.curve.mean_returns()[:, 1], alone.curve.mean_returns()[:, 0], rtol=1e-3
    )


def test_behaviour_policy_steps_land_in_buffer(pendulum: TaskSpec, small_config: SACConfig) -> None:
    trainer = SACTrainer(pendulum, [0, 1], small_config)
    trainer.train(60)
    calls: list[np.ndarray] = []

    def constant_push(obs: np.ndarray) -> np.ndarray:
        calls.append(obs.copy())
        return np.full((len(obs), 1), 0.75)  # env units: InvertedPendulum acts in [-3, 3]

    updates_before = trainer.num_updates
    trainer.train(40, behaviour=constant_push)
    assert len(calls) == 40 and calls[0].shape == (2, 4)
    assert trainer.num_updates - updates_before == 40  # the agent kept learning every step
    data = trainer.dataset(1)
    assert len(data) == 100
    np.testing.assert_allclose(data.actions[60:], 0.75, rtol=1e-6)
    assert not np.allclose(data.actions[:60], 0.75)
    # Observations fed to the behaviour policy are the ones stored as s.
    np.testing.assert_array_equal(data.obs[60:][:, None], np.stack(calls)[:, 1:2])


def test_fixed_buffer_optimisation_does_exactly_e_updates_and_adds_no_data(
    pendulum: TaskSpec, small_config: SACConfig
) -> None:
    trainer = SACTrainer(pendulum, [0], small_config)
    trainer.train(80)
    rows_before = trainer.buffer.chronological(0)
    steps_before, updates_before = trainer.num_steps, trainer.num_updates
    actor_before = trainer.agent.actor[0].detach().clone()
    calls = 0
    original = trainer.agent.update

    def counting_update(*args, **kwargs):  # type: ignore[no-untyped-def]
        nonlocal calls
        calls += 1
        return original(*args, **kwargs)

    trainer.agent.update = counting_update  # type: ignore[method-assign]
    result = trainer.optimize_fixed_buffer(37)
    assert calls == 37 and result.updates == 37
    assert trainer.num_updates - updates_before == 37
    assert trainer.num_steps == steps_before
    np.testing.assert_array_equal(trainer.buffer.chronological(0), rows_before)
    assert not torch.equal(actor_before, trainer.agent.actor[0])


def test_dataset_round_trips_through_npz(
    pendulum: TaskSpec, small_config: SACConfig, tmp_path
) -> None:
    trainer = SACTrainer(pendulum, [0], small_config)
    trainer.train(70)
    data = trainer.dataset(0)
    assert len(data) == 70
    assert data.actions.min() >= -3 and data.actions.max() <= 3
    assert data.bounds is not None
    assert data.bounds.actions.source == ("space",)
    assert data.bounds.obs.source == ("data",) * 4
    path = data.save(tmp_path / "dataset.npz")
    with np.load(path, allow_pickle=False) as raw:
        assert set(DATASET_KEYS) <= set(raw.files)
        assert raw["obs"].dtype == np.float32 and raw["terminated"].dtype == np.bool_
    loaded = Dataset.load(path)
    for key in DATASET_KEYS:
        np.testing.assert_array_equal(getattr(loaded, key), getattr(data, key))
    assert loaded.bounds is not None and loaded.bounds.to_dict() == data.bounds.to_dict()
    # s' of a row is s of the next one unless the episode ended there.
    ended = data.terminated | data.truncated
    np.testing.assert_array_equal(data.next_obs[:-1][~ended[:-1]], data.obs[1:][~ended[:-1]])


def test_policy_export_acts_like_the_agent(
    pendulum: TaskSpec, small_config: SACConfig, tmp_path
) -> None:
    from workers.core.sac import GaussianPolicy

    trainer = SACTrainer(pendulum, [0, 1], small_config)
    trainer.train(120)
    policy = trainer.policy(1)
    policy.save(tmp_path / "p")
    loaded = GaussianPolicy.load(tmp_path / "p")
    obs = np.random.default_rng(0).normal(size=(5, 4)).astype(np.float32)
    expected = trainer.scaler.to_env(trainer.agent.act(np.stack([obs, obs]))[1])
    np.testing.assert_allclose(loaded.act(obs), expected, rtol=1e-5, atol=1e-5)


def test_events_and_cooperative_stop(pendulum: TaskSpec, small_config: SACConfig) -> None:
    events: list[TrainingEvent] = []
    trainer = SACTrainer(pendulum, [0], small_config)
    # Asked at every progress report and, between them, on a timer: only the report at
    # step 250 sees a yes.
    result = trainer.train(
        600, callback=events.append, should_stop=lambda: trainer.num_steps >= 250
    )
    assert result.stopped and trainer.num_steps == 250
    assert any(isinstance(e, EpisodeEvent) for e in events)
    evals = [e for e in events if isinstance(e, EvaluationEvent)]
    assert [e.step for e in evals] == [0, 100, 200]
    assert evals[0].returns.shape == (1, 2)
    assert [e.done for e in events if isinstance(e, ProgressEvent)] == [250]


def test_discrete_tasks_are_rejected_with_a_clear_error(small_config: SACConfig) -> None:
    with pytest.raises(UnsupportedTaskError, match="CartPole-v1: SAC needs a flat continuous"):
        SACTrainer(TaskSpec("CartPole-v1"), [0], small_config)


@pytest.mark.slow
def test_smoke_run_learns_inverted_pendulum(pendulum: TaskSpec) -> None:
    config = SACConfig(eval_every=2000, eval_episodes=5)
    trainer = SACTrainer(pendulum, [0], config)
    trainer.train(2000)
    # A random policy's return, measured the same way (5 episodes).
    env = trainer.envs[0]
    env.action_space.seed(123)
    random_returns = []
    for episode in range(5):
        env.reset(seed=1000 + episode)
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, _ = env.step(env.action_space.sample())
            total, done = total + float(r), term or trunc
        random_returns.append(total)
    final = trainer.curve.mean_returns()[-1, 0]
    assert final > 3 * np.mean(random_returns), (final, random_returns)


def test_time_limit_is_recorded_as_truncated_not_terminated(small_config: SACConfig) -> None:
    # Started at rest and pushed with 0, the pole stays up past 20 steps: every episode ends
    # by the time limit, never by termination.
    task = TaskSpec("InvertedPendulum-v5", {"max_episode_steps": 20, "reset_noise_scale": 0.0})
    trainer = SACTrainer(task, [0], small_config)
    trainer.train(60, behaviour=lambda obs: np.zeros((len(obs), 1)))
    data = trainer.dataset(0)
    assert np.flatnonzero(data.truncated).tolist() == [19, 39, 59]
    assert not data.terminated.any()
    batch = trainer.buffer.sample(torch.tensor([[19, 20]]))
    assert batch.terminated.tolist() == [[0.0, 0.0]]  # a truncated step still bootstraps
    assert [length for _, _, length in trainer.episodes[0]] == [20, 20, 20]


def test_the_config_is_fixed_at_construction_and_shared_with_the_agent(
    pendulum: TaskSpec, small_config: SACConfig
) -> None:
    trainer = SACTrainer(pendulum, [0], small_config)
    assert trainer.config is trainer.agent.config is small_config
    with pytest.raises(AttributeError):
        trainer.config = SACConfig()  # type: ignore[misc]
    with pytest.raises(AttributeError):
        trainer.agent.config = SACConfig()  # type: ignore[misc]
    trainer.close()


def test_groups_train_as_separate_trainers_and_survive_a_checkpoint(
    pendulum: TaskSpec, small_config: SACConfig, tmp_path
) -> None:
    torch.set_num_threads(1)
    separate = [SACTrainer(pendulum, seeds, small_config) for seeds in ([0, 1], [2, 3])]
    for trainer in separate:
        trainer.train(260)
    grouped = SACTrainer(pendulum, [0, 1, 2, 3], small_config, groups=2)
    grouped.train(130)
    grouped.save_checkpoint(tmp_path / "ckpt")
    resumed = SACTrainer.load_checkpoint(tmp_path / "ckpt")
    assert resumed.agent.groups == 2
    resumed.train(130)
    assert resumed.curve.steps == separate[0].curve.steps
    for g, trainer in enumerate(separate):
        assert resumed.episodes[2 * g : 2 * g + 2] == trainer.episodes
        mine = resumed.curve.mean_returns()[:, 2 * g : 2 * g + 2]
        np.testing.assert_array_equal(mine, trainer.curve.mean_returns())
        for i in range(2):
            for p, q in zip(_params(resumed, 2 * g + i), _params(trainer, i), strict=True):
                assert torch.equal(p, q)
