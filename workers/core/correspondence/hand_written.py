"""Hand-written maps between two stock tasks: a person's knowledge of both bodies.

APGT's mappings file (``workers/core/envs/mappings.yaml``, seed §5.4.1) gives each task's
state variables a physical role and each actuator the joint it drives; read as linear maps in
environment units, it is a map of states *and* actions that a source policy can act through.
Between tasks of different bodies it is the only map measured to carry a skill: on Walker2d
a Hopper source (3,017) acts through it at 522–690 over 5 seeds (skill ratio 0.19–0.23; the
constant policy 90–104), through the dynamics fit at −7 to −16, although the fit agrees
better with Hopper's transition model (ratio 0.75–0.85 against 1.26–1.57). A model of one
body cannot judge a map onto another; the candidate's return in the target's own episodes
(the judge of ``workers.core.transfer.judge``) can (``docs/results.md``, "Maps between
bodies").
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numpy.typing import NDArray

from workers.core.correspondence.affine import AffineMap
from workers.core.dataset import DatasetBounds
from workers.core.envs.bounds import Bounds
from workers.core.envs.mappings import Mappings


def env_unit_affine(
    matrix: NDArray[np.float64], offset: NDArray[np.float64], source: Bounds, target: Bounds
) -> AffineMap:
    """``x = matrix @ y + offset`` in environment units, as a map of normalised points.

    Both sides are normalised per variable (``(v − low) / width``), so the map stays affine;
    its least-squares inverse drives every actuator of a duplicated limb with the source's
    command where the action boxes have equal widths (every stock MuJoCo task's).
    """
    target_width = target.high - target.low
    source_width = np.where(source.high - source.low > 0, source.high - source.low, 1.0)
    normalised = matrix * target_width[None, :] / source_width[:, None]
    bias = (matrix @ target.low + offset - source.low) / source_width
    return AffineMap(normalised, bias)


@cache
def _packaged() -> Mappings:
    """The packaged mappings file, read once per process."""
    return Mappings.load()


def hand_written_between(
    target_env: str, source_env: str, mappings: Mappings | None = None
) -> bool:
    """Whether the mappings file offers a hand-written candidate between the two tasks."""
    mappings = mappings if mappings is not None else _packaged()
    return target_env != source_env and mappings.same_body(target_env, source_env)


def hand_written_maps(
    target_env: str,
    source_env: str,
    source: DatasetBounds,
    target: DatasetBounds,
    mappings: Mappings | None = None,
) -> tuple[AffineMap, AffineMap] | None:
    """The (states, actions) maps the mappings file writes from ``target_env`` to ``source_env``.

    ``None`` where the file does not describe both tasks' states and actions at these sizes,
    where it gives them different kinds of body (``bodies``: a cart-pole's policy cannot act
    through a walker's torso), and between two runs of one task (the env-unit identity is
    that task's map).
    """
    mappings = mappings if mappings is not None else _packaged()
    if not hand_written_between(target_env, source_env, mappings):
        return None
    dims = (len(target.obs.low), len(source.obs.low))
    act_dims = (len(target.actions.low), len(source.actions.low))
    try:
        state = mappings.mapping(target_env, source_env, dims)
        actions = mappings.action_matrix(target_env, source_env, act_dims)
    except (KeyError, ValueError):
        return None
    states = np.zeros((dims[1], dims[0]))
    read = state.indices >= 0
    states[np.flatnonzero(read), state.indices[read]] = 1.0
    offset = np.where(read, 0.0, state.constants).astype(np.float64)
    return (
        env_unit_affine(states, offset, source.obs, target.obs),
        env_unit_affine(actions, np.zeros(act_dims[1]), source.actions, target.actions),
    )
