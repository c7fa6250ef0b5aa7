"""Benchmark: would stacking a step's ReBA seeds in one batched network pay, and keep the bits?

A lifelong step aligns every entry with each of the target's seeds: the same shapes, three
times over (issue #16). SAC's seeds are stacked in one batched network; this measures whether
ReBA's could be too. For each alignment shape ``|X|x|Y|`` it builds ``--members`` alignments
(seeds ``0..E-1``, the default ReBA, geometry over all pairs of a sample, Eq. 5.4) and times,
on the same batches:

* ``members_ms``: the loss of Eq. 5.14 and its gradient, member by member, as
  :func:`~workers.core.reba.alignment.train_alignment` computes them (``reba_batch_loss``,
  ``flat_gradient``);
* ``stacked_ms``: the same for all members at once, every layer one ``baddbmm`` over the
  member axis, every reduction per member (:func:`stacked_terms` mirrors ``reba_batch_loss``);
* ``update_ms``: one member's whole update (loss, gradient, AGC, Adam), the denominator of
  the saving: AGC and Adam would stay per member either way.

and whether each member's six loss terms and its gradient are bit for bit its own
computation's (a stacked ReBA must leave the alignments, so the transfers and their curves,
as they are). The data are uniform in [0, 1]: every op here is dense (matrix products,
element-wise maps, reductions), so neither the time nor the rounding path depends on the
values, only on the shapes. Prints one JSON document.

``python -m bench.reba_stacking [--shapes 8x9,17x11,2x1] [--members 3] [--updates 30]
[--repeats 5]``
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from workers.core.nn.flat import adaptive_gradient_clip
from workers.core.nn.optim import FusedAdam
from workers.core.reba.alignment import PointSample, SpaceAlignment, reba_batch_loss
from workers.core.reba.config import ReBAConfig
from workers.core.run_info import git_revision, package_versions

SEQUENCE_A_SHAPES = "8x9,17x11,9x4,17x17,2x1,6x3,1x1,6x6"
"""States then actions of four of sequence A's pairs: Swimmer → IDP, Walker2d → Hopper,
IDP → IP (dense), Walker2d → HalfCheetah."""

Layers = dict[str, list[tuple[Tensor, Tensor]]]
Batch = tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]
"""``x, y, rewards_x, rewards_y, sample_x, sample_y`` (each with the member axis first)."""


def stacked_layers(members: list[SpaceAlignment]) -> tuple[Layers, list[Tensor]]:
    """Every member's parameters as stacked leaves, per layer.

    One ``(E, in, out)`` weight and one ``(E, 1, out)`` bias (copies: the bench only reads them).
    """
    flat = torch.stack([m.nets.flat for m in members])
    layers: Layers = {}
    leaves: list[Tensor] = []
    offset, n = 0, len(members)
    for name, sizes in members[0].nets.sizes.items():
        layers[name] = []
        for fan_in, fan_out in itertools.pairwise(sizes):
            weight = flat[:, offset : offset + fan_in * fan_out].reshape(n, fan_in, fan_out)
            offset += fan_in * fan_out
            bias = flat[:, offset : offset + fan_out].reshape(n, 1, fan_out)
            offset += fan_out
            pair = (weight.clone().requires_grad_(True), bias.clone().requires_grad_(True))
            layers[name].append(pair)
            leaves += pair
    return layers, leaves


def stacked_forward(layers: Layers, name: str, x: Tensor) -> Tensor:
    """Network ``name`` of every member on its own rows, ``(E, B, in) -> (E, B, out)``."""
    for i, (weight, bias) in enumerate(layers[name]):
        x = torch.baddbmm(bias, x, weight)
        if i < len(layers[name]) - 1:
            x = torch.relu(x)
    return x


def _member_mean(values: Tensor) -> Tensor:
    return values.reshape(values.shape[0], -1).mean(dim=1)


def _all_pairs(points: Tensor, z: Tensor) -> Tensor:
    """``all_pairs_geometry_loss`` per member; the data's cosines member by member."""
    n, d = points.shape[1], points.shape[2]
    target = torch.stack([1.0 - 2.0 * torch.cdist(p, p) / d**0.5 for p in points])
    unit = F.normalize(z, dim=-1, eps=1e-8)
    squared = (target - unit @ unit.transpose(1, 2)).square()
    diagonal = squared.diagonal(dim1=1, dim2=2).sum(dim=1)
    return (squared.sum(dim=(1, 2)) - diagonal) / (n * n - n)


