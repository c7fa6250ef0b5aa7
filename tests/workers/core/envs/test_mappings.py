"""The packaged state mappings: every pair of the six tasks, the seed's example, bad files."""

import numpy as np
import pytest
import yaml

from workers.core.apgt import DEFAULT_MAPPINGS, Mappings, StateMapping
from workers.core.envs import TaskSpec, probe_task
from workers.core.envs.mappings import main

SIX = (
    "InvertedPendulum-v5", "InvertedDoublePendulum-v5", "Hopper-v5", "Walker2d-v5",
    "HalfCheetah-v5", "Swimmer-v5",
)  # fmt: skip


@pytest.fixture(scope="module")
def dims() -> dict[str, int]:
    return {env_id: probe_task(TaskSpec(env_id)).observation.dim for env_id in SIX}


def test_the_file_maps_every_pair_of_the_six_tasks_in_their_real_sizes(dims) -> None:
    mappings = Mappings.load()
    for target in SIX:
        for source in SIX:
            mapping = mappings.mapping(target, source, (dims[target], dims[source]))
            mapped = mapping(np.zeros((3, dims[target]), np.float32))
            assert mapped.shape == (3, dims[source])


def test_hoppers_knee_feeds_both_of_walker2ds_knees(dims) -> None:
    mappings = Mappings.load()
    hopper = np.arange(dims["Hopper-v5"], dtype=np.float32)[None]
    walker = mappings.mapping("Hopper-v5", "Walker2d-v5", (11, 17))(hopper)[0]
    names = mappings.names("Walker2d-v5")
    knee = mappings.names("Hopper-v5").index("leg_angle")
    assert walker[names.index("leg_angle")] == walker[names.index("leg_left_angle")] == knee


def test_hoppers_motors_are_fed_and_drive_both_of_walker2ds_legs() -> None:
    mappings = Mappings.load()
    into_hopper = mappings.action_matrix("Walker2d-v5", "Hopper-v5", (6, 3))
    assert np.array_equal(into_hopper, 0.5 * np.hstack([np.eye(3), np.eye(3)]))
    into_walker = mappings.action_matrix("Hopper-v5", "Walker2d-v5", (3, 6))
    assert np.array_equal(into_walker, np.vstack([np.eye(3), np.eye(3)]))


def test_two_legs_stay_two_legs_and_the_pendulums_cart_is_the_cart() -> None:
    mappings = Mappings.load()
    for target, source in (("HalfCheetah-v5", "Walker2d-v5"), ("Walker2d-v5", "HalfCheetah-v5")):
        assert np.array_equal(mappings.action_matrix(target, source, (6, 6)), np.eye(6))
    pendulums = ("InvertedDoublePendulum-v5", "InvertedPendulum-v5")
    assert np.array_equal(mappings.action_matrix(*pendulums, (1, 1)), np.ones((1, 1)))
    swimmer = mappings.action_matrix("Hopper-v5", "Swimmer-v5", (3, 2))
    assert np.array_equal(swimmer, np.eye(3)[:2])  # its two joints: thigh and knee; no foot


def test_actions_name_state_variables_and_match_the_spaces() -> None:
    document = yaml.safe_load(DEFAULT_MAPPINGS.read_text())
    document["actions"]["Hopper-v5"] = ["thigh_angle", "knee"]
    with pytest.raises(ValueError, match=r"actions\.Hopper-v5"):
        Mappings(document)
    mappings = Mappings.load()
    with pytest.raises(ValueError, match="has 4 actions, not 3"):
        mappings.action_matrix("Walker2d-v5", "Hopper-v5", (6, 4))
    del document["actions"]["Hopper-v5"]
    with pytest.raises(KeyError, match="no actions for Hopper-v5"):
        Mappings(document).action_matrix("Walker2d-v5", "Hopper-v5", (6, 3))


def test_the_same_task_is_the_identity_and_a_missing_role_its_default(dims) -> None:
    mappings = Mappings.load()
    obs = np.random.default_rng(0).normal(size=(4, 11)).astype(np.float32)
    np.testing.assert_array_equal(mappings.mapping("Hopper-v5", "Hopper-v5", (11, 11))(obs), obs)
    # A pendulum has no torso height: Hopper's critic reads its standing height instead.
    hopper = mappings.mapping("InvertedPendulum-v5", "Hopper-v5", (4, 11))(np.ones((1, 4)))
    assert hopper[0, mappings.names("Hopper-v5").index("torso_height")] == pytest.approx(1.25)


def test_an_explicit_pair_replaces_the_role_rule() -> None:
    mappings = Mappings.load()
    walker = np.arange(17, dtype=np.float32)[None]
    cheetah = mappings.mapping("Walker2d-v5", "HalfCheetah-v5", (17, 17))(walker)[0]
    names, walker_names = mappings.names("HalfCheetah-v5"), mappings.names("Walker2d-v5")
    assert cheetah[names.index("back_thigh_angle")] == walker_names.index("thigh_angle")
    assert cheetah[names.index("front_thigh_angle")] == walker_names.index("thigh_left_angle")


def test_a_mapping_reads_only_the_size_it_was_made_for() -> None:
    mapping = StateMapping(np.array([1, -1]), np.array([0.0, 7.0], np.float32), target_dim=2)
    np.testing.assert_array_equal(mapping(np.array([[3.0, 4.0]])), [[4.0, 7.0]])
    with pytest.raises(ValueError, match="3 target variables, the mapping reads 2"):
        mapping(np.zeros((1, 3)))


@pytest.mark.parametrize(
    ("document", "message"),
    [
        ({}, "a `tasks` mapping"),
        ({"tasks": {"A-v0": "x"}}, "list of"),
        ({"tasks": {"A-v0": [{"name": "a"}]}, "pairs": {"A-v0": {"B-v0": {}}}}, "both tasks"),
        (
            {"tasks": {"A-v0": [{"name": "a"}], "B-v0": [{"name": "b"}]},
             "pairs": {"A-v0": {"B-v0": {"nope": "a"}}}},
            "B-v0 has no variable 'nope'",
        ),
        (
            {"tasks": {"A-v0": [{"name": "a"}], "B-v0": [{"name": "b"}]},
             "pairs": {"A-v0": {"B-v0": {"b": "zz"}}}},
            "A-v0 has no variable 'zz'",
        ),
    ],
)  # fmt: skip
def test_bad_files_are_refused_saying_where(document: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Mappings(document)


def test_sizes_that_do_not_match_the_envs_are_refused() -> None:
    mappings = Mappings({"tasks": {"A-v0": [{"name": "a"}], "B-v0": [{"name": "b"}]}})
    with pytest.raises(ValueError, match="A-v0 has 1 variables there, its observations have 2"):
        mappings.mapping("A-v0", "B-v0", (2, 1))
    with pytest.raises(KeyError, match="no state variables for C-v0"):
        mappings.mapping("A-v0", "C-v0", (1, 1))


def test_the_checker_prints_every_map(capsys) -> None:
    assert main([str(DEFAULT_MAPPINGS)]) == 0
    import json

    printed = json.loads(capsys.readouterr().out)
    assert set(printed) == set(SIX) and all(len(v) == 5 for v in printed.values())
