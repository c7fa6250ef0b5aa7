"""Hand-written maps between two bodies: the mappings file read as maps of states and actions."""

import numpy as np
import yaml

from workers.core.correspondence.hand_written import (
    env_unit_affine,
    hand_written_between,
    hand_written_maps,
)
from workers.core.dataset import DatasetBounds
from workers.core.envs.bounds import Bounds
from workers.core.envs.mappings import DEFAULT_MAPPINGS, Mappings
from workers.core.transfer.budget import budget_for


def _bounds(obs: int, actions: int, rng: np.random.Generator) -> DatasetBounds:
    def box(n: int, half: float | None = None) -> Bounds:
        low = -rng.uniform(0.5, 3.0, n) if half is None else np.full(n, -half)
        high = rng.uniform(0.5, 3.0, n) if half is None else np.full(n, half)
        return Bounds(low, high, ("data",) * n)

    return DatasetBounds(box(obs), box(actions, 1.0), box(1))


def test_an_env_unit_map_acts_in_env_units_between_normalised_points() -> None:
    rng = np.random.default_rng(0)
    source, target = _bounds(3, 1, rng), _bounds(4, 1, rng)
    matrix, offset = rng.normal(size=(3, 4)), rng.normal(size=3)
    mapped = env_unit_affine(matrix, offset, source.obs, target.obs)
    y = rng.random((5, 4))
    expected = source.obs.normalise(target.obs.denormalise(y) @ matrix.T + offset)
    assert np.allclose(mapped.y_to_x(y), expected, atol=1e-5)


def test_a_hopper_reads_walker2ds_right_leg_and_drives_both() -> None:
    rng = np.random.default_rng(1)
    hopper, walker = _bounds(11, 3, rng), _bounds(17, 6, rng)
    maps = hand_written_maps("Walker2d-v5", "Hopper-v5", hopper, walker)
    assert maps is not None
    states, actions = maps
    raw = rng.normal(size=(4, 17))
    read = hopper.obs.denormalise(states.y_to_x(walker.obs.normalise(raw)))
    right_leg = [0, 1, 2, 3, 4, 8, 9, 10, 11, 12, 13]  # heights, angles, velocities
    assert np.allclose(read, raw[:, right_leg], atol=1e-4)
    command = rng.uniform(-1, 1, size=(4, 3))
    driven = walker.actions.denormalise(actions.x_to_y(hopper.actions.normalise(command)))
    assert np.allclose(driven, np.hstack([command, command]), atol=1e-5)


def test_no_hand_written_map_for_one_task_an_unknown_one_or_other_sizes() -> None:
    rng = np.random.default_rng(2)
    hopper, walker = _bounds(11, 3, rng), _bounds(17, 6, rng)
    assert hand_written_maps("Hopper-v5", "Hopper-v5", hopper, hopper) is None
    assert hand_written_maps("mymod:MyEnv-v0", "Hopper-v5", hopper, walker) is None
    assert hand_written_maps("Walker2d-v5", "Hopper-v5", hopper, _bounds(18, 6, rng)) is None


def test_hand_written_candidates_only_between_bodies_of_one_kind() -> None:
    rng = np.random.default_rng(4)
    ip, idp, hopper = _bounds(4, 1, rng), _bounds(9, 1, rng), _bounds(11, 3, rng)
    swimmer, walker = _bounds(8, 2, rng), _bounds(17, 6, rng)
    assert hand_written_maps("InvertedDoublePendulum-v5", "InvertedPendulum-v5", ip, idp)
    assert hand_written_maps("Hopper-v5", "InvertedPendulum-v5", ip, hopper) is None
    assert hand_written_maps("InvertedPendulum-v5", "Hopper-v5", hopper, ip) is None
    assert hand_written_maps("Walker2d-v5", "Swimmer-v5", swimmer, walker) is None
    assert hand_written_between("HalfCheetah-v5", "Walker2d-v5")
    assert not hand_written_between("Hopper-v5", "Hopper-v5")  # the identity's case
    # A mappings file without `bodies` offers none (APGT still reads its maps).
    document = yaml.safe_load(DEFAULT_MAPPINGS.read_text())
    document.pop("bodies")
    assert not hand_written_between("Walker2d-v5", "Hopper-v5", Mappings(document))
    assert Mappings(document).mapping("Walker2d-v5", "Hopper-v5", (17, 11)) is not None


def test_the_budget_offers_them_except_as_the_seed_wrote_it() -> None:
    rng = np.random.default_rng(3)
    hopper, walker = _bounds(11, 3, rng), _bounds(17, 6, rng)
    default, seed = (
        budget_for("smoke", "Walker2dEnv"),
        budget_for({"profile": "smoke", "transfer_mode": "seed"}, "Walker2dEnv"),
    )
    assert default.hand_written_maps and "hand_written" in default.candidate_maps()
    assert default.hand_written("Walker2d-v5", "Hopper-v5", hopper, walker) is not None
    assert not seed.hand_written_maps and "hand_written" not in seed.candidate_maps()
    assert seed.hand_written("Walker2d-v5", "Hopper-v5", hopper, walker) is None
