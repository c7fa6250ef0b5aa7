"""Twins of stock tasks through fixed, known transformations: maps with a right answer.

A twin is a stock task seen through a fixed linear change of its observation and action
variables, so the correspondence between the twin (a target) and the stock task (a source) is
known exactly and a learned map can be scored against it (``bench/map_quality.py``):

* ``reordered``: the observation variables and the action variables permuted;
* ``rescaled``: each observation variable multiplied by a factor in ±[1/4, 4] (about half of
  them negative: sign-flipped), each action variable sign-flipped or not;
* ``shuffled``: both at once (permuted, rescaled, sign-flipped);
* ``padded``: the observation followed by irrelevant variables, AR(1) noise that no action
  moves and no reward reads (``|Y| > |X|``, so the identity cannot compete);
* ``duplicated``: one actuator driven by two action variables, which the task averages
  (``|A_Y| = |A_X| + 1``).

Each transformation is drawn once from a generator keyed by (task, variant), so a twin is the
same everywhere. The module registers ``<Task>-<variant>-v0`` for InvertedPendulum-v5,
HalfCheetah-v5, Hopper-v5 and Walker2d-v5 when imported; name a twin as Gymnasium does with its
module, ``workers.core.envs.twins:HalfCheetah-shuffled-v0``, or list the module in
``SIMKNOT_ENV_MODULES`` and use the plain id (:mod:`workers.core.envs.registry`). It is also
the example of how users bring their own envs.

In environment units, with ``x`` the stock task's observation and ``y`` the twin's:
``y = obs_matrix @ x`` (plus the noise of ``padded``), and the stock task receives
``a_x = action_matrix @ a_y``. :func:`twin_maps` gives the true maps both ways.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Any, Final

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

VARIANTS: Final = ("reordered", "rescaled", "shuffled", "padded", "duplicated")
BASE_TASKS: Final = {
    "InvertedPendulum": "InvertedPendulum-v5",
    "HalfCheetah": "HalfCheetah-v5",
    "Hopper": "Hopper-v5",
    "Walker2d": "Walker2d-v5",
}
"""Twin name prefix → the stock task it transforms."""
SCALE_RANGE: Final = (0.25, 4.0)
"""Magnitudes of ``rescaled``'s factors (log-uniform)."""
NOISE_PERSISTENCE: Final = 0.95
"""``padded``'s AR(1) coefficient: ``ξ' = 0.95 ξ + N(0, NOISE_SCALE²)``."""
NOISE_SCALE: Final = 0.3


@dataclass(frozen=True)
class TwinTransform:
    """The fixed linear change of variables of one twin (environment units)."""

    obs_matrix: NDArray[np.float64]
    """``(|X| + extra, |X|)``: ``y = obs_matrix @ x``; padded rows are zero (noise there)."""
    action_matrix: NDArray[np.float64]
    """``(|A_X|, |A_Y|)``: the stock task receives ``action_matrix @ a_y``."""
    extra_obs: int = 0
    """Irrelevant noise variables appended to the observation (``padded``)."""

    def source_obs(self, y: NDArray[np.floating]) -> NDArray[np.float64]:
        """The true map of twin observations ``(n, |Y|)`` to stock ones ``(n, |X|)``."""
        return np.asarray(y, np.float64) @ np.linalg.pinv(self.obs_matrix).T

    def source_actions(self, a_y: NDArray[np.floating]) -> NDArray[np.float64]:
        """What the stock task receives for twin actions ``(n, |A_Y|)``."""
        return np.asarray(a_y, np.float64) @ self.action_matrix.T

    def twin_actions(self, a_x: NDArray[np.floating]) -> NDArray[np.float64]:
        """Twin actions that make the stock task receive ``a_x`` (the least-norm ones)."""
        return np.asarray(a_x, np.float64) @ np.linalg.pinv(self.action_matrix).T


def _generator(base: str, variant: str) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(f"{base}/{variant}".encode()))


