"""Aligning a target's (seed, entry) pairs in several processes at once (an ``EntryScorer``).

Every pair of Algorithm 1's inner loop is independent of the others, and the alignment of one
pair is a small-net training that one core runs at full speed, so on a machine with C cores
the pairs are handed to C child processes (``workers.core.transfer.pair_process``), one
torch thread each, one pair at a time as each child becomes free; the caller's process only
hands them out. A child runs exactly :func:`~workers.core.transfer.pairwise.align_and_score`,
so every score and alignment is the one :func:`~workers.core.transfer.simknot.score_locally`
gives in this process.

The service does the same across workers with child ``align`` jobs
(``workers.jobs.fanout``); this is the offline path's (``simknot lifelong``).
"""

from __future__ import annotations

import select
from collections import deque

from workers.core.child_process import ChildProcess
from workers.core.knowledge.base import KnowledgeEntry
from workers.core.stopping import StopCheck, StoppedError
from workers.core.transfer.budget import TransferBudget
from workers.core.transfer.pairwise import PairResult
from workers.core.transfer.simknot import Report, ScoringRequest, score_locally

CHILD_MODULE = "workers.core.transfer.pair_process"
MIN_TARGET_ROWS = 1_000
"""Smaller targets align in about a second: starting a process (importing torch) costs more."""
POLL_SECONDS = 0.25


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
        if len(request.entries) * len(request.seeds) < 2:
            return score_locally(request, report, stop)  # nothing to run side by side
        pairs = deque((entry, index) for entry in request.entries
                      for index in range(len(request.seeds)))  # fmt: skip
        total = len(pairs)
        rows: list[dict[str, PairResult]] = [{} for _ in request.seeds]
        setup = (request.targets, request.target_models, request.reba,
                 request.budget.similarity_actions, request.seeds)  # fmt: skip
        children = [ChildProcess(CHILD_MODULE) for _ in range(min(self.processes, total))]
        busy: dict[int, ChildProcess] = {}
        try:
            for child in children:
                child.send("setup", setup)
                self._hand_out(child, pairs, busy)
            report("aligning", 0, total)
            while busy:
                if stop():
                    raise StoppedError("stopped while aligning")
                fds = [child.fd for child in busy.values() if child.fd is not None]
                select.select(fds, [], [], POLL_SECONDS)
                for child in list(busy.values()):
                    for entry_id, index, result in self._finished(child):
                        rows[index][entry_id] = result
                        del busy[id(child)]
                        report("aligning", total - len(pairs) - len(busy), total)
                        self._hand_out(child, pairs, busy)
        finally:
            for child in children:
                child.close()
        return rows

    @staticmethod
    def _hand_out(
        child: ChildProcess, pairs: deque[tuple[KnowledgeEntry, int]], busy: dict[int, ChildProcess]
    ) -> None:
        if pairs:
            child.send("pair", pairs.popleft())
            busy[id(child)] = child

    @staticmethod
    def _finished(child: ChildProcess) -> list[tuple[str, int, PairResult]]:
        """The pair ``child`` finished, if it did (a list of at most one)."""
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
            raise RuntimeError(f"an aligning child ended (exit code {code}) without its pair")
        return done
