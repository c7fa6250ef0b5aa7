import numpy as np

from workers.core.transfer.pairwise import mapping_diagnostics


class IdentityAlignment:
    def encode_y(self, y: np.ndarray) -> np.ndarray:
        return y

    def decode_y(self, z: np.ndarray) -> np.ndarray:
        return z

    def y_to_x(self, y: np.ndarray) -> np.ndarray:
        return y


class CollapsedAlignment(IdentityAlignment):
    def decode_y(self, z: np.ndarray) -> np.ndarray:
        return np.full_like(z, 0.5)

    def y_to_x(self, y: np.ndarray) -> np.ndarray:
        return np.full_like(y, 0.5)


def test_diagnostics_tell_a_working_mapping_from_a_collapsed_one() -> None:
    rng = np.random.default_rng(0)
    source = rng.random((500, 3)).astype(np.float32)
    target = (rng.random((400, 3)) * 0.5).astype(np.float32)
    good = mapping_diagnostics(IdentityAlignment(), source, target)  # type: ignore[arg-type]
    assert good["reconstruction_ratio"] == 0.0
    expected_spread = target.std(axis=0).mean() / source.std(axis=0).mean()
    assert abs(good["mapped_spread"] - expected_spread) < 1e-6
    bad = mapping_diagnostics(CollapsedAlignment(), source, target)  # type: ignore[arg-type]
    assert bad["mapped_spread"] == 0.0
    # Predicting a constant 0.5 for data of mean ~0.25: worse than the mean predictor.
    assert bad["reconstruction_ratio"] > 1.0