def _permutation(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """A permutation matrix that moves every variable where ``n > 1``."""
    order = np.arange(n)
    while n > 1 and np.any(order == np.arange(n)):
        order = rng.permutation(n)
    return np.eye(n)[order]


def _signs(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """±1 per variable, at least one of them −1."""
    signs = rng.choice([-1.0, 1.0], size=n)
    signs[rng.integers(n)] = -1.0
    return signs


def make_transform(base: str, variant: str, obs_dim: int, act_dim: int) -> TwinTransform:
    """The transformation of twin ``variant`` of task ``base`` (the same on every call)."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown twin variant {variant!r}; use one of {', '.join(VARIANTS)}")
    rng = _generator(base, variant)
    obs, actions, extra = np.eye(obs_dim), np.eye(act_dim), 0
    if variant in ("reordered", "shuffled"):
        obs, actions = _permutation(rng, obs_dim), _permutation(rng, act_dim)
    if variant in ("rescaled", "shuffled"):
        low, high = np.log(SCALE_RANGE[0]), np.log(SCALE_RANGE[1])
        magnitudes = np.exp(rng.uniform(low, high, size=obs_dim))
        obs = np.diag(magnitudes * _signs(rng, obs_dim)) @ obs
        actions = actions @ np.diag(_signs(rng, act_dim))
    if variant == "padded":
        extra = max(2, obs_dim // 2)
        obs = np.vstack([obs, np.zeros((extra, obs_dim))])
    if variant == "duplicated":
        actuator = int(rng.integers(act_dim))
        copy = np.zeros((act_dim, 1))
        actions = np.hstack([actions, copy])
        actions[actuator, actuator] = actions[actuator, -1] = 0.5
    return TwinTransform(obs, actions, extra)


class TwinEnv(gym.Wrapper[NDArray[np.float64], NDArray[np.float64], Any, Any]):
    """A stock env seen through a :class:`TwinTransform`."""

    def __init__(self, env: gym.Env[Any, Any], transform: TwinTransform) -> None:
        super().__init__(env)
        self.transform = transform
        base_actions = env.action_space
        assert isinstance(base_actions, gym.spaces.Box)
        low, high = self._action_bounds(base_actions)
        self.action_space = gym.spaces.Box(low, high, dtype=np.float32)  # type: ignore[assignment]
        size = transform.obs_matrix.shape[0]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float64)
        self._noise = np.zeros(transform.extra_obs)

    def _action_bounds(
        self, box: gym.spaces.Box
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Each twin action variable takes the bounds of the stock variable it drives."""
        if not np.allclose(box.low, -box.high):
            raise ValueError("twins are defined for action boxes symmetric about 0")
        driven = np.argmax(np.abs(self.transform.action_matrix), axis=0)
        return box.low[driven].astype(np.float32), box.high[driven].astype(np.float32)

    def _observe(self, x: NDArray[np.floating]) -> NDArray[np.float64]:
        y = self.transform.obs_matrix @ np.asarray(x, np.float64)
        if self.transform.extra_obs:
            y[-self.transform.extra_obs :] = self._noise
        return y

    def reset(self, **kwargs: Any) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Reset the stock env (and draw the noise variables' start)."""
        x, info = self.env.reset(**kwargs)
        self._noise = self.np_random.normal(0.0, 1.0, self.transform.extra_obs)
        return self._observe(x), info

    def step(
        self, action: NDArray[np.floating]
    ) -> tuple[NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        """Step the stock env with the actions it receives."""
        a_x = self.transform.action_matrix @ np.asarray(action, np.float64)
        x, reward, terminated, truncated, info = self.env.step(a_x.astype(np.float32))
        noise = self.np_random.normal(0.0, NOISE_SCALE, self.transform.extra_obs)
        self._noise = NOISE_PERSISTENCE * self._noise + noise
        return self._observe(x), float(reward), terminated, truncated, info


def make_twin(base: str, variant: str, **env_kwargs: Any) -> TwinEnv:
    """Gymnasium's entry point: twin ``variant`` of ``BASE_TASKS[base]``."""
    stock = gym.make(BASE_TASKS[base], **env_kwargs).unwrapped
    obs_shape, act_shape = stock.observation_space.shape, stock.action_space.shape
    assert obs_shape is not None and act_shape is not None
    return TwinEnv(stock, make_transform(base, variant, obs_shape[0], act_shape[0]))


def twin_id(base: str, variant: str) -> str:
    """The registered id of a twin (without the module prefix)."""
    return f"{base}-{variant}-v0"


def twin_of(env_id: str) -> tuple[str, str] | None:
    """``(stock env id, variant)`` of a twin id (with or without this module's prefix)."""
    name = env_id.rpartition(":")[2]
    for base in BASE_TASKS:
        for variant in VARIANTS:
            if name == twin_id(base, variant):
                return BASE_TASKS[base], variant
    return None


def twin_transform(env_id: str) -> TwinTransform:
    """The transformation of a registered twin, built from its stock task's spaces."""
    found = twin_of(env_id)
    if found is None:
        raise ValueError(f"{env_id!r} is not a twin of this module")
    stock_id, variant = found
    base = next(name for name, stock in BASE_TASKS.items() if stock == stock_id)
    spec = gym.spec(stock_id)
    env = gym.make(spec.id).unwrapped
    try:
        obs_shape, act_shape = env.observation_space.shape, env.action_space.shape
        assert obs_shape is not None and act_shape is not None
        return make_transform(base, variant, obs_shape[0], act_shape[0])
    finally:
        env.close()


def register_twins() -> list[str]:
    """Register every twin (idempotent); their ids."""
    ids = []
    for base, stock_id in BASE_TASKS.items():
        steps = gym.spec(stock_id).max_episode_steps
        for variant in VARIANTS:
            env_id = twin_id(base, variant)
            if env_id not in gym.registry:
                gym.register(
                    env_id,
                    entry_point="workers.core.envs.twins:make_twin",
                    kwargs={"base": base, "variant": variant},
                    max_episode_steps=steps,
                )
            ids.append(env_id)
    return ids


register_twins()
