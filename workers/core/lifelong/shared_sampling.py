"""A step's sampling phase, trained once for its transfer run and its scratch baseline.

Algorithm 1's ``sampling`` phase is ``I_preTL`` steps of SAC from scratch on the step's task,
seeds and SAC settings, and a scratch baseline's first ``I_preTL`` steps are the same
computation (``run_transfer`` with ``method="sac"`` trains them as its own ``sampling``
phase). A sequence trains the one ahead of its step (``SamplingAhead``) and the other in its
baseline lane (``BaselineLane``), two processes. So the process that samples ahead also
publishes its phase here, under the baseline's key (the inputs that fix a baseline fix its
sampling phase), and the lane's baseline continues from a published phase instead of
training it a second time. A checkpoint resumes exactly (the trainer's tests pin it), so the
baseline's curves are the ones it has without this. It works the other way too: a baseline
that starts before its phase is published trains the phase and publishes it, and a step whose
phase the lane published before the step's sampling ahead would start takes it from there
(no process is started). Only a phase both sides start before either has published it is
trained twice.

A published phase is a trainer checkpoint (``SACTrainer.save_checkpoint``) and the phase's
record and training events, pickled as the processes' pipes carry them
(``workers.core.child_process``): the folder is private to the sequence (``mkdtemp``) and only
its own processes write it, so reading it trusts nothing from outside. Each phase is written
under a temporary name and renamed, so a reader sees a whole phase or none.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from workers.core.envs import TaskSpec
from workers.core.lifelong.baseline import baseline_inputs, baseline_key, code_version
from workers.core.sac import SACTrainer
from workers.core.transfer.budget import TransferBudget
from workers.core.transfer.simknot import SampledStart

RECORD = "sampled.pkl"
"""The phase's ``(Phase, events)`` beside its checkpoint."""


def sampling_key(spec: TaskSpec, budget: TransferBudget, seeds: Sequence[int]) -> str:
    """The key a step's sampling phase is published under: its baseline's key."""
    return baseline_key(baseline_inputs(spec, seeds, budget, code_version()))


class SharedSamplings:
    """A sequence's published sampling phases, one folder per key."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory

    @classmethod
    def temporary(cls) -> SharedSamplings:
        """A new private folder; :meth:`remove` deletes it."""
        return cls(Path(tempfile.mkdtemp(prefix="simknot-shared-sampling-")))

    def publish(self, key: str, sampled: SampledStart, checkpoint: Path | None = None) -> None:
        """Publish ``sampled`` under ``key`` (a key published already stays).

        Args:
            key: :func:`sampling_key` of the phase.
            sampled: The phase: its trainer where the phase left off, its record and events.
            checkpoint: A checkpoint of that trainer written already (copied, not rewritten).
        """
        final = self.directory / key
        if final.exists():
            return
        partial = self.directory / f"{key}.{os.getpid()}.partial"
        if checkpoint is None:
            sampled.trainer.save_checkpoint(partial)
        else:
            shutil.copytree(checkpoint, partial)
        (partial / RECORD).write_bytes(
            pickle.dumps((sampled.phase, sampled.events), protocol=pickle.HIGHEST_PROTOCOL)
        )
        try:
            partial.rename(final)
        except OSError:  # published meanwhile by another process
            shutil.rmtree(partial, ignore_errors=True)

    def take(self, key: str) -> SampledStart | None:
        """The phase published under ``key``, ready to continue from (``None``: not yet)."""
        folder = self.directory / key
        if not (folder / RECORD).exists():
            return None
        phase, events = pickle.loads((folder / RECORD).read_bytes())
        return SampledStart(SACTrainer.load_checkpoint(folder), phase, list(events))

    def remove(self) -> None:
        """Delete the folder and every phase in it (twice is harmless)."""
        with contextlib.suppress(FileNotFoundError):
            shutil.rmtree(self.directory)


class PublishedSampling:
    """A step's sampling phase that its baseline's lane published: a finished ``SamplingAhead``.

    It has ``SamplingAhead``'s interface, with no process behind it.
    """

    def __init__(self, sampled: SampledStart) -> None:
        self.sampled: SampledStart | None = sampled

    def take(self, should_stop: Callable[[], bool] | None = None) -> SampledStart:
        """The phase (once)."""
        sampled, self.sampled = self.sampled, None
        if sampled is None:
            raise RuntimeError("the published sampling phase was taken already")
        return sampled

    def close(self) -> None:
        """Release the trainer if the step never took it."""
        if self.sampled is not None:
            self.sampled.trainer.close()
            self.sampled = None
