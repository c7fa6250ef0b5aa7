"""``simknot train``: SAC from scratch on one task, in-process, into a run folder."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from workers.cli.arguments import json_object, positive, seed_list
from workers.cli.errors import CliError
from workers.core.envs import REWARD_VARIANTS, TaskSpec, TaskSpecError
from workers.core.run_info import write_run_record


def add_parser(commands: Any) -> None:
    """Register ``simknot train``."""
    parser = commands.add_parser(
        "train",
        help="train SAC from scratch on one task (no server)",
        description="Train SAC (seed Table A.3 defaults) on one task for several seeds "
        "stacked in one process. Writes a run folder and prints a JSON summary as the "
        "last line of stdout.",
    )
    parser.add_argument("--env", required=True, help="a registered Gymnasium id")
    parser.add_argument(
        "--env-kwargs",
        type=json_object,
        default={},
        help="JSON object of kwargs for gymnasium.make",
    )
    parser.add_argument("--reward", choices=REWARD_VARIANTS, default="default")
    parser.add_argument("--steps", type=positive, required=True, help="env steps per seed")
    parser.add_argument(
        "--seeds",
        type=seed_list,
        default=[0],
        help="comma-separated seeds, trained as one batch (default: 0)",
    )
    parser.add_argument("--out", type=Path, required=True, help="the run folder to create")
    parser.add_argument(
        "--eval-every",
        type=int,
        default=None,
        help="env steps between evaluations (default: config's 1000)",
    )
    parser.add_argument("--eval-episodes", type=positive, default=None)
    parser.add_argument(
        "--config",
        type=json_object,
        default={},
        help="SAC overrides as JSON, e.g. '{\"batch_size\": 256}'",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=int,
        default=10_000,
        help="env steps between checkpoints in OUT/checkpoint (0: never)",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue the run in OUT from its checkpoint"
    )
    parser.add_argument("--threads", type=positive, default=1, help="torch threads")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)


def _sac_config(args: argparse.Namespace) -> Any:
    from workers.core.sac import SACConfig

    overrides = dict(args.config)
    if args.eval_every is not None:
        overrides["eval_every"] = args.eval_every
    if args.eval_episodes is not None:
        overrides["eval_episodes"] = args.eval_episodes
    try:
        return SACConfig.from_dict(overrides)
    except (TypeError, ValueError) as exc:
        raise CliError(f"--config: {exc}") from exc


def run(args: argparse.Namespace) -> int:
    """Execute ``simknot train``."""
    import torch

    from workers.core.sac.outputs import write_curve, write_seed_artifacts

    torch.set_num_threads(args.threads)
    out: Path = args.out
    checkpoint = out / "checkpoint"
    try:
        task = TaskSpec(args.env, args.env_kwargs, args.reward)
    except ValueError as exc:
        raise CliError(str(exc)) from exc
    trainer = _resumed(args, task, checkpoint) if args.resume else _started(args, task)
    started = time.perf_counter()
    segment = _train_with_progress(args, trainer, checkpoint)
    seconds = time.perf_counter() - started
    if trainer.curve.steps[-1:] != [trainer.num_steps]:  # the curve ends where training did
        final = trainer.evaluate()
        trainer.curve.steps.append(final.step)
        trainer.curve.returns.append(final.returns)
    trainer.save_checkpoint(checkpoint)
    write_curve(trainer, out)
    artifacts = write_seed_artifacts(trainer, out)
    final_returns = trainer.curve.mean_returns()[-1]
    summary = {
        "run_dir": str(out),
        "env_id": task.env_id,
        "reward": task.reward,
        "seeds": trainer.seeds,
        "steps": trainer.num_steps,
        "final_return": {
            str(s): float(r) for s, r in zip(trainer.seeds, final_returns, strict=True)
        },
        "final_return_mean": float(np.mean(final_returns)),
        "final_return_std": float(np.std(final_returns)),
        "steps_per_second": round(segment.steps_per_second, 1),
        "seed_steps_per_second": round(segment.steps_per_second * len(trainer.seeds), 1),
        "seconds": round(seconds, 2),
        "artifacts": {str(k): v for k, v in artifacts.items()},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    trainer.close()
    print(json.dumps(summary))
    return 0


def _resumed(args: argparse.Namespace, task: TaskSpec, checkpoint: Path) -> Any:
    """``--resume``: the trainer saved in ``checkpoint`` (same task, same seeds)."""
    from workers.core.sac import SACTrainer

    if not (checkpoint / "state.json").exists():
        raise CliError(f"--resume: {checkpoint} holds no checkpoint")
    trainer = SACTrainer.load_checkpoint(checkpoint)
    if trainer.task != task or trainer.seeds != args.seeds:
        raise CliError("--resume: the checkpoint is of another task or other seeds")
    return trainer


def _started(args: argparse.Namespace, task: TaskSpec) -> Any:
    """A new trainer, and the run record (seed, config, env, versions) in ``--out``."""
    from workers.core.sac import SACTrainer, UnsupportedTaskError

    out: Path = args.out
    if out.exists() and any(out.iterdir()):
        raise CliError(f"--out: {out} exists and is not empty (use --resume to continue)")
    config = _sac_config(args)
    try:
        trainer = SACTrainer(task, args.seeds, config)
    except (TaskSpecError, UnsupportedTaskError) as exc:
        raise CliError(str(exc)) from exc
    out.mkdir(parents=True, exist_ok=True)
    write_run_record(
        out, kind="train", task=task.to_dict(), seeds=args.seeds, steps=args.steps,
        config=config.to_dict(), env=trainer.env_info.to_dict(),
    )  # fmt: skip
    return trainer


def _train_with_progress(args: argparse.Namespace, trainer: Any, checkpoint: Path) -> Any:
    """Train up to ``--steps``, a bar on stderr unless ``--no-progress``; the segment."""
    from workers.core.sac import ProgressEvent, TrainingEvent

    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(
            total=args.steps, initial=trainer.num_steps, unit="step",
            desc=f"{args.env} x{len(args.seeds)} seeds", file=sys.stderr,
        )  # fmt: skip
    last_done = 0

    def on_event(event: TrainingEvent) -> None:
        nonlocal last_done
        if bar is not None and isinstance(event, ProgressEvent):
            bar.update(event.done - last_done)
            last_done = event.done
            if trainer.curve.steps:
                bar.set_postfix(eval_return=f"{trainer.curve.mean_returns()[-1].mean():.1f}")

    try:
        return trainer.train(
            max(args.steps - trainer.num_steps, 0), callback=on_event,
            checkpoint_dir=checkpoint, checkpoint_every=max(args.checkpoint_every, 0),
        )  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
