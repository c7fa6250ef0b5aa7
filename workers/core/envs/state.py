"""Capture and restore an environment's full state, so a checkpoint can resume mid-episode.

Gymnasium has no state API, so this knows two kinds of environments:

* MuJoCo envs: the simulator's integration state (``mj_getState``: time, qpos, qvel, act,
  warm-start...) is captured exactly.
* Everything else (classic control, toy text, most third-party envs): the unwrapped env's
  plain attributes (numbers, numpy arrays, tuples of numbers) are captured, which is where
  those envs keep their state (``state``, ``s``, ``lastaction``, ``steps_beyond_terminated``).

In both cases the env's RNG and ``TimeLimit``'s step counter come along. The result is plain
JSON (lists, numbers, strings).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

_PLAIN = (bool, int, float, str, type(None), np.integer, np.floating, np.bool_)


def _encode(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return {"__ndarray__": value.tolist(), "dtype": str(value.dtype)}
    if isinstance(value, np.generic):
        return {"__npscalar__": value.item(), "dtype": str(value.dtype)}
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v) for v in value]}
    return value


def _decode(value: Any) -> Any:
    if isinstance(value, dict):
        if "__ndarray__" in value:
            return np.asarray(value["__ndarray__"], dtype=value["dtype"])
        if "__npscalar__" in value:
            return np.dtype(value["dtype"]).type(value["__npscalar__"])
        if "__tuple__" in value:
            return tuple(_decode(v) for v in value["__tuple__"])
    return value


def _is_plain(value: Any) -> bool:
    if isinstance(value, _PLAIN):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "biuf"
    if isinstance(value, tuple):
        return all(isinstance(v, _PLAIN) for v in value)
    return False


def _time_limits(env: gym.Env[Any, Any]) -> list[gym.wrappers.TimeLimit]:
    found = []
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.TimeLimit):
            found.append(env)
        env = env.env
    return found


def _is_mujoco(unwrapped: Any) -> bool:
    return (
        hasattr(unwrapped, "model")
        and hasattr(unwrapped, "data")
        and hasattr(unwrapped, "frame_skip")
    )


def capture_env_state(env: gym.Env[Any, Any]) -> dict[str, Any]:
    """Everything needed to put a fresh copy of ``env`` back where ``env`` is now."""
    unwrapped: Any = env.unwrapped
    state: dict[str, Any] = {
        "elapsed_steps": [t._elapsed_steps for t in _time_limits(env)],
        "np_random": unwrapped.np_random.bit_generator.state,
    }
    if _is_mujoco(unwrapped):
        import mujoco

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.empty(mujoco.mj_stateSize(unwrapped.model, spec), dtype=np.float64)
        mujoco.mj_getState(unwrapped.model, unwrapped.data, physics, spec)
        state["mujoco"] = physics.tolist()
    else:
        state["attributes"] = {
            name: _encode(value)
            for name, value in vars(unwrapped).items()
            if not name.startswith("_np_random") and _is_plain(value)
        }
    return state


def restore_env_state(env: gym.Env[Any, Any], state: dict[str, Any]) -> None:
    """Put ``env`` (already reset once) into a state made by :func:`capture_env_state`."""
    unwrapped: Any = env.unwrapped
    for limit, elapsed in zip(_time_limits(env), state["elapsed_steps"], strict=True):
        limit._elapsed_steps = elapsed
    unwrapped.np_random.bit_generator.state = state["np_random"]
    if "mujoco" in state:
        import mujoco

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        physics = np.asarray(state["mujoco"], dtype=np.float64)
        mujoco.mj_setState(unwrapped.model, unwrapped.data, physics, spec)
        mujoco.mj_forward(unwrapped.model, unwrapped.data)
    else:
        for name, value in state["attributes"].items():
            setattr(unwrapped, name, _decode(value))
