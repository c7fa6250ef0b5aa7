"""The shortlist: a knowledge base larger than ``budget.shortlist`` is screened before ReBA."""

import numpy as np
import pytest

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase, prepare
from workers.core.knowledge.subsample import reward_stratified_rows
from workers.core.models import ModelConfig
from workers.core.reba.config import ReBAConfig
from workers.core.sac import ProgressEvent, SACConfig, SACTrainer
from workers.core.similarity import dynamics_similarity
from workers.core.transfer import TransferHooks, TransferRequest, align, run_transfer, shortlist
from workers.core.transfer.pairwise import PairInputs, train_target_models
from workers.core.transfer.shortlist import (
    SCREENING_UPDATES,
    screen,
    screening_config,
    screening_score,
    screening_source,
)

TARGET = TaskSpec("InvertedPendulum-v5", reward="dense")


def _smoke(shortlist: int) -> dict[str, object]:
    return {"profile": "smoke", "shortlist": shortlist}


def test_only_the_shortlisted_entry_is_aligned_and_chosen(pendulum_kb: KnowledgeBase) -> None:
    events: list[object] = []
    result = run_transfer(
        TransferRequest(TARGET, pendulum_kb.entries(), "simknot", _smoke(1), [0, 1]),
        TransferHooks(callback=events.append),
    )
    screening = result.screening
    assert screening is not None and screening.k == 1
    assert sorted(screening.scores) == sorted(e.id for e in pendulum_kb.entries())
    best = max(screening.scores, key=screening.scores.__getitem__)
    assert screening.kept == [best]
    assert all(sorted(row) == [best] for row in result.similarity)  # one alignment per seed
    assert result.chosen == [best, best]
    assert result.summary()["screening"] == screening.to_dict()
    phases = [e.phase for e in events if isinstance(e, ProgressEvent)]
    assert phases.index("screening") < phases.index("aligning")


@pytest.mark.parametrize("shortlist", [0, 2, 5])
def test_a_knowledge_base_within_the_shortlist_is_aligned_whole(
    pendulum_kb: KnowledgeBase, shortlist: int
) -> None:
    result = run_transfer(
        TransferRequest(TARGET, pendulum_kb.entries(), "simknot", _smoke(shortlist), [0])
    )
    assert result.screening is None
    assert sorted(result.similarity[0]) == sorted(e.id for e in pendulum_kb.entries())
    assert result.summary()["screening"] is None


def test_lss_shortlists_the_least_promising_end(pendulum_kb: KnowledgeBase) -> None:
    result = run_transfer(
        TransferRequest(TARGET, pendulum_kb.entries(), "simknot-lss", _smoke(1), [0])
    )
    assert result.screening is not None
    scores = result.screening.scores
    assert result.screening.kept == [min(scores, key=scores.__getitem__)]
    assert result.chosen == result.screening.kept


def _target(seed: int = 0):
    trainer = SACTrainer(TARGET, [seed], SACConfig(eval_every=0))
    trainer.train(300)
    target = prepare(trainer.dataset(0))
    trainer.close()
    return target, train_target_models(target, ModelConfig(epochs=3), seed)


REBA = ReBAConfig(hidden_sizes=(16, 16))


def test_the_screening_score_is_eq_5_12_after_a_short_reba(pendulum_kb: KnowledgeBase) -> None:
    target, target_models = _target()
    for entry in pendulum_kb.entries():
        source, models = entry.prepared(), entry.source_models()
        config = screening_config(REBA)
        assert config.epochs == 1 and config.min_updates == SCREENING_UPDATES
        pair = align(source, target, config, 0)
        n_batches = -(-pair.state_history.n_pairs // config.batch_size)
        updates = len(pair.state_history.epochs) * n_batches
        assert SCREENING_UPDATES <= updates < SCREENING_UPDATES + n_batches  # short, not 1 epoch
        expected = dynamics_similarity(
            target, pair.states, pair.actions, models, target_models, 4, 0
        )
        inputs = PairInputs(source, models, target, target_models, 4, 0)
        assert screening_score(inputs, REBA) == pytest.approx(expected.score, abs=1e-6)


def test_the_screening_lets_the_identity_maps_compete(pendulum_kb: KnowledgeBase) -> None:
    from workers.core.similarity.references import reference_scores

    target, target_models = _target()  # InvertedPendulum (dense)
    twin, other = pendulum_kb.entries()  # IP (4 / 1 variables), IDP (9 / 1)
    for entry, same_sizes in ((twin, True), (other, False)):
        source, models = entry.prepared(), entry.source_models()
        inputs = PairInputs(source, models, target, target_models, 4, 0)
        learned = screening_score(inputs, REBA)
        both = screening_score(inputs, REBA, identity_candidate=True)
        references = reference_scores(source, target, models, target_models, 4, 0)
        identities = [references["identity_env"]] if "identity_env" in references else []
        assert bool(identities) == same_sizes
        assert both == pytest.approx(max([learned, *identities]), abs=1e-6)


def test_a_screening_alignment_reads_a_bounded_reward_stratified_source(
    pendulum_kb: KnowledgeBase, monkeypatch: pytest.MonkeyPatch
) -> None:
    source = pendulum_kb.entries()[0].prepared()
    assert screening_source(source) is source  # small: whole
    monkeypatch.setattr(shortlist, "SCREENING_SOURCE_ROWS", 50)
    small = screening_source(source)
    rows = reward_stratified_rows(source.rewards, 50)
    np.testing.assert_array_equal(small.obs, source.obs[rows])
    np.testing.assert_array_equal(small.next_obs, source.next_obs[rows])
    assert small.state_neighbours is None and len(small) == 50
    # The seed-literal variant's neighbours index the whole dataset: screening uses all pairs.
    target, target_models = _target()
    literal = ReBAConfig.variant("seed-literal", hidden_sizes=(16, 16))
    inputs = PairInputs(source, pendulum_kb.entries()[0].source_models(), target, target_models, 4)
    score = screening_score(inputs, literal)
    assert np.isfinite(score)


def test_screening_averages_the_seeds_and_keeps_the_best_k(pendulum_kb: KnowledgeBase) -> None:
    (t0, m0), (t1, m1) = _target(0), _target(1)
    entries = pendulum_kb.entries()
    told: list[tuple[int, int]] = []
    screening = screen(
        entries, [t0, t1], [m0, m1], [0, 1], 1, REBA, 4, on_progress=lambda *r: told.append(r)
    )
    for entry in entries:
        source, models = entry.prepared(), entry.source_models()
        per_seed = [
            screening_score(PairInputs(source, models, t, m, 4, s), REBA)
            for t, m, s in ((t0, m0, 0), (t1, m1, 1))
        ]
        assert screening.scores[entry.id] == pytest.approx(np.mean(per_seed))
    assert screening.kept == [max(screening.scores, key=screening.scores.__getitem__)]
    assert told == [(1, 2), (2, 2)]
    lowest = screen(entries, [t0], [m0], [0], 1, REBA, 4, least_similar=True)
    assert lowest.kept == [min(lowest.scores, key=lowest.scores.__getitem__)]
