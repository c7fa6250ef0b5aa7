"""Affine maps between normalised target and source points, both ways.

``y_to_x(y) = y @ matrix.T + bias`` (target → source); ``x_to_y`` is its least-squares
inverse through the pseudo-inverse (where the target has more variables, e.g. irrelevant
ones, the inverse sets them to where the map sends the rest). Like ReBA's alignments and the
identity, an :class:`AffineMap` satisfies :class:`~workers.core.transfer.mapping.SpaceMap`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class AffineMap:
    """``x = matrix @ y + bias`` on normalised points."""

    matrix: NDArray[np.float64]
    """``(|X|, |Y|)``."""
    bias: NDArray[np.float64]
    """``(|X|,)``."""

    @classmethod
    def identity(cls, size: int) -> AffineMap:
        """The identity of ``size`` variables."""
        return cls(np.eye(size), np.zeros(size))

    @classmethod
    def random(cls, rng: np.random.Generator, x_dim: int, y_dim: int) -> AffineMap:
        """A random map (Gaussian entries of variance ``1 / |Y|``) that keeps the box's centre."""
        matrix = rng.normal(0.0, 1.0 / np.sqrt(y_dim), (x_dim, y_dim))
        return cls(matrix, 0.5 - matrix @ np.full(y_dim, 0.5))

    @cached_property
    def _inverse(self) -> NDArray[np.float64]:
        inverse: NDArray[np.float64] = np.linalg.pinv(self.matrix).astype(np.float64)
        return inverse

    def y_to_x(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """Target points ``(n, |Y|)`` to source points ``(n, |X|)``."""
        x = np.asarray(y, np.float64) @ self.matrix.T + self.bias
        return x.astype(np.float32)

    def x_to_y(self, x: NDArray[np.floating]) -> NDArray[np.float32]:
        """Source points to target points (least squares)."""
        y = (np.asarray(x, np.float64) - self.bias) @ self._inverse.T
        return y.astype(np.float32)

    def to(self, device: str) -> AffineMap:
        """Itself: numpy arrays live on the CPU."""
        return self

    def to_dict(self) -> dict[str, list[list[float]] | list[float]]:
        """Plain-JSON form."""
        return {"matrix": self.matrix.tolist(), "bias": self.bias.tolist()}

    @classmethod
    def from_dict(cls, values: dict[str, list[list[float]] | list[float]]) -> AffineMap:
        """Inverse of :meth:`to_dict`."""
        return cls(np.asarray(values["matrix"], np.float64), np.asarray(values["bias"], np.float64))

    def save(self, directory: str | Path, name: str) -> Path:
        """Write ``<name>.json``."""
        path = Path(directory) / f"{name}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"kind": "affine", **self.to_dict()}))
        return path

    @classmethod
    def load(cls, directory: str | Path, name: str) -> AffineMap:
        """Read what :meth:`save` wrote."""
        values = json.loads((Path(directory) / f"{name}.json").read_text())
        return cls.from_dict(values)
