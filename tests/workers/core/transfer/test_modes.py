"""The transfer slot's modes, at smoke size: each does what its docstring says."""

import numpy as np
import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.sac import SACConfig, SACTrainer
from workers.core.transfer import TransferRequest, budget_for, run_transfer
from workers.core.transfer.modes import RollIn, clone_actor, seed_mode, warm_start_mode
from workers.core.transfer.plan import TransferPlan, candidates
from workers.core.transfer.simknot import _scoring_request, score_locally
from workers.core.transfer.skill_ratio import SkillRatio, random_return, window_source_return

IP = TaskSpec("InvertedPendulum-v5", reward="dense")
IDP = TaskSpec("InvertedDoublePendulum-v5")
NEVER = lambda: False  # noqa: E731


def _trainer(task: TaskSpec, seeds: list[int], steps: int = 300) -> SACTrainer:
    trainer = SACTrainer(task, seeds, SACConfig(eval_every=10_000, eval_episodes=1))
    trainer.train(steps)
    return trainer


def _identity_plan(entry_kb: KnowledgeBase, trainer: SACTrainer) -> TransferPlan:
    """The IP entry through the env-unit identity, on an IP target."""
    from workers.core.similarity.references import env_identity_maps

    entry = entry_kb.entries()[0]
    target = trainer.dataset(0).bounds
    maps = env_identity_maps(entry.bounds(), target)
    assert maps is not None
    return TransferPlan(entry, "identity_env", 1.0, *maps, entry.bounds(), target)


def _learned_plans(kb: KnowledgeBase, trainer: SACTrainer, task: TaskSpec) -> list[TransferPlan]:
    """Each seed's candidates against ``kb`` after ReBA, as ``run_transfer`` ranks them."""
    from workers.core.transfer.simknot import TransferResult, _TransferRun

    budget = budget_for("smoke", "InvertedDoublePendulumEnv")
    run = _TransferRun(
        TransferResult("simknot", budget, trainer), budget.reba_config(), budget.model_config(),
        None, NEVER,
    )  # fmt: skip
    request = _scoring_request(run, kb.entries())
    rows = score_locally(request, lambda *_: None, NEVER)
    by_id = {e.id: e for e in kb.entries()}
    return candidates(rows[0], by_id, request.targets[0].bounds, ("identity_env",), "simknot")


def test_an_identity_warm_start_acts_exactly_as_the_source(ip_kb: KnowledgeBase) -> None:
    trainer = _trainer(IP, [0, 1])
    plan = _identity_plan(ip_kb, trainer)
    assert plan.exact_identity
    budget = budget_for({"profile": "smoke", "transfer_mode": "warm-start"}, "InvertedPendulumEnv")
    period = warm_start_mode(trainer, [plan, None], budget, NEVER)
    assert period.behaviour is None  # the target acts itself
    assert period.warm_start == [{"actor": "copied", "critics": "source"}, None]
    states = trainer.dataset(0).obs[:64]
    mine = trainer.scaler.to_env(trainer.agent.act(np.stack([states, states]))[0])
    np.testing.assert_allclose(mine, plan.guide(states), atol=1e-5)  # step 0: the source
    source = plan.source_agent()
    assert source is not None
    member = trainer.agent.member(0)
    for mine_w, theirs in zip(member["critic"], source.critic, strict=True):
        torch.testing.assert_close(mine_w, theirs)
    assert member["log_alpha"] == pytest.approx(source.log_alpha)
    trainer.close()


def test_a_warm_start_changes_only_the_planned_seeds(ip_kb: KnowledgeBase) -> None:
    trainer = _trainer(IP, [0, 1])
    before = trainer.agent.member(1)
    budget = budget_for({"profile": "smoke", "transfer_mode": "warm-start"}, "InvertedPendulumEnv")
    warm_start_mode(trainer, [_identity_plan(ip_kb, trainer), None], budget, NEVER)
    after = trainer.agent.member(1)
    for key in ("actor", "critic", "critic_target"):
        for b, a in zip(before[key], after[key], strict=True):
            torch.testing.assert_close(a, b)
    trainer.close()


