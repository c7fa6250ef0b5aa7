"""Compiled Q-learning episodes (numba): the seed's 300,000 episodes per task in seconds.

One function steps every supported family, chosen by an integer code, so a single compilation
(cached on disk) serves all of them:

* ``TABLE``: any toy-text env that exposes its transition table ``P`` (FrozenLake, Taxi,
  CliffWalking): outcomes sampled as Gymnasium's ``categorical_sample`` does;
* ``MOUNTAIN_CAR``, ``PENDULUM``, ``ACROBOT``: the classic-control dynamics of Gymnasium 1.x,
  transcribed line by line (``tests/workers/core/tabular`` checks them step for step), observed
  through a :class:`~workers.core.envs.discretize.Grid` exactly as the wrapper observes them
  (float32 observations, angles by ``atan2``).

Randomness comes from SplitMix64 streams whose state the caller owns (a ``uint64`` array), so
nothing global is touched and every run is reproducible from its seed.
"""

from __future__ import annotations

import math

import numba
import numpy as np

TABLE, MOUNTAIN_CAR, PENDULUM, ACROBOT = 0, 1, 2, 3
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


@numba.njit(cache=True)
def uniform(rng: np.ndarray) -> float:
    """One SplitMix64 draw in ``[0, 1)``; advances ``rng[0]``."""
    rng[0] += _GOLDEN
    z = rng[0]
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    z = z ^ (z >> _S31)
    return float(z >> _S11) * _TO_UNIT


@numba.njit(cache=True)
def _wrap(x: float, low: float, high: float) -> float:
    diff = high - low
    while x > high:
        x -= diff
    while x < low:
        x += diff
    return x


@numba.njit(cache=True)
def _acrobot_derivatives(
    theta1: float, theta2: float, dtheta1: float, dtheta2: float, torque: float
) -> tuple[float, float, float, float]:
    """Gymnasium's ``AcrobotEnv._dsdt`` ("book" dynamics), on scalars (no allocation)."""
    m1 = m2 = 1.0
    l1 = 1.0
    lc1 = lc2 = 0.5
    i1 = i2 = 1.0
    g = 9.8
    d1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * math.cos(theta2)) + i1 + i2
    d2 = m2 * (lc2**2 + l1 * lc2 * math.cos(theta2)) + i2
    phi2 = m2 * lc2 * g * math.cos(theta1 + theta2 - math.pi / 2.0)
    phi1 = (
        -m2 * l1 * lc2 * dtheta2**2 * math.sin(theta2)
        - 2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * math.sin(theta2)
        + (m1 * lc1 + m2 * l1) * g * math.cos(theta1 - math.pi / 2)
        + phi2
    )
    ddtheta2 = (torque + d2 / d1 * phi1 - m2 * l1 * lc2 * dtheta1**2 * math.sin(theta2) - phi2) / (
        m2 * lc2**2 + i2 - d2**2 / d1
    )
    ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
    return dtheta1, dtheta2, ddtheta1, ddtheta2


@numba.njit(cache=True)
def _acrobot_step(x: np.ndarray, torque: float, dt: float) -> None:
    """One RK4 step over ``[0, dt]`` (Gymnasium's ``rk4``), then wrap and bound."""
    y0, y1, y2, y3 = x[0], x[1], x[2], x[3]
    a0, a1, a2, a3 = _acrobot_derivatives(y0, y1, y2, y3, torque)
    h = dt / 2.0
    b0, b1, b2, b3 = _acrobot_derivatives(
        y0 + h * a0, y1 + h * a1, y2 + h * a2, y3 + h * a3, torque
    )
    c0, c1, c2, c3 = _acrobot_derivatives(
        y0 + h * b0, y1 + h * b1, y2 + h * b2, y3 + h * b3, torque
    )
    d0, d1, d2, d3 = _acrobot_derivatives(
        y0 + dt * c0, y1 + dt * c1, y2 + dt * c2, y3 + dt * c3, torque
    )
    x[0] = _wrap(y0 + dt / 6.0 * (a0 + 2 * b0 + 2 * c0 + d0), -math.pi, math.pi)
    x[1] = _wrap(y1 + dt / 6.0 * (a1 + 2 * b1 + 2 * c1 + d1), -math.pi, math.pi)
    x[2] = min(max(y2 + dt / 6.0 * (a2 + 2 * b2 + 2 * c2 + d2), -4 * math.pi), 4 * math.pi)
    x[3] = min(max(y3 + dt / 6.0 * (a3 + 2 * b3 + 2 * c3 + d3), -9 * math.pi), 9 * math.pi)