def stacked_terms(layers: Layers, config: ReBAConfig, batch: Batch) -> Tensor:
    """``reba_batch_loss`` of every member at once, ``(E, 6)`` (geometry over all pairs)."""
    x, y, rewards_x, rewards_y, sample_x, sample_y = batch
    size = x.shape[1]

    def decode(name: str, codes: Tensor) -> Tensor:
        if config.unit_codes:
            codes = F.normalize(codes, dim=-1, eps=1e-8)
        return stacked_forward(layers, name, codes)

    z_x, z_y = stacked_forward(layers, "f", x), stacked_forward(layers, "g", y)
    l_geometry = _all_pairs(sample_x, stacked_forward(layers, "f", sample_x)) + _all_pairs(
        sample_y, stacked_forward(layers, "g", sample_y)
    )
    weight = torch.exp(-(rewards_x - rewards_y).abs() / (config.delta * config.delta))
    l_align = -(F.cosine_similarity(z_x, z_y, dim=-1) * weight).mean(dim=1)
    decoded_x = decode("f_inv", torch.cat([z_x, z_y], dim=1))
    decoded_y = decode("g_inv", torch.cat([z_y, z_x], dim=1))
    x_from_y, y_from_x = decoded_x[:, size:], decoded_y[:, size:]
    l_rec = _member_mean((x - decoded_x[:, :size]).square()) + _member_mean(
        (y - decoded_y[:, :size]).square()
    )
    x_cycle = decode("f_inv", stacked_forward(layers, "g", y_from_x))
    y_cycle = decode("g_inv", stacked_forward(layers, "f", x_from_y))
    l_cycle = _member_mean((x - x_cycle).square()) + _member_mean((y - y_cycle).square())
    l_norm = torch.linalg.vector_norm(z_x, dim=-1).mean(dim=1) + torch.linalg.vector_norm(
        z_y, dim=-1
    ).mean(dim=1)
    lam = config.lambdas
    total = (
        lam[0] * l_align + lam[1] * l_geometry + lam[2] * l_rec + lam[3] * l_cycle + lam[4] * l_norm
    )
    return torch.stack([l_align, l_geometry, l_rec, l_cycle, l_norm, total], dim=1)


def stacked_gradients(
    layers: Layers, leaves: list[Tensor], config: ReBAConfig, batch: Batch
) -> tuple[Tensor, Tensor]:
    """Every member's terms ``(E, 6)`` and flat gradient ``(E, P)`` (``flat``'s layout)."""
    terms = stacked_terms(layers, config, batch)
    grads = torch.autograd.grad(terms[:, -1].sum(), leaves)
    return terms.detach(), torch.cat([g.reshape(g.shape[0], -1) for g in grads], dim=1)


def member_gradients(member: SpaceAlignment, batch: Batch, e: int) -> tuple[Tensor, Tensor]:
    """Member ``e``'s terms and flat gradient, as ``train_alignment`` computes them."""
    x, y, rewards_x, rewards_y, sample_x, sample_y = (part[e] for part in batch)
    terms = reba_batch_loss(member, x, y, rewards_x, rewards_y, PointSample(sample_x, sample_y))
    return terms.detach(), member.nets.flat_gradient(terms[-1])


def random_batch(n: int, x_dim: int, y_dim: int, size: int, points: int, seed: int) -> Batch:
    """Uniform data in [0, 1] for ``n`` members (see the module docstring)."""
    rng = np.random.default_rng(seed)

    def draw(*shape: int) -> Tensor:
        return torch.from_numpy(rng.random((n, *shape), dtype=np.float32))

    return (
        draw(size, x_dim),
        draw(size, y_dim),
        draw(size),
        draw(size),
        draw(points, x_dim),
        draw(points, y_dim),
    )


