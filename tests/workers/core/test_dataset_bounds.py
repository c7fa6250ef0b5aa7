"""``Dataset.with_data_bounds``: bounds for a dataset whose spaces are unknown."""

from __future__ import annotations

import numpy as np

from workers.core.dataset import Dataset
from workers.core.knowledge.prepared import normalise


def test_bounds_from_the_data_cover_it_and_say_so(tmp_path) -> None:
    rng = np.random.default_rng(0)
    n = 50
    obs = rng.normal(size=(n, 3)).astype(np.float32)
    obs[:, 2] = 4.0  # a constant variable
    data = Dataset(
        obs=obs,
        actions=rng.uniform(-2, 2, size=(n, 1)).astype(np.float32),
        rewards=rng.normal(size=n).astype(np.float32),
        next_obs=(obs + 0.1).astype(np.float32),
        terminated=np.zeros(n, bool),
        truncated=np.zeros(n, bool),
    )
    bounded = data.with_data_bounds()
    b = bounded.bounds
    assert b is not None
    states = np.concatenate([obs, obs + 0.1])
    np.testing.assert_allclose(b.obs.low, states.min(axis=0), rtol=1e-6)
    np.testing.assert_allclose(b.obs.high, states.max(axis=0), rtol=1e-6)
    assert set(b.obs.source) == set(b.actions.source) == set(b.rewards.source) == {"data"}
    scaled = normalise(bounded)
    for part in scaled:
        assert part.min() >= 0.0 and part.max() <= 1.0 + 1e-6
    assert np.all(scaled[0][:, 2] == 0.0)  # constant: 0, not a division by zero
    reloaded = Dataset.load(bounded.save(tmp_path / "d.npz")).bounds
    assert reloaded is not None  # saved with the dataset, and where they came from
    np.testing.assert_array_equal(reloaded.obs.low, b.obs.low)
    np.testing.assert_array_equal(reloaded.actions.high, b.actions.high)
    assert reloaded.obs.source == b.obs.source
    assert data.bounds is None  # the original is unchanged