@numba.njit(cache=True)
def reset(family: int, x: np.ndarray, isd_cumulative: np.ndarray, rng: np.ndarray) -> None:
    """Draw an initial state into ``x`` (Gymnasium's reset distributions)."""
    if family == TABLE:
        u = uniform(rng)
        j = 0
        while isd_cumulative[j] <= u and j < isd_cumulative.shape[0] - 1:
            j += 1
        x[0] = j
    elif family == MOUNTAIN_CAR:
        x[0] = -0.6 + 0.2 * uniform(rng)
        x[1] = 0.0
    elif family == PENDULUM:
        x[0] = -math.pi + 2 * math.pi * uniform(rng)
        x[1] = -1.0 + 2.0 * uniform(rng)
    else:
        for i in range(4):
            x[i] = -0.1 + 0.2 * uniform(rng)


@numba.njit(cache=True)
def step(
    family: int,
    x: np.ndarray,
    action: int,
    params: np.ndarray,
    levels: np.ndarray,
    nxt: np.ndarray,
    cumulative: np.ndarray,
    rewards: np.ndarray,
    terminals: np.ndarray,
    rng: np.ndarray,
) -> tuple[float, bool]:
    """Advance ``x`` by one step of ``action``; ``(reward, terminated)``."""
    if family == TABLE:
        s = int(x[0])
        u = uniform(rng)
        j = 0
        while cumulative[s, action, j] <= u and j < cumulative.shape[2] - 1:
            j += 1
        x[0] = nxt[s, action, j]
        return rewards[s, action, j], terminals[s, action, j]
    if family == MOUNTAIN_CAR:
        force, gravity, max_speed = params[0], params[1], params[2]
        min_position, max_position = params[3], params[4]
        goal_position, goal_velocity = params[5], params[6]
        position, velocity = x[0], x[1]
        velocity += (action - 1) * force + math.cos(3 * position) * (-gravity)
        velocity = min(max(velocity, -max_speed), max_speed)
        position += velocity
        position = min(max(position, min_position), max_position)
        if position == min_position and velocity < 0:
            velocity = 0.0
        x[0], x[1] = position, velocity
        return -1.0, position >= goal_position and velocity >= goal_velocity
    if family == PENDULUM:
        g, m, length, dt, max_speed, max_torque = (
            params[0],
            params[1],
            params[2],
            params[3],
            params[4],
            params[5],
        )
        th, thdot = x[0], x[1]
        # Gymnasium's torque is a float32, so (NumPy 2 promotion) its terms are float32.
        torque = np.float32(min(max(levels[action], -max_torque), max_torque))
        normalized = ((th + math.pi) % (2 * math.pi)) - math.pi
        costs = normalized**2 + 0.1 * thdot**2 + np.float32(0.001) * (torque * torque)
        torque_term = np.float32(3.0 / (m * length**2)) * torque
        newthdot = thdot + (3 * g / (2 * length) * math.sin(th) + torque_term) * dt
        newthdot = min(max(newthdot, -max_speed), max_speed)
        x[0], x[1] = th + newthdot * dt, newthdot
        return -costs, False
    _acrobot_step(x, levels[action], params[0])
    terminated = -math.cos(x[0]) - math.cos(x[1] + x[0]) > 1.0
    return (0.0 if terminated else -1.0), terminated


