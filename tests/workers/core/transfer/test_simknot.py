import numpy as np
import pytest

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.sac import ProgressEvent, TrainingEvent
from workers.core.transfer import TransferHooks, TransferredPolicy, TransferRequest, run_transfer
from workers.core.transfer.simknot import choose_entry

TARGET = TaskSpec("InvertedPendulum-v5", reward="dense")
SEED_MODE = {"profile": "smoke", "transfer_mode": "seed"}
"""Algorithm 1 as written: Algorithm 2 in the transfer slot, no judge."""


def test_smoke_transfer_goes_through_every_phase_in_order(pendulum_kb: KnowledgeBase) -> None:
    events: list[TrainingEvent] = []
    result = run_transfer(
        TransferRequest(TARGET, pendulum_kb.entries(), "simknot", SEED_MODE, [0, 1]),
        TransferHooks(callback=events.append),
    )
    phases = [(p.name, p.start_step, p.end_step) for p in result.phases]
    assert phases == [
        ("sampling", 0, 300),
        ("transfer", 300, 500),
        ("fbo", 500, 500),
        ("training", 500, 1000),
    ]
    assert result.phases[2].updates == 100  # E fixed-buffer updates, no env step
    assert result.transferred
    ids = [e.id for e in pendulum_kb.entries()]
    for row, chosen in zip(result.similarity, result.chosen, strict=True):
        assert sorted(row) == sorted(ids)
        scores = {k: r.similarity.score for k, r in row.items()}
        assert chosen == max(scores, key=scores.__getitem__)
        assert all(r.similarity.n_rows == 300 for r in row.values())
    progress = [e.phase for e in events if isinstance(e, ProgressEvent)]
    order = [p for i, p in enumerate(progress) if i == 0 or progress[i - 1] != p]
    assert order == ["sampling", "aligning", "similarity", "transfer", "fbo", "training"]
    aligning = [e.done for e in events if isinstance(e, ProgressEvent) and e.phase == "aligning"]
    assert aligning == [0, 1, 2, 3]  # 2 entries x 2 seeds, each source loaded once
    assert result.trainer.curve.steps[-1] == 1000
    # The transferred policy's own episodes of the transfer period, against trivial policies.
    check = result.skill_check
    assert check is not None and check.period == (300, 500)
    for seed_returns, episodes in zip(check.returns, result.trainer.episodes, strict=True):
        inside = [r for step, r, n in episodes if step - n >= 300 and step <= 500]
        assert seed_returns == inside
    assert result.summary()["skill_check"] == check.to_dict()


def test_lss_picks_the_least_similar_entry(pendulum_kb: KnowledgeBase) -> None:
    result = run_transfer(
        TransferRequest(TARGET, pendulum_kb.entries(), "simknot-lss", "smoke", [3])
    )
    scores = {k: r.similarity.score for k, r in result.similarity[0].items()}
    assert result.chosen == [min(scores, key=scores.__getitem__)]


@pytest.mark.parametrize(
    ("method", "names"),
    [
        ("sac", ["sampling", "training", "training"]),
        ("sac-fbo", ["sampling", "training", "fbo", "training"]),
    ],
)
def test_baselines_run_the_same_steps_without_transfer(
    pendulum_kb: KnowledgeBase, method: str, names: list[str]
) -> None:
    result = run_transfer(TransferRequest(TARGET, pendulum_kb.entries(), method, "smoke", [0]))
    assert [p.name for p in result.phases] == names
    assert result.phases[-1].end_step == 1000
    assert result.similarity == [] and result.chosen == [None]
    assert result.skill_check is None  # nothing was transferred to check


def test_the_scratch_baseline_equals_plain_sac(pendulum_kb: KnowledgeBase) -> None:
    from workers.core.sac import SACConfig, SACTrainer

    result = run_transfer(TransferRequest(TARGET, pendulum_kb.entries(), "sac", "smoke", [4]))
    plain = SACTrainer(TARGET, [4], SACConfig(eval_every=250, eval_episodes=2))
    plain.train(1000)
    np.testing.assert_array_equal(result.trainer.curve.mean_returns(), plain.curve.mean_returns())


