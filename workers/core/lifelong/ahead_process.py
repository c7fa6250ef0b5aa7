"""The child of :class:`workers.core.lifelong.ahead.SamplingAhead` (``python -m`` runs it).

One ``sample`` request, ``(task spec, budget, seeds, SAC config, folder, share)``: the
``sampling`` phase of Algorithm 1 exactly as :func:`workers.core.transfer.run_transfer` trains
it, then a checkpoint of the trainer in ``folder``, also published in the ``share`` folder
(if not ``None``) for the step's baseline (``workers.core.lifelong.shared_sampling``); the
reply is ``("done", (phase, events))`` or ``("stopped", None)``
(``workers.core.child_process``).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from workers.core.child_process import Replies, serve

NICENESS = 10
"""Ahead of the step that needs it, so below the running step's transfer run and aligning
children, but above its baseline (``baseline_process.NICENESS``), which that step waits for
first."""


def sample(kind: str, payload: Any, replies: Replies, should_stop: Callable[[], bool]) -> None:
    """One ``sample`` request: the sampling phase, its checkpoint, its events."""
    from workers.core.lifelong.ahead import train_sampling_phase
    from workers.core.lifelong.shared_sampling import SharedSamplings, sampling_key

    os.nice(NICENESS)
    spec, budget, seeds, config, folder, share = payload
    sampled = train_sampling_phase(spec, budget, seeds, config, should_stop)
    if sampled is None:
        replies.send("stopped", None)
        return
    sampled.trainer.save_checkpoint(folder)
    sampled.trainer.close()
    if share is not None:
        key = sampling_key(spec, budget, seeds)
        SharedSamplings(Path(share)).publish(key, sampled, checkpoint=Path(folder))
    replies.send("done", (sampled.phase, sampled.events))


if __name__ == "__main__":
    serve(sample)
