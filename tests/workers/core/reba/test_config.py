"""ReBAConfig: Table A.2 defaults, validation, latent size and its JSON form."""

import json

import pytest

from workers.core.reba.config import ReBAConfig


def test_defaults_are_table_a2() -> None:
    config = ReBAConfig()
    assert config.hidden_sizes == (64, 64, 64, 64)
    assert config.lambdas == (1.0, 1.0, 1.0, 0.5, 0.05)
    assert (config.delta, config.k, config.lr, config.agc_clipping) == (0.25, 2, 0.01, 0.01)
    assert (config.batch_size, config.epochs) == (512, 10)
    assert config.alignment_loss and config.geometry_loss and config.latent_size is None


def test_latent_size() -> None:
    assert ReBAConfig().latent_for(17, 11) == 18
    assert ReBAConfig().latent_for(2, 3) == 4
    assert ReBAConfig(latent_size=7).latent_for(17, 11) == 7


@pytest.mark.parametrize(
    "changes",
    [
        {"epochs": -1},
        {"batch_size": 0},
        {"k": 0},
        {"delta": 0.0},
        {"lr": -1e-3},
        {"agc_clipping": 0.0},
        {"lambdas": (1.0, 1.0, 1.0, 0.5)},
    ],
)
def test_invalid_settings_are_rejected(changes: dict) -> None:
    with pytest.raises(ValueError):
        ReBAConfig(**changes)


def test_json_round_trip_and_unknown_keys() -> None:
    config = ReBAConfig(hidden_sizes=(8, 4), lambdas=(1.0, 0.0, 2.0, 0.5, 0.1), epochs=0)
    restored = ReBAConfig.from_dict(json.loads(json.dumps(config.to_dict())))
    assert restored == config and isinstance(restored.hidden_sizes, tuple)
    with pytest.raises(ValueError, match="unknown ReBA settings: colour"):
        ReBAConfig.from_dict({"colour": 1, "epochs": 3})
