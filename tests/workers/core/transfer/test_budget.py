import pytest

from workers.core.transfer import budget_for


@pytest.mark.parametrize(
    ("family", "sampling", "transfer"),
    [
        ("InvertedPendulumEnv", 10_000, 10_000),
        ("InvertedDoublePendulumEnv", 10_000, 10_000),
        ("HalfCheetahEnv", 50_000, 100_000),
        ("HopperEnv", 50_000, 25_000),
        ("SwimmerEnv", 50_000, 25_000),
        ("Walker2dEnv", 50_000, 25_000),
    ],
)
def test_paper_budget_is_the_seeds(family: str, sampling: int, transfer: int) -> None:
    budget = budget_for("paper", family)
    assert (budget.sampling_steps, budget.transfer_steps) == (sampling, transfer)
    assert budget.fbo_updates == 4000 and budget.total_steps == 950_000
    assert budget.reba_epochs == 10 and budget.model_epochs == 300
    assert budget.model_patience is None


def test_cpu_and_smoke_scale_down() -> None:
    cpu = budget_for("cpu", "InvertedPendulumEnv")
    assert (cpu.sampling_steps, cpu.transfer_steps, cpu.total_steps) == (2000, 2000, 20_000)
    smoke = budget_for("smoke", "HalfCheetahEnv")
    assert smoke.sampling_steps + smoke.transfer_steps < smoke.total_steps <= 1000


def test_overrides_and_errors() -> None:
    budget = budget_for({"profile": "cpu", "total_steps": 30_000}, "HopperEnv")
    assert budget.total_steps == 30_000 and budget.sampling_steps == 10_000
    with pytest.raises(ValueError, match="unknown budget fields: nope"):
        budget_for({"profile": "cpu", "nope": 1}, "HopperEnv")
    with pytest.raises(ValueError, match="unknown budget profile"):
        budget_for("huge", "HopperEnv")
    with pytest.raises(ValueError, match="exceed total_steps"):
        budget_for({"profile": "smoke", "total_steps": 100}, "HopperEnv")


def test_cpu_budget_guarantees_enough_updates_for_small_data() -> None:
    from workers.core.reba.config import ReBAConfig

    budget = budget_for("cpu", "InvertedPendulumEnv")
    reba = budget.reba_config(ReBAConfig(k=3))
    assert reba.k == 3 and reba.epochs == 5 and reba.min_updates == 2000
    assert reba.epochs_for(n_batches=10) == 200  # 10 batches per epoch: 200 epochs
    assert reba.epochs_for(n_batches=2000) == 5  # the seed's sizes: its epoch count
    assert budget.model_config().min_updates == 2000
    assert budget_for("paper", "HopperEnv").reba_config().min_updates == 0


def test_the_budget_says_which_reba_variant_runs() -> None:
    from workers.core.reba.config import ReBAConfig

    default = budget_for("cpu", "HopperEnv")
    assert default.reba_variant == "informative"
    assert default.reba_config().init == "he" and default.reba_config().geometry == "all_pairs"
    literal = budget_for({"profile": "cpu", "reba_variant": "seed-literal"}, "HopperEnv")
    assert literal.to_dict()["reba_variant"] == "seed-literal"
    config = literal.reba_config()
    assert config == ReBAConfig.variant("seed-literal", epochs=5, min_updates=2000)
    with pytest.raises(ValueError, match="reba_variant"):
        budget_for({"profile": "cpu", "reba_variant": "best"}, "HopperEnv")


def test_the_identity_competes_unless_the_seed_literal_variant_runs() -> None:
    for profile in ("smoke", "cpu", "paper"):
        assert budget_for(profile, "HopperEnv").identity_candidate is True
    literal = budget_for({"profile": "cpu", "reba_variant": "seed-literal"}, "HopperEnv")
    assert literal.identity_candidate is False  # the seed as written
    assert literal.to_dict()["identity_candidate"] is False  # recorded with the run
    both = {"profile": "cpu", "reba_variant": "seed-literal", "identity_candidate": True}
    assert budget_for(both, "HopperEnv").identity_candidate is True
    off = budget_for({"profile": "cpu", "identity_candidate": False}, "HopperEnv")
    assert off.identity_candidate is False
    with pytest.raises(ValueError, match="identity_candidate must be true or false"):
        budget_for({"profile": "cpu", "identity_candidate": 1}, "HopperEnv")


def test_every_profile_shortlists_five_entries_and_takes_overrides() -> None:
    for profile in ("smoke", "cpu", "paper"):
        assert budget_for(profile, "HopperEnv").shortlist == 5
    assert budget_for({"profile": "cpu", "shortlist": 0}, "HopperEnv").shortlist == 0
    with pytest.raises(ValueError, match="shortlist must be non-negative"):
        budget_for({"profile": "cpu", "shortlist": -1}, "HopperEnv")