def test_behaviour_cloning_brings_the_actor_to_the_mapped_source(ip_kb: KnowledgeBase) -> None:
    trainer = _trainer(IDP, [0])
    plans = _learned_plans(ip_kb, trainer, IDP)
    plan = next(p for p in plans if p.mapping == "reba")  # spaces differ: cloning, no copy
    assert not plan.exact_identity
    states = trainer.buffer.storage[0, : trainer.buffer.size, trainer.buffer.obs_cols]
    teacher = trainer.scaler.to_unit(plan.guide(states))

    def error() -> float:
        return float(np.mean((trainer.agent.act(states[None])[0] - teacher) ** 2))

    before = error()
    clone_actor(
        trainer, lambda obs: trainer.scaler.to_unit(plan.guide(obs[0]))[None], [True], 300, NEVER
    )
    assert error() < 0.3 * before
    trainer.close()


def test_an_entry_without_critics_warm_starts_with_a_critic_warm_up(
    kb_without_critics: KnowledgeBase,
) -> None:
    kb = kb_without_critics
    entry = kb.entries()[0]
    assert entry.q_critics() is None and entry.meta["q_critics"] is False
    reopened = KnowledgeBase(kb.directory).entries()[0]  # an old entry loads as before
    assert reopened.q_critics() is None and reopened.policy() is not None
    trainer = _trainer(IP, [0])
    before = trainer.num_updates
    budget = budget_for({"profile": "smoke", "transfer_mode": "warm-start"}, "InvertedPendulumEnv")
    period = warm_start_mode(trainer, [_identity_plan(kb, trainer)], budget, NEVER)
    assert period.warm_start == [{"actor": "copied", "critics": "warm-up"}]
    assert trainer.num_updates - before == budget.critic_warmup
    trainer.close()


def test_roll_in_hands_over_to_the_target_by_the_end_of_the_period(ip_kb: KnowledgeBase) -> None:
    trainer = _trainer(IP, [0, 1])
    plan = _identity_plan(ip_kb, trainer)
    trainer.end_episodes()
    roll_in = RollIn(trainer, [plan, None], [None, None], horizon=1000, period=200)
    obs, fresh = trainer.obs, np.zeros(2, dtype=np.int64)
    _, acting = roll_in.act_some(obs, fresh)
    assert acting.tolist() == [True, False]  # the guide rolls in; no plan, no guide
    trainer.train(200, behaviour=roll_in)
    trainer.end_episodes()
    _, acting = roll_in.act_some(trainer.obs, fresh)
    assert not acting.any()  # the period is over: the target's own actor acts
    trainer.close()


def test_roll_in_moves_on_when_an_episode_reaches_the_guide(ip_kb: KnowledgeBase) -> None:
    trainer = _trainer(IP, [0])
    plan = _identity_plan(ip_kb, trainer)
    roll_in = RollIn(trainer, [plan], [-1e9], horizon=1000, period=10**6, stages=4)
    trainer.end_episodes()  # an episode that "reached" the (very low) guide return
    roll_in.act_some(trainer.obs, np.zeros(1, dtype=np.int64))
    assert roll_in.stage.tolist() == [1] and roll_in.horizons.tolist() == [750]
    trainer.close()


def test_seed_mode_is_algorithm_2(ip_kb: KnowledgeBase) -> None:
    trainer = _trainer(IP, [0])
    plan = _identity_plan(ip_kb, trainer)
    period = seed_mode(trainer, [plan], budget_for("smoke", "InvertedPendulumEnv"), NEVER)
    states = trainer.dataset(0).obs[:8]
    assert period.behaviour is not None and not isinstance(period.behaviour, RollIn)
    np.testing.assert_array_equal(period.behaviour(states[:1]), plan.guide(states[:1]))
    trainer.close()


