"""``simknot align`` and ``simknot similarity``: ReBA and Eq. 5.12 on two dataset files."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from workers.cli.arguments import existing_dir, existing_file, new_run_folder, positive
from workers.cli.errors import CliError
from workers.cli.progress import StderrProgress


def add_parsers(commands: Any) -> None:
    """Register ``simknot align`` and ``simknot similarity``."""
    align = commands.add_parser(
        "align",
        help="align two datasets' state and action spaces with ReBA (no server)",
        description="Train the ReBA state and action alignments (Eq. 5.14, Table A.2) between "
        "a source and a target dataset (.npz with bounds, as `simknot train` writes). Prints "
        "a JSON summary as the last line.",
    )
    _common(align)
    align.set_defaults(handler=run_align)

    similarity = commands.add_parser(
        "similarity",
        help="dynamics similarity (Eq. 5.12) of two datasets (no server)",
        description="Fit the reward/transition models (Table A.1) and compute Eq. 5.12 "
        "between a source and a target dataset, aligning them first unless --alignment "
        "gives a folder written by `simknot align`. Prints the score as JSON last.",
    )
    _common(similarity)
    similarity.add_argument(
        "--alignment", type=existing_dir, help="reuse the alignment in this folder"
    )
    similarity.add_argument(
        "--actions", type=positive, default=10, help="sampled target actions |A_y| (default 10)"
    )
    similarity.add_argument(
        "--model-epochs",
        type=positive,
        default=300,
        help="epochs of the reward/transition models (default 300)",
    )
    similarity.add_argument(
        "--learned-only",
        action="store_true",
        help="learned maps only: ReBA's and the dynamics fit's, without the identity (default: "
        "where the spaces have the same sizes the identity in env units competes too, as in a "
        "SimKnoT step; never with --reba-variant seed-literal)",
    )
    similarity.add_argument(
        "--no-dynamics-map",
        action="store_true",
        help="fit no dynamics-consistent map beside ReBA's (default: fit one; the map whose "
        "transitions agree best with the source's model wins, as in a SimKnoT step)",
    )
    similarity.set_defaults(handler=run_similarity)


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--source", type=existing_file, required=True, help="source .npz")
    parser.add_argument("--target", type=existing_file, required=True, help="target .npz")
    parser.add_argument("--epochs", type=positive, default=None, help="ReBA epochs (10)")
    parser.add_argument(
        "--no-alignment-loss",
        action="store_true",
        help="drop the alignment term (Table 5.2, w/o A)",
    )
    parser.add_argument(
        "--no-geometry-loss",
        action="store_true",
        help="drop the geometry-preserving term (Table 5.2, w/o GP)",
    )
    parser.add_argument(
        "--reba-variant",
        choices=("informative", "seed-literal"),
        default="informative",
        help="ReBA variant: informative (default) or seed-literal, the seed as written "
        "(docs/simknot-core.md)",
    )
    parser.add_argument(
        "--device",
        default="cpu",
        help="where ReBA, the models and Eq. 5.12 run: cpu (default), cuda, cuda:N, or auto "
        "(a GPU when this machine has one)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True, help="the folder to create")


def _dataset(path: Path, flag: str) -> tuple[Any, str]:
    """The dataset at ``path`` and where its bounds come from (``dataset`` or ``data``)."""
    from workers.core.dataset import Dataset

    dataset = Dataset.load(path)
    if dataset.bounds is not None:
        return dataset, "dataset"
    print(
        f"notice: --{flag} has no normalisation bounds; using the data's own minimum and "
        "maximum of each variable (recorded as bounds from the data)",
        file=sys.stderr,
    )
    return dataset.with_data_bounds(), "data"


def _config(args: argparse.Namespace) -> Any:
    """The ReBA config the flags ask for (``--device`` checked against this machine)."""
    from workers.core.nn.device import resolve_device
    from workers.core.reba.config import ReBAConfig

    try:
        resolve_device(args.device)
    except ValueError as exc:
        raise CliError(f"--device: {exc}") from exc
    config = ReBAConfig.variant(
        args.reba_variant,
        alignment_loss=not args.no_alignment_loss,
        geometry_loss=not args.no_geometry_loss,
        device=args.device,
    )
    return config if args.epochs is None else replace(config, epochs=args.epochs)


def _datasets(args: argparse.Namespace, k: int) -> tuple[dict[str, Any], dict[str, str]]:
    """Both datasets, checked before any long work, and where each one's bounds come from."""
    datasets: dict[str, Any] = {}
    bounds: dict[str, str] = {}
    for name in ("source", "target"):
        try:
            datasets[name], bounds[name] = _dataset(getattr(args, name), name)
        except (ValueError, OSError, KeyError) as exc:
            raise CliError(f"--{name}: {exc}") from exc
        if len(datasets[name]) <= k:
            raise CliError(f"--{name}: {len(datasets[name])} rows; ReBA needs more than k={k}")
    return datasets, bounds


def _prepared(datasets: dict[str, Any], config: Any, progress: StderrProgress) -> list[Any]:
    """The source and the target normalised, with progress lines.

    Their neighbour indices are built only for a variant that reads Eq. 5.11's neighbours
    (the seed-literal one): the default's geometry term is over all pairs of a sub-batch.
    """
    import torch

    from workers.core.knowledge import prepare

    torch.set_num_threads(1)
    index = config.needs_neighbours
    prepared = []
    for name, dataset in datasets.items():
        doing = "indexing" if index else "normalising"
        with progress.phase(f"{doing} the {name} ({len(dataset):,} rows)"):
            prepared.append(
                prepare(dataset, config.k, workers=2, index=index, on_progress=progress.rows(name))
            )
    return prepared