def _milliseconds(call: Callable[[], object], updates: int) -> float:
    started = time.perf_counter()
    for _ in range(updates):
        call()
    return 1000 * (time.perf_counter() - started) / updates


def compare_shape(
    x_dim: int, y_dim: int, n_members: int, updates: int, repeats: int, config: ReBAConfig
) -> dict[str, Any]:
    """One shape's row of the report (see the module docstring)."""
    members = [SpaceAlignment(x_dim, y_dim, config, seed) for seed in range(n_members)]
    batch = random_batch(n_members, x_dim, y_dim, config.batch_size, config.geometry_points, 0)
    layers, leaves = stacked_layers(members)
    own = [member_gradients(m, batch, e) for e, m in enumerate(members)]
    stacked, stacked_grad = stacked_gradients(layers, leaves, config, batch)
    optimizer = FusedAdam([members[0].nets.flat], config.lr)

    def one_update() -> None:
        grad = member_gradients(members[0], batch, 0)[1]
        nets = members[0].nets
        clipped = adaptive_gradient_clip(
            nets.flat, grad, nets.unit_ids, nets.n_units, config.agc_clipping
        )
        optimizer.step([clipped])

    timings: dict[str, list[float]] = {"members_ms": [], "stacked_ms": [], "update_ms": []}
    for _ in range(repeats):  # interleaved, so that the guest's drift hits every side alike
        timings["members_ms"].append(_milliseconds(
            lambda: [member_gradients(m, batch, e) for e, m in enumerate(members)], updates
        ))  # fmt: skip
        timings["stacked_ms"].append(
            _milliseconds(lambda: stacked_gradients(layers, leaves, config, batch), updates)
        )
        timings["update_ms"].append(_milliseconds(one_update, updates))
    medians = {key: statistics.median(values) for key, values in timings.items()}
    saved = medians["members_ms"] - medians["stacked_ms"]
    return {
        "shape": f"{x_dim}x{y_dim}",
        **{key: round(value, 3) for key, value in medians.items()},
        **{f"{key}_range": [round(min(v), 3), round(max(v), 3)] for key, v in timings.items()},
        "stacked_against_members": round(medians["stacked_ms"] / medians["members_ms"], 3),
        "saved_share_of_updates": round(saved / (n_members * medians["update_ms"]), 3),
        "terms_equal": [torch.equal(t, stacked[e]) for e, (t, _) in enumerate(own)],
        "gradients_equal": [torch.equal(g, stacked_grad[e]) for e, (_, g) in enumerate(own)],
        "largest_gradient_difference": max(
            float((g - stacked_grad[e]).abs().max()) for e, (_, g) in enumerate(own)
        ),
    }


def main() -> None:
    """Parse the arguments, measure, print the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shapes", default=SEQUENCE_A_SHAPES, help="comma-separated XxY")
    parser.add_argument("--members", type=int, default=3, help="seeds stacked (a step's: 3)")
    parser.add_argument("--updates", type=int, default=30, help="updates per timing")
    parser.add_argument("--repeats", type=int, default=5, help="timings per side and shape")
    args = parser.parse_args()
    try:
        shapes = [tuple(int(d) for d in s.split("x")) for s in args.shapes.split(",")]
    except ValueError:
        parser.error(f"--shapes: {args.shapes!r} is not a comma-separated list of XxY")
    if any(len(s) != 2 or min(s) < 1 for s in shapes) or args.members < 1:
        parser.error("--shapes need two positive sizes each, --members at least 1")
    torch.set_num_threads(1)
    config = ReBAConfig()
    started = time.perf_counter()
    rows = [
        compare_shape(x, y, args.members, args.updates, args.repeats, config) for x, y in shapes
    ]
    report = {
        "members": args.members, "updates": args.updates, "repeats": args.repeats,
        "batch_size": config.batch_size, "geometry_points": config.geometry_points,
        "threads": torch.get_num_threads(), "shapes": rows,
        "seconds": round(time.perf_counter() - started, 1),
        "versions": package_versions(("torch", "numpy")), "git": git_revision(),
    }  # fmt: skip
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