@numba.njit(cache=True)
def observe(
    family: int,
    x: np.ndarray,
    obs: np.ndarray,
    pairs: np.ndarray,
    rest: np.ndarray,
    bins: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
) -> int:
    """The discrete state of ``x``: its table index, or its grid cell (row-major).

    ``obs`` (6 floats) receives the env's float32 observation on the way.
    """
    if family == TABLE:
        return int(x[0])
    if family == MOUNTAIN_CAR:
        obs[0], obs[1] = np.float32(x[0]), np.float32(x[1])
    elif family == PENDULUM:
        obs[0], obs[1], obs[2] = (
            np.float32(math.cos(x[0])),
            np.float32(math.sin(x[0])),
            np.float32(x[1]),
        )
    else:
        obs[0], obs[1] = np.float32(math.cos(x[0])), np.float32(math.sin(x[0]))
        obs[2], obs[3] = np.float32(math.cos(x[1])), np.float32(math.sin(x[1]))
        obs[4], obs[5] = np.float32(x[2]), np.float32(x[3])
    index = 0
    for v in range(pairs.shape[0] + rest.shape[0]):  # variable v: angles first, then the rest
        if v < pairs.shape[0]:
            value = math.atan2(obs[pairs[v, 1]], obs[pairs[v, 0]])
        else:
            value = obs[rest[v - pairs.shape[0]]]
        cell = math.floor((value - low[v]) / (high[v] - low[v]) * bins[v])
        cell = min(max(cell, 0), bins[v] - 1)
        index = index * bins[v] + cell
    return int(index)


@numba.njit(cache=True)
def choose(q: np.ndarray, s: int, epsilon: float, rng: np.ndarray) -> int:
    """ε-greedy with ties among the greedy actions broken uniformly at random."""
    n_actions: int = q.shape[1]
    if epsilon > 0.0 and uniform(rng) < epsilon:
        return min(int(uniform(rng) * n_actions), n_actions - 1)
    best = float(q[s, 0])
    ties = 1
    for a in range(1, n_actions):
        if q[s, a] > best:
            best, ties = float(q[s, a]), 1
        elif q[s, a] == best:
            ties += 1
    pick = min(int(uniform(rng) * ties), ties - 1) if ties > 1 else 0
    for a in range(n_actions):
        if q[s, a] == best:
            if pick == 0:
                return a
            pick -= 1
    return 0


@numba.njit(cache=True)
def run_episodes(
    family: int,
    params: np.ndarray,
    levels: np.ndarray,
    nxt: np.ndarray,
    cumulative: np.ndarray,
    rewards: np.ndarray,
    terminals: np.ndarray,
    isd_cumulative: np.ndarray,
    pairs: np.ndarray,
    rest: np.ndarray,
    bins: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    q: np.ndarray,
    rng: np.ndarray,
    learning_rates: np.ndarray,
    epsilons: np.ndarray,
    gamma: float,
    max_steps: int,
    learn: bool,
    returns: np.ndarray,
) -> int:
    """Run ``len(returns)`` episodes, one after the other, updating ``q`` in place if ``learn``.

    Episode ``e`` explores with ``epsilons[e]`` and learns with ``learning_rates[e]``
    (Q-learning, Watkins and Dayan 1992): ``Q(s,a) += α (r + γ max_a' Q(s',a') - Q(s,a))``,
    without bootstrapping past a terminal state (a time limit still bootstraps). Each
    episode's undiscounted return goes to ``returns[e]``. Returns the steps taken in all.
    """
    x, obs = np.zeros(4), np.zeros(6)
    total = 0
    for e in range(returns.shape[0]):
        reset(family, x, isd_cumulative, rng)
        s = observe(family, x, obs, pairs, rest, bins, low, high)
        episode_return = 0.0
        for _ in range(max_steps):
            a = choose(q, s, epsilons[e], rng)
            r, terminated = step(
                family, x, a, params, levels, nxt, cumulative, rewards, terminals, rng
            )
            s2 = observe(family, x, obs, pairs, rest, bins, low, high)
            episode_return += r
            total += 1
            if learn:
                target = r
                if not terminated:
                    best = q[s2, 0]
                    for b in range(1, q.shape[1]):
                        best = max(best, q[s2, b])
                    target += gamma * best
                q[s, a] += learning_rates[e] * (target - q[s, a])
            s = s2
            if terminated:
                break
        returns[e] = episode_return
    return total
