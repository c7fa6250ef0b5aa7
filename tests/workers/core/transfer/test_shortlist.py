"""The shortlist: a knowledge base larger than ``budget.shortlist`` is screened before ReBA."""

import json

import numpy as np
import pytest

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase, prepare
from workers.core.knowledge.base import KnowledgeEntry
from workers.core.models import ModelConfig
from workers.core.sac import ProgressEvent, SACConfig, SACTrainer
from workers.core.similarity.references import reference_scores
from workers.core.transfer import run_transfer
from workers.core.transfer.pairwise import train_target_models
from workers.core.transfer.shortlist import screen, screening_score

TARGET = TaskSpec("InvertedPendulum-v5", reward="dense")


def _smoke(shortlist: int) -> dict[str, object]:
    return {"profile": "smoke", "shortlist": shortlist}


def test_only_the_shortlisted_entry_is_aligned_and_chosen(pendulum_kb: KnowledgeBase) -> None:
    events: list[object] = []
    result = run_transfer(
        TARGET, pendulum_kb.entries(), "simknot", _smoke(1), [0, 1], callback=events.append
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
    result = run_transfer(TARGET, pendulum_kb.entries(), "simknot", _smoke(shortlist), [0])
    assert result.screening is None
    assert sorted(result.similarity[0]) == sorted(e.id for e in pendulum_kb.entries())
    assert result.summary()["screening"] is None


def test_lss_shortlists_the_least_promising_end(pendulum_kb: KnowledgeBase) -> None:
    result = run_transfer(TARGET, pendulum_kb.entries(), "simknot-lss", _smoke(1), [0])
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


def test_the_screening_score_is_the_collapse_reference(pendulum_kb: KnowledgeBase) -> None:
    target, target_models = _target()
    for entry in pendulum_kb.entries():
        models = entry.source_models()
        collapse = reference_scores(entry.prepared(), target, models, target_models, 4, 0)
        assert screening_score(entry, models, target, target_models, 4, 0) == pytest.approx(
            collapse["collapse"], abs=1e-6
        )


def test_screening_averages_the_seeds_and_keeps_the_best_k(pendulum_kb: KnowledgeBase) -> None:
    (t0, m0), (t1, m1) = _target(0), _target(1)
    entries = pendulum_kb.entries()
    screening = screen(entries, [t0, t1], [m0, m1], [0, 1], 1, 4)
    for entry in entries:
        models = entry.source_models()
        per_seed = [
            screening_score(entry, models, t, m, 4, s) for t, m, s in ((t0, m0, 0), (t1, m1, 1))
        ]
        assert screening.scores[entry.id] == pytest.approx(np.mean(per_seed))
    assert screening.kept == [max(screening.scores, key=screening.scores.__getitem__)]


def test_an_entry_without_a_stored_mean_point_computes_it(
    pendulum_kb: KnowledgeBase, tmp_path
) -> None:
    entry = pendulum_kb.entries()[0]
    stored_obs, stored_actions = entry.mean_point()
    data = entry.prepared()
    np.testing.assert_allclose(stored_obs, data.obs.mean(axis=0), atol=1e-6)
    np.testing.assert_allclose(stored_actions, data.actions.mean(axis=0), atol=1e-6)
    # An entry consolidated before the shortlist existed has no mean_point in entry.json.
    old = tmp_path / entry.directory.name
    old.mkdir()
    for name in ("entry.json", "dataset.npz"):
        (old / name).write_bytes((entry.directory / name).read_bytes())
    meta = json.loads((old / "entry.json").read_text())
    del meta["mean_point"]
    (old / "entry.json").write_text(json.dumps(meta))
    obs, actions = KnowledgeEntry(old).mean_point()
    np.testing.assert_allclose(obs, stored_obs, atol=1e-6)
    np.testing.assert_allclose(actions, stored_actions, atol=1e-6)