def run_align(args: argparse.Namespace) -> int:
    """Execute ``simknot align``."""
    from workers.core.run_info import write_run_record

    progress = StderrProgress()
    config = _config(args)
    datasets, bounds = _datasets(args, config.k)
    out = new_run_folder(args.out)
    write_run_record(
        out,
        kind="align",
        source=str(args.source),
        target=str(args.target),
        seed=args.seed,
        config=config.to_dict(),
        bounds=bounds,
    )
    source, target = _prepared(datasets, config, progress)
    alignment = _aligned(source, target, config, args.seed, progress)
    alignment.save(out)
    summary = {"out": str(out), **alignment.summary(), "bounds": bounds}
    _finish(out, summary, alignment.diagnostics)
    return 0


def _aligned(source: Any, target: Any, config: Any, seed: int, progress: StderrProgress) -> Any:
    """ReBA on states and actions, with progress lines."""
    from workers.core.transfer import align

    with progress.phase("aligning (ReBA, states then actions)"):
        return align(source, target, config, seed, on_epoch=progress.alignment_epochs("aligning"))


def _finish(
    out: Path, summary: dict[str, Any], diagnostics: dict[str, Any], mapping: str = "reba"
) -> None:
    """Write and print the summary, warning on stderr (and in it) if the alignment collapsed.

    No warning when the score is another map's (``mapping``): nothing rests on the alignment.
    """
    from workers.core.reba.diagnostics import collapse_warning

    warning = collapse_warning(diagnostics) if mapping == "reba" else None
    if warning is not None:
        summary["warning"] = warning
        print(f"warning: {warning}", file=sys.stderr)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary))


def run_similarity(args: argparse.Namespace) -> int:
    """Execute ``simknot similarity``."""
    from workers.core.correspondence.fit import DynamicsMapConfig
    from workers.core.knowledge import train_source_models
    from workers.core.models import ModelConfig
    from workers.core.nn.device import describe_device
    from workers.core.run_info import write_run_record
    from workers.core.transfer.candidates import best_map
    from workers.core.transfer.pairwise import (
        PairInputs,
        alignment_diagnostics,
        score_pair,
        train_target_models,
    )

    progress = StderrProgress()
    config = _config(args)
    datasets, bounds = _datasets(args, config.k)
    given = None if args.alignment is None else _given_alignment(args.alignment, datasets)
    out = new_run_folder(args.out)
    models_config = ModelConfig(epochs=args.model_epochs, device=args.device)
    write_run_record(
        out,
        kind="similarity",
        source=str(args.source),
        target=str(args.target),
        seed=args.seed,
        config=config.to_dict(),
        models=models_config.to_dict(),
        actions=args.actions,
        bounds=bounds,
        identity_candidate="identity_env" in _candidate_maps(args),
        candidate_maps=list(_candidate_maps(args)),
    )
    source, target = _prepared(datasets, config, progress)
    alignment = given
    if alignment is None:
        alignment = _aligned(source, target, config, args.seed, progress)
        alignment.save(out / "alignment")
    with progress.phase("fitting the source's reward and transition models"):
        source_models = train_source_models(
            source, models_config, args.seed, on_epoch=progress.counter("source models", "epochs")
        )
    with progress.phase("fitting the target's reward model"):
        target_models = train_target_models(
            target, models_config, args.seed, on_epoch=progress.counter("target model", "epochs")
        )
    source_models.save(out, "source_models")
    target_models.save(out, "target_models")
    allowed = _candidate_maps(args)
    dynamics = None
    if "dynamics" in allowed:
        dynamics = DynamicsMapConfig(model_epochs=args.model_epochs)
    with progress.phase("scoring Eq. 5.12 and its reference scores"):
        inputs = PairInputs(source, source_models, target, target_models, args.actions, args.seed)
        pair = score_pair("source", alignment, inputs, dynamics=dynamics)
    if pair.alignment.dynamics is not None:
        pair.alignment.dynamics.save(out / "alignment")
    result = best_map(pair.similarity, allowed) if allowed else pair.similarity
    diagnostics = alignment_diagnostics(alignment.states, alignment.actions, target)
    summary = {
        "out": str(out),
        **result.to_dict(),
        "diagnostics": diagnostics,
        "bounds": bounds,
        "device": describe_device(target_models.device),
    }
    _finish(out, summary, diagnostics, result.mapping)
    return 0


def _candidate_maps(args: argparse.Namespace) -> tuple[str, ...]:
    """The maps that compete with ReBA's: as a SimKnoT step's (none for the seed as written)."""
    if args.reba_variant == "seed-literal":
        return ()
    learned = () if args.no_dynamics_map else ("dynamics",)
    return learned if args.learned_only else ("identity_env", *learned)


def _given_alignment(folder: Path, datasets: dict[str, Any]) -> Any:
    """The alignment ``--alignment`` names, checked against the datasets' spaces."""
    from workers.core.transfer import PairAlignment

    try:
        alignment = PairAlignment.load(folder)
    except (OSError, KeyError, ValueError) as exc:
        raise CliError(f"--alignment: {exc}") from exc
    source, target = datasets["source"], datasets["target"]
    dims = (
        alignment.states.x_dim,
        alignment.states.y_dim,
        alignment.actions.x_dim,
        alignment.actions.y_dim,
    )
    spaces = (
        source.obs.shape[1],
        target.obs.shape[1],
        source.actions.shape[1],
        target.actions.shape[1],
    )
    if dims != spaces:
        raise CliError("--alignment: it aligns spaces of other sizes than these datasets")
    return alignment
