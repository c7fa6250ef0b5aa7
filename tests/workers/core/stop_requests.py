"""Stop requests for the cancellation tests: after k questions, or at a time."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


def yes_on_call(k: int) -> tuple[Callable[[], bool], list[int]]:
    """A ``should_stop`` that answers yes from its k-th call on, and the call count."""
    calls = [0]

    def should_stop() -> bool:
        calls[0] += 1
        return calls[0] >= k

    return should_stop, calls


def stop_after(seconds: float) -> tuple[threading.Event, list[float]]:
    """An event set ``seconds`` from now; the list gets the monotonic time it was set."""
    event, when = threading.Event(), []

    def fire() -> None:
        when.append(time.monotonic())
        event.set()

    timer = threading.Timer(seconds, fire)
    timer.daemon = True
    timer.start()
    return event, when
