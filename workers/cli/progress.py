"""Progress lines on stderr for the offline commands' long phases.

Each phase prints one line when it starts and one when it ends (with its wall time); a phase
with countable work (rows indexed, epochs trained) adds a line at most every
``EVERY_SECONDS`` in between. Lines start with ``progress:``, so a script reading stderr can
tell them from the one-line errors, notices and warnings. The JSON result stays on stdout.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

EVERY_SECONDS = 5.0
"""Least time between two advance lines of one phase."""


class StderrProgress:
    """Prints phases and their advance.

    Args:
        stream: Where the lines go (standard error unless a test says otherwise).
        every: Least seconds between two advance lines of a phase (``EVERY_SECONDS``).
    """

    def __init__(self, stream: TextIO | None = None, every: float = EVERY_SECONDS) -> None:
        self._stream = stream
        self._every = every

    def _print(self, text: str) -> None:
        print(f"progress: {text}", file=self._stream or sys.stderr, flush=True)

    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        """Announce ``name``, run the block, then say how long it took."""
        started = time.monotonic()
        self._print(f"{name} ...")
        yield
        self._print(f"{name}: done in {time.monotonic() - started:.1f} s")

    def counter(self, name: str, unit: str) -> Callable[[int, int], None]:
        """A ``(done, total)`` callback printing ``name: done/total unit`` now and then.

        The first report and the last (``done == total``) always print.
        """
        started = time.monotonic()
        last = [-float("inf")]

        def report(done: int, total: int) -> None:
            now = time.monotonic()
            if done < total and now - last[0] < self._every:
                return
            last[0] = now
            share = 100.0 * done / max(total, 1)
            self._print(f"{name}: {done:,}/{total:,} {unit} ({share:.0f} %), {now - started:.1f} s")

        return report

    def rows(self, name: str) -> Callable[[str, int, int], None]:
        """A ``prepare(on_progress=...)`` callback: one row counter per indexed space."""
        counters: dict[str, Callable[[int, int], None]] = {}

        def report(space: str, done: int, total: int) -> None:
            if space not in counters:
                counters[space] = self.counter(f"indexing the {name} {space}", "rows")
            counters[space](done, total)

        return report

    def alignment_epochs(self, name: str) -> Callable[[str, int, dict[str, float]], None]:
        """An ``align(on_epoch=...)`` callback: ``name space: epoch N, loss L`` now and then."""
        last = [-float("inf")]

        def report(space: str, epoch: int, losses: dict[str, float]) -> None:
            now = time.monotonic()
            if now - last[0] < self._every:
                return
            last[0] = now
            self._print(f"{name} {space}: epoch {epoch + 1} done, loss {sum(losses.values()):.4g}")

        return report
