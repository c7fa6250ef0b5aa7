"""ReBA hyperparameters: Table A.2, plus the choices the seed leaves open.

Two variants (``ReBAConfig.variant(name)``, and a budget's ``reba_variant``):

* ``"informative"`` (the default): He initialisation, the geometry term as Eq. 5.4 over all
  pairs of a uniform sub-batch, decoders that read the code's direction. Its alignments keep
  the data's structure (``docs/simknot-core.md`` gives the measurements that chose each).
* ``"seed-literal"``: the seed as written, for replication: PyTorch's default
  initialisation, Eq. 5.11's k nearest neighbours, decoders on the raw code. At the ``cpu``
  budget's data sizes its state alignment collapses (every target state maps to one point).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from workers.core.configs import config_from_dict, config_to_dict
from workers.core.nn.device import check_device_name
from workers.core.nn.flat import Init

Geometry = Literal["all_pairs", "neighbours"]
VARIANTS = ("informative", "seed-literal")


@dataclass(frozen=True)
class ReBAConfig:
    """Reward-Based Alignment settings (seed §5.1, Eq. 5.14, Table A.2)."""

    init: Init = "he"
    """Weight initialisation (the seed is silent): ``"he"`` (ReLU-scaled, zero biases) or
    ``"torch"`` (U(±1/√fan_in), which passes 0.0002 of the input's spread through the ten
    layers of encoder + decoder, so the codes start at ~0)."""

    geometry: Geometry = "all_pairs"
    """How the geometry-preserving term is estimated: ``"all_pairs"`` is Eq. 5.4 over every
    pair of ``geometry_points`` points drawn uniformly from each dataset per update;
    ``"neighbours"`` is Eq. 5.11 over each batch point's k nearest neighbours (whose target
    cosines are ~0.99, which codes that are all parallel satisfy)."""

    geometry_points: int = 256
    """Points per side of the all-pairs estimate (``geometry="all_pairs"``)."""

    unit_codes: bool = True
    """Decoders read the code's direction ``z/‖z‖`` only. Every cross-domain term (Eq. 5.2,
    5.4) is blind to a code's magnitude, so nothing makes ``‖f(x)‖`` and ``‖g(y)‖`` agree, and
    a decoder that reads the magnitude puts ``f⁻¹(g(y))`` off the data. ``False``: the seed's
    decoders on the raw code."""

    hidden_sizes: tuple[int, ...] = (64, 64, 64, 64)
    """Hidden layers of each encoder and decoder (4 × 64 ReLU, linear output)."""

    latent_size: int | None = None
    """Size of the shared latent space; ``None`` means ``max(|X|, |Y|) + 1``."""

    lambdas: tuple[float, float, float, float, float] = (1.0, 1.0, 1.0, 0.5, 0.05)
    """Weights of alignment, geometry, reconstruction, cycle and latent norm (Eq. 5.14)."""

    delta: float = 0.25
    """δ of the reward similarity ``W = exp(-|Δr| / δ²)`` (Eq. 5.3)."""

    k: int = 2
    """Neighbours per point in the geometry-preserving loss (Eq. 5.11)."""

    lr: float = 0.01
    """Adam learning rate."""

    batch_size: int = 512
    """Matched pairs per update."""

    epochs: int = 10
    """Passes over the matched pairs ``D(Dx, Dy)``."""

    min_updates: int = 0
    """Train for more epochs if ``epochs`` would take fewer updates than this. The seed's
    10 epochs over 1M rows are ~20,000 updates; over a few thousand rows they are a few
    hundred, too few for the networks to learn anything (decoders then output the mean).
    0 (the default) keeps exactly ``epochs``."""

    agc_clipping: float = 0.01
    """Adaptive Gradient Clipping factor λ (Brock et al. 2021)."""

    alignment_loss: bool = True
    """Use the alignment term (off: Table 5.2's "w/o A")."""

    geometry_loss: bool = True
    """Use the geometry-preserving term (off: Table 5.2's "w/o GP")."""

    device: str = "cpu"
    """Where the networks train and map (:mod:`workers.core.nn.device`): ``"cpu"``,
    ``"cuda"``, ``"cuda:N"`` or ``"auto"``. Not part of the method: a saved alignment loads
    on the CPU unless asked otherwise."""

    def __post_init__(self) -> None:
        if self.epochs < 0 or self.min_updates < 0 or self.batch_size < 1 or self.k < 1:
            raise ValueError("epochs and min_updates must be >= 0, batch_size and k >= 1")
        if self.delta <= 0 or self.lr <= 0 or self.agc_clipping <= 0:
            raise ValueError("delta, lr and agc_clipping must be positive")
        if self.latent_size is not None and self.latent_size < 1:
            raise ValueError("latent_size must be at least 1 (or None for max(|X|, |Y|) + 1)")
        if len(self.lambdas) != 5:
            raise ValueError("lambdas must hold 5 weights (Eq. 5.14)")
        if self.geometry not in ("all_pairs", "neighbours"):
            raise ValueError(f"geometry must be 'all_pairs' or 'neighbours', not {self.geometry!r}")
        if self.init not in ("he", "torch"):
            raise ValueError(f"init must be 'he' or 'torch', not {self.init!r}")
        if self.geometry_points < 2:
            raise ValueError("geometry_points must be at least 2")
        check_device_name(self.device)

    @classmethod
    def variant(cls, name: str, **changes: Any) -> ReBAConfig:
        """The settings of a named variant (see the module docstring), with ``changes``."""
        if name == "informative":
            return cls(**changes)
        if name == "seed-literal":
            literal = {"init": "torch", "geometry": "neighbours", "unit_codes": False}
            return cls(**{**literal, **changes})
        raise ValueError(f"unknown ReBA variant {name!r}; use one of {', '.join(VARIANTS)}")

    @property
    def needs_neighbours(self) -> bool:
        """Whether training reads the datasets' neighbour indices."""
        return self.geometry_loss and self.geometry == "neighbours"

    def epochs_for(self, n_batches: int) -> int:
        """Epochs to run when one epoch is ``n_batches`` updates (see ``min_updates``)."""
        if n_batches < 1:
            return self.epochs
        return max(self.epochs, -(-self.min_updates // n_batches))

    def latent_for(self, x_dim: int, y_dim: int) -> int:
        """The latent size for spaces of ``x_dim`` and ``y_dim`` variables."""
        return max(x_dim, y_dim) + 1 if self.latent_size is None else self.latent_size

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return config_to_dict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ReBAConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        return config_from_dict(cls, values, "ReBA")
