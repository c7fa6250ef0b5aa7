"""Cooperative stopping: how often the core's loops ask ``should_stop``, and what they do.

Every long loop of the core takes ``should_stop: Callable[[], bool] | None`` (``None``: run to
the end) and asks it at a bounded interval of *time*, not of iterations, since an iteration
costs anything from a microsecond (a tabular step) to seconds (a batch of a big model):

* at its natural boundaries (an epoch, a progress report), as it always did, and
* in between, at most once every ``POLL_SECONDS`` of work (:class:`StopPoller`).

What a stopped loop does depends on what it computes. A loop with a meaningful partial result
(a SAC segment, alignment epochs, model epochs, Q-learning episodes) ends early and says so in
its result (``stopped``, ``completed``). A computation that has no partial result (an
evaluation, a neighbour index, a similarity score, a stored entry) raises
:class:`StoppedError` instead, so nothing half-done is ever returned, recorded or stored.
"""

from __future__ import annotations

import time
from collections.abc import Callable

StopCheck = Callable[[], bool]
"""``True`` when the caller wants the computation to end as soon as it can."""

POLL_SECONDS = 0.25
"""Longest stretch of work between two questions to ``should_stop`` inside a loop."""


class StoppedError(Exception):
    """``should_stop`` said so in a computation that has no partial result to return."""


class StopPoller:
    """Asks ``should_stop`` at most once per ``seconds`` of a loop, and remembers a yes.

    Args:
        should_stop: The caller's check (``None``: never stop).
        seconds: The interval; ``None`` reads :data:`POLL_SECONDS` now (tests lower it).
    """

    def __init__(self, should_stop: StopCheck | None, seconds: float | None = None) -> None:
        self._ask_caller = should_stop
        self._seconds = POLL_SECONDS if seconds is None else seconds
        # The first question waits one interval: a loop shorter than that is never asked
        # in between, so its boundary checks alone decide, as before.
        self._next = time.monotonic() + self._seconds
        self.stopped = False

    @property
    def active(self) -> bool:
        """Whether there is a ``should_stop`` to ask at all."""
        return self._ask_caller is not None

    def poll(self) -> bool:
        """Whether to stop, asking ``should_stop`` only if an interval has passed."""
        if self.stopped or self._ask_caller is None:
            return self.stopped
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + self._seconds
        return self.ask()

    def ask(self) -> bool:
        """Whether to stop, asking ``should_stop`` now (a loop's natural boundary)."""
        if not self.stopped and self._ask_caller is not None:
            self.stopped = bool(self._ask_caller())
        return self.stopped

    def check(self) -> None:
        """:meth:`poll`, raising :class:`StoppedError` on a yes."""
        if self.poll():
            raise StoppedError("stopped on request")

    def check_now(self) -> None:
        """:meth:`ask`, raising :class:`StoppedError` on a yes."""
        if self.ask():
            raise StoppedError("stopped on request")


def stop_requested(should_stop: StopCheck | None) -> bool:
    """``should_stop()``, or ``False`` without one."""
    return should_stop is not None and bool(should_stop())