@pytest.mark.parametrize("mode", ["warm-start", "roll-in"])
def test_the_judge_tries_the_candidates_and_records_their_returns(
    pendulum_kb: KnowledgeBase, mode: str
) -> None:
    budget = {"profile": "smoke", "transfer_mode": mode}
    result = run_transfer(TransferRequest(IP, pendulum_kb.entries(), "simknot", budget, [0, 1]))
    names = [(p.name, p.start_step, p.end_step) for p in result.phases]
    assert names[:3] == [("sampling", 0, 300), ("judging", 300, 400), ("transfer", 400, 600)]
    assert names[-1] == ("training", 600, 1000)
    assert result.verdicts is not None and len(result.verdicts) == 2
    random_25 = random_return(IP, 0, 25)
    returns = {e.id: e.meta["final_return"] for e in pendulum_kb.entries()}
    for verdict in result.verdicts:
        for c in verdict.candidates:  # R_random and R_source cut to the 25-step window
            own = returns[c.entry_id]
            source = window_source_return(own, 25, 1000)
            assert c.skill_ratio == SkillRatio(c.episode_return, random_25, source).ratio
        assert len(verdict.candidates) == 3
    for verdict, row in zip(result.verdicts, result.similarity, strict=True):
        # Each entry's winning map first, the winners by Eq. 5.12, then the other maps.
        winners = [(c.entry_id, c.mapping) for c in verdict.candidates]
        is_winner = [row[entry].similarity.mapping == mapping for entry, mapping in winners]
        assert is_winner == sorted(is_winner, reverse=True)
        first = [c.score for c, won in zip(verdict.candidates, is_winner, strict=True) if won]
        assert first == sorted(first, reverse=True)
    for verdict, plan in zip(result.verdicts, result.plans, strict=True):
        best = max(verdict.candidates, key=lambda c: c.episode_return)
        if best.episode_return > verdict.own_return:
            assert plan is not None and (plan.entry.id, plan.mapping) == (
                best.entry_id, best.mapping
            )  # fmt: skip
        else:
            assert plan is None
    summary = result.summary()
    assert len(summary["skill_ratios"]) == 2
    for ratio, plan in zip(summary["skill_ratios"], result.plans, strict=True):
        assert (ratio is None) == (plan is None)
        if ratio is not None:
            assert ratio["source"] == plan.entry.meta["final_return"]
    assert summary["transfer_mode"] == mode
    assert summary["judge"] == [v.to_dict() for v in result.verdicts]
    assert result.trainer.curve.steps[-1] == 1000  # the judge's steps count in the total


def test_the_judge_refuses_a_harmful_candidate(ip_kb: KnowledgeBase) -> None:
    """A candidate that pushes the cart one way loses to the target's own policy."""
    from workers.core.transfer.judge import judge

    trainer = _trainer(IP, [0])
    good = _identity_plan(ip_kb, trainer)
    trainer.agent.load_member(0, actor=[p[0] for p in _stacked(good)])  # own = the source
    harmful = _identity_plan(ip_kb, trainer)
    harmful.__dict__["guide"] = lambda obs: np.full((len(obs), 1), 3.0, np.float32)
    verdicts = judge(trainer, [[harmful]], 100)
    assert verdicts is not None
    verdict = verdicts[0]
    assert verdict.candidates[0].episode_return < verdict.own_return
    assert verdict.refused and verdict.chosen_return is None
    trainer.close()


def _stacked(plan: TransferPlan) -> list[torch.Tensor]:
    from workers.core.transfer.modes import _stacked_layers

    actor = plan.source_actor()
    assert actor is not None
    return [p.unsqueeze(0) for p in _stacked_layers(actor)]


def test_a_bad_transfer_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown transfer_mode 'magic'"):
        budget_for({"profile": "smoke", "transfer_mode": "magic"}, "HopperEnv")
    assert (
        budget_for({"profile": "cpu", "transfer_mode": "seed"}, "HopperEnv").judge_candidates == 0
    )
    assert budget_for("cpu", "HopperEnv").judge_candidates == 3
    assert budget_for("cpu", "InvertedPendulumEnv").judge_steps == 250
