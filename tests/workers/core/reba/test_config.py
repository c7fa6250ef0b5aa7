"""ReBAConfig: Table A.2 defaults, validation, latent size and its JSON form."""

import json
from pathlib import Path

import numpy as np
import pytest

from workers.core.reba.alignment import SpaceAlignment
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


def test_variants_name_the_choices_the_seed_leaves_open() -> None:
    assert ReBAConfig.variant("informative") == ReBAConfig()
    assert (ReBAConfig().init, ReBAConfig().geometry, ReBAConfig().unit_codes) == (
        "he",
        "all_pairs",
        True,
    )
    literal = ReBAConfig.variant("seed-literal", k=3)
    assert (literal.init, literal.geometry, literal.unit_codes, literal.k) == (
        "torch",
        "neighbours",
        False,
        3,
    )
    assert literal.needs_neighbours and not ReBAConfig().needs_neighbours
    with pytest.raises(ValueError, match="variant"):
        ReBAConfig.variant("best")
    for bad in ({"geometry": "some"}, {"init": "xavier"}, {"geometry_points": 1}):
        with pytest.raises(ValueError):
            ReBAConfig(**bad)  # type: ignore[arg-type]


def test_an_alignment_saved_before_the_variants_loads_as_the_seed_literal_one(
    tmp_path: Path,
) -> None:
    literal = ReBAConfig.variant("seed-literal", hidden_sizes=(8,))
    saved = SpaceAlignment(3, 2, literal, seed=1)
    saved.save(tmp_path, "states")
    meta_path = tmp_path / "states.json"
    meta = json.loads(meta_path.read_text())
    for key in ("init", "geometry", "unit_codes", "geometry_points"):
        meta["config"].pop(key)  # what an older version wrote
    meta_path.write_text(json.dumps(meta))
    loaded = SpaceAlignment.load(tmp_path, "states")
    assert loaded.config.unit_codes is False and loaded.config.geometry == "neighbours"
    points = np.random.default_rng(0).random((5, 2))
    assert np.allclose(loaded.y_to_x(points), saved.y_to_x(points))
