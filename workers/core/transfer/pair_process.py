"""The child of :class:`~workers.core.transfer.parallel.ScoringInProcesses` (``python -m``).

Requests (``workers.core.child_process``):

* ``setup``: ``(targets, reba config, seeds)``, once;
* ``space``: ``(entry position, entry, seed index, "states" | "actions")``:
  :func:`~workers.core.transfer.pairwise.align_space` of that seed's target with the entry
  in that space, on the reward pairs of Eq. 5.10, replied as ``("done", (entry position,
  entry id, seed index, space, alignment, history, seconds))``. The entry's data is loaded once for
  consecutive requests of it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from workers.core.child_process import Replies, serve


class SpaceAligner:
    """What the child keeps between requests."""

    def __init__(self) -> None:
        self.setup: tuple[Any, ...] | None = None
        self.loaded: tuple[Any, Any] | None = None  # (directory, prepared)

    def __call__(
        self, kind: str, payload: Any, replies: Replies, should_stop: Callable[[], bool]
    ) -> None:
        """Handle one request."""
        from workers.core.reba.pairing import pair_by_nearest_reward
        from workers.core.stopping import StoppedError
        from workers.core.transfer.pairwise import align_space

        if kind == "setup":
            self.setup = payload
            return
        assert self.setup is not None, "an alignment before the setup"
        targets, reba, seeds = self.setup
        position, entry, index, space = payload
        if self.loaded is None or self.loaded[0] != entry.directory:
            self.loaded = (entry.directory, entry.prepared(neighbours=reba.needs_neighbours))
        source, target = self.loaded[1], targets[index]
        started = time.perf_counter()
        try:
            pairs = pair_by_nearest_reward(source.rewards, target.rewards)
            alignment, history = align_space(
                source, target, pairs, space, reba, seeds[index], should_stop=should_stop
            )
        except StoppedError:
            replies.send("stopped", None)
            return
        seconds = time.perf_counter() - started
        replies.send("done", (position, entry.id, index, space, alignment, history, seconds))


if __name__ == "__main__":
    serve(SpaceAligner())
