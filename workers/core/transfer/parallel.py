"""Aligning a target's (seed, entry) pairs in several processes at once (an ``EntryScorer``).

Every pair of Algorithm 1's inner loop is independent of the others, and so are a pair's two
alignments (states and actions share only their reward pairs: ``pairwise.align_space``).
Each alignment is a small-net training that one core runs at full speed, so on a machine
with C cores the alignments are handed to C child processes
(``workers.core.transfer.pair_process``), one torch thread each, one at a time as each child
becomes free: twice as many pieces as pairs, so an odd number of pairs leaves no core idle
for a whole pair. The caller's process hands them out and, once both alignments of a pair
are back, measures and scores the pair (``pairwise.pair_alignment``, ``score_pair``: under
a second). Every score and alignment is the one
:func:`~workers.core.transfer.simknot.score_locally` gives in this process.

The service does the same across workers with child ``align`` jobs
(``workers.jobs.fanout``); this is the offline path's (``simknot lifelong``).
"""

from __future__ import annotations

import select
from collections import deque
from typing import Any

from workers.core.child_process import ChildProcess
from workers.core.knowledge.base import KnowledgeEntry
from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import Regressors
from workers.core.stopping import StopCheck, StoppedError
from workers.core.transfer.budget import TransferBudget
from workers.core.transfer.pairwise import (
    SPACES,
    PairInputs,
    PairResult,
    Space,
    pair_alignment,
    score_pair,
)
from workers.core.transfer.simknot import Report, ScoringRequest

CHILD_MODULE = "workers.core.transfer.pair_process"
MIN_TARGET_ROWS = 1_000
"""Smaller targets align in about a second: starting a process (importing torch) costs more."""
POLL_SECONDS = 0.25

Unit = tuple[int, KnowledgeEntry, int, Space]
"""One alignment to hand out: (entry position in the request, entry, seed index, space)."""


def worth_processes(budget: TransferBudget, processes: int) -> bool:
    """Whether aligning in ``processes`` children beats aligning here."""
    return processes >= 2 and budget.sampling_steps >= MIN_TARGET_ROWS


class ScoringInProcesses:
    """An ``EntryScorer`` that aligns the pairs in up to ``processes`` child processes."""

    def __init__(self, processes: int) -> None:
        self.processes = processes

    def __call__(
        self, request: ScoringRequest, report: Report, stop: StopCheck
    ) -> list[dict[str, PairResult]]:
        """Per seed: entry id → its alignment and Eq. 5.12 result.

        Raises:
            StoppedError: ``stop`` said so (every child is stopped first).
            RuntimeError: a child failed (its traceback is the message).
        """
        units: deque[Unit] = deque(
            (position, entry, index, space)
            for position, entry in enumerate(request.entries)
            for index in range(len(request.seeds))
            for space in SPACES
        )
        pairs = _PairsInProgress(request, stop)
        children = [ChildProcess(CHILD_MODULE) for _ in range(min(self.processes, len(units)))]
        busy: dict[int, ChildProcess] = {}
        try:
            for child in children:
                child.send("setup", (request.targets, request.reba, request.seeds))
                self._hand_out(child, units, busy)
            report("aligning", 0, pairs.total)
            while busy:
                if stop():
                    raise StoppedError("stopped while aligning")
                fds = [child.fd for child in busy.values() if child.fd is not None]
                select.select(fds, [], [], POLL_SECONDS)
                for child in list(busy.values()):
                    for aligned in self._finished(child):
                        del busy[id(child)]
                        self._hand_out(child, units, busy)  # the child works while we score
                        if pairs.add(*aligned):
                            report("aligning", pairs.done, pairs.total)
        finally:
            for child in children:
                child.close()
        return pairs.rows

    @staticmethod
    def _hand_out(child: ChildProcess, units: deque[Unit], busy: dict[int, ChildProcess]) -> None:
        if units:
            child.send("space", units.popleft())
            busy[id(child)] = child

    @staticmethod
    def _finished(child: ChildProcess) -> list[tuple[Any, ...]]:
        """The alignment ``child`` finished, if it did (a list of at most one)."""
        done = []
        for kind, payload in child.replies():
            if kind == "done":
                done.append(payload)
            elif kind == "stopped":
                raise StoppedError("a child stopped while aligning")
            else:
                raise RuntimeError(f"aligning in a child process failed:\n{payload}")
        if not done and child.ended:
            code = child.close()
            raise RuntimeError(f"an aligning child ended (exit code {code}) without its result")
        return done


class _PairsInProgress:
    """The alignments back so far; a pair is scored here once both of its spaces are."""

    def __init__(self, request: ScoringRequest, stop: StopCheck) -> None:
        self.request, self.stop = request, stop
        self.total = len(request.entries) * len(request.seeds)
        self.done = 0
        self.rows: list[dict[str, PairResult]] = [{} for _ in request.seeds]
        self.halves: dict[tuple[str, int], dict[str, tuple[Any, Any, float]]] = {}
        self.sources: dict[str, tuple[PreparedData, Regressors]] = {}

    def add(
        self,
        position: int,
        entry_id: str,
        index: int,
        space: str,
        alignment: Any,
        history: Any,
        seconds: float,
    ) -> bool:
        """Keep one alignment; ``True`` when it completed (and scored) its pair."""
        halves = self.halves.setdefault((entry_id, index), {})
        halves[space] = (alignment, history, seconds)
        if len(halves) < len(SPACES):
            return False
        del self.halves[(entry_id, index)]
        (states, s_history, s_seconds), (actions, a_history, a_seconds) = (
            halves[space] for space in SPACES
        )
        request = self.request
        target = request.targets[index]
        aligned = pair_alignment(
            (states, s_history), (actions, a_history), target, s_seconds + a_seconds
        )
        source, source_models = self._source(position, entry_id)
        pair = PairInputs(
            source, source_models, target, request.target_models[index],
            request.budget.similarity_actions, request.seeds[index], self.stop,
        )  # fmt: skip
        self.rows[index][entry_id] = score_pair(
            entry_id, aligned, pair, request.budget.dynamics_map_config(),
            request.hand_written(request.entries[position], index),
        )  # fmt: skip
        self.done += 1
        return True

    def _source(self, position: int, entry_id: str) -> tuple[PreparedData, Regressors]:
        """The entry's data and models, loaded once (scoring needs no neighbour index)."""
        if entry_id not in self.sources:
            entry = self.request.entries[position]
            self.sources[entry_id] = (entry.prepared(neighbours=False), entry.source_models())
        return self.sources[entry_id]
