"""``service/env_kwargs.json`` is what the installed Gymnasium's constructors take."""

from __future__ import annotations

import json
from pathlib import Path

from workers.core.envs.catalog import UNSETTABLE, build_catalog, kinds_of_annotation

COMMITTED = Path(__file__).resolve().parents[4] / "service" / "env_kwargs.json"


def test_the_committed_catalog_matches_the_installed_gymnasium() -> None:
    committed = json.loads(COMMITTED.read_text())
    assert committed == build_catalog(), (
        "regenerate: python -m workers.core.envs.catalog > service/env_kwargs.json"
    )


def test_the_catalog_knows_the_seed_tasks_and_hides_files_and_rendering() -> None:
    envs = build_catalog()["envs"]
    for env_id in ("InvertedPendulum-v5", "Hopper-v5", "HalfCheetah-v5", "FrozenLake-v1"):
        assert env_id in envs
    for parameters in envs.values():
        assert not UNSETTABLE & set(parameters)
    assert envs["Hopper-v5"]["frame_skip"] == {"default": 4, "kinds": ["integer"]}
    assert envs["FrozenLake-v1"]["is_slippery"]["kinds"] == ["boolean"]
    assert "Ant-v2" not in envs  # a stub that takes only **kwargs: no known parameters


def test_annotations_map_to_json_kinds() -> None:
    assert kinds_of_annotation(float) == {"integer", "number"}
    assert kinds_of_annotation(int) == {"integer"}
    assert kinds_of_annotation(str | None) == {"string", "null"}
    assert kinds_of_annotation(tuple[float, float]) == {"array"}
    assert kinds_of_annotation(dict[str, float]) == {"object"}
    assert kinds_of_annotation(object) == set()
