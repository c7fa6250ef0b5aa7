"""The child of :class:`~workers.core.transfer.parallel.ScoringInProcesses` (``python -m``).

Requests (``workers.core.child_process``):

* ``setup``: ``(targets, target_models, reba config, |A_y|, seeds)``, once;
* ``pair``: ``(entry, seed index)``: :func:`~workers.core.transfer.pairwise.align_and_score`
  of that seed's target with the entry, replied as ``("done", (entry id, seed index,
  PairResult))``. The entry's data and models are loaded once for consecutive pairs of it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from workers.core.child_process import Replies, serve


class PairScorer:
    """What the child keeps between requests."""

    def __init__(self) -> None:
        self.setup: tuple[Any, ...] | None = None
        self.loaded: tuple[Any, Any, Any] | None = None  # (directory, prepared, models)

    def __call__(
        self, kind: str, payload: Any, replies: Replies, should_stop: Callable[[], bool]
    ) -> None:
        """Handle one request."""
        from workers.core.stopping import StoppedError
        from workers.core.transfer.pairwise import align_and_score

        if kind == "setup":
            self.setup = payload
            return
        assert self.setup is not None, "a pair before the setup"
        targets, target_models, reba, n_actions, seeds = self.setup
        entry, index = payload
        if self.loaded is None or self.loaded[0] != entry.directory:
            source = entry.prepared(neighbours=reba.needs_neighbours)
            self.loaded = (entry.directory, source, entry.source_models())
        _, source, source_models = self.loaded
        try:
            result = align_and_score(
                entry.id, source, source_models, targets[index], target_models[index], reba,
                n_actions, seeds[index], should_stop,
            )  # fmt: skip
        except StoppedError:
            replies.send("stopped", None)
            return
        replies.send("done", (entry.id, index, result))


if __name__ == "__main__":
    serve(PairScorer())