def test_an_empty_knowledge_base_learns_from_scratch() -> None:
    result = run_transfer(TransferRequest(TARGET, [], "simknot", "smoke", [0]))
    assert not result.transferred and result.phases[0].name == "sampling"
    assert "fbo" not in [p.name for p in result.phases]


def test_the_target_sac_is_built_with_the_budgets_evaluation_cadence() -> None:
    from workers.core.sac import SACConfig

    base = SACConfig(batch_size=64)
    result = run_transfer(
        TransferRequest(TARGET, [], "sac", "smoke", [0], sac_config=base),
        TransferHooks(should_stop=lambda: True),
    )
    config = result.trainer.config
    assert config is result.trainer.agent.config
    assert (config.eval_every, config.eval_episodes) == (250, 2)  # the smoke budget's
    assert config.batch_size == 64


def test_choose_entry_and_unknown_method() -> None:
    assert choose_entry({"a": 0.2, "b": 0.9}, "simknot") == "b"
    assert choose_entry({"a": 0.2, "b": 0.9}, "simknot-lss") == "a"
    with pytest.raises(ValueError, match="unknown method"):
        run_transfer(TransferRequest(TARGET, [], "magic", "smoke", [0]))


def test_cancel_stops_the_run(pendulum_kb: KnowledgeBase) -> None:
    result = run_transfer(
        TransferRequest(TARGET, pendulum_kb.entries(), "simknot", "smoke", [0]),
        TransferHooks(should_stop=lambda: True),
    )
    assert result.stopped
    assert [p.name for p in result.phases] == ["sampling"]
    assert result.phases[0].end_step < 300


def test_transferred_policy_maps_shapes_and_bounds(pendulum_kb: KnowledgeBase) -> None:
    result = run_transfer(TransferRequest(TARGET, pendulum_kb.entries(), "simknot", "smoke", [0]))
    entry = pendulum_kb.entries()[1]  # InvertedDoublePendulum: 9 obs, 1 action
    pair = result.similarity[0][entry.id].alignment
    assert (pair.states.x_dim, pair.states.y_dim) == (9, 4)
    source_bounds = entry.dataset().bounds
    target_bounds = result.trainer.dataset(0).bounds
    assert source_bounds is not None and target_bounds is not None
    policy = TransferredPolicy(
        entry.policy(), pair.states, pair.actions, source_bounds, target_bounds
    )
    obs = result.trainer.dataset(0).obs[:20]
    actions = policy(obs)
    assert actions.shape == (20, 1) and np.isfinite(actions).all()


def test_min_updates_extend_training_on_small_data(pendulum_kb: KnowledgeBase) -> None:
    from workers.core.knowledge import prepare
    from workers.core.reba.config import ReBAConfig
    from workers.core.transfer import align

    source = pendulum_kb.entries()[0].prepared()
    target = prepare(pendulum_kb.entries()[1].dataset())
    n_batches = -(-(len(source) + len(target)) // 512)
    pair = align(source, target, ReBAConfig(epochs=1, min_updates=3 * n_batches))
    assert len(pair.state_history.epochs) >= 3


def test_summary_reports_alignment_diagnostics(pendulum_kb: KnowledgeBase) -> None:
    result = run_transfer(TransferRequest(TARGET, pendulum_kb.entries(), "simknot", "smoke", [0]))
    diagnostics = result.summary()["alignment_diagnostics"][0]
    assert sorted(diagnostics) == sorted(e.id for e in pendulum_kb.entries())
    for values in diagnostics.values():
        assert set(values) == {"states", "actions", "collapsed"}
        for space in ("states", "actions"):
            assert set(values[space]) == {
                "reconstruction_ratio",
                "mapped_spread",
                "code_cosine",
                "collapsed",
            }
            numbers = [values[space][k] for k in ("reconstruction_ratio", "mapped_spread")]
            assert all(np.isfinite(v) and v >= 0 for v in numbers)
            assert -1.0 <= values[space]["code_cosine"] <= 1.0
        either = values["states"]["collapsed"] or values["actions"]["collapsed"]
        assert values["collapsed"] == either
