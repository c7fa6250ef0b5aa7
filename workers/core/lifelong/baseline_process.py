"""The child of a concurrent baseline (``python -m`` runs it; nothing imports it).

:class:`workers.core.lifelong.background.BaselineInBackground` sends one ``train`` request,
``(task spec, budget, seeds)``. The child trains SAC from scratch exactly as
:func:`workers.core.transfer.run_transfer` does for ``method="sac"``, replying with every
training event, then ``("done", (steps, curves))`` or ``("stopped", None)``
(``workers.core.child_process``).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from workers.core.child_process import Replies, serve

NICENESS = 5
"""The baseline is off the step's critical path (the transfer run also aligns, transfers and
runs FBO), so it yields a busy core to the transfer run and its aligning children."""


def train_scratch(
    kind: str, payload: Any, replies: Replies, should_stop: Callable[[], bool]
) -> None:
    """One ``train`` request: SAC from scratch, its events and then its curves."""
    from workers.core.lifelong.baseline import train_from_scratch

    os.nice(NICENESS)
    spec, budget, seeds = payload
    trained = train_from_scratch(
        spec, budget, seeds, lambda event: replies.send("event", event), should_stop
    )
    if trained is None:
        replies.send("stopped", None)
    else:
        replies.send("done", trained)


if __name__ == "__main__":
    serve(train_scratch)
