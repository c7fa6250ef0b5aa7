"""The child of a concurrent baseline (``python -m`` runs it; nothing imports it).

:class:`workers.core.lifelong.background.BaselineLane` sends one ``train`` request per
baseline, ``(task spec, budget, seeds, share)``, all at once. For each, in order, the child
trains SAC from scratch exactly as :func:`workers.core.transfer.run_transfer` does for
``method="sac"``, replying with every training event, then ``("done", (steps, curves))`` or
``("stopped", None)`` (``workers.core.child_process``). With a ``share`` folder
(``workers.core.lifelong.shared_sampling``): where it holds the baseline's sampling phase
already (published by its step's sampling ahead), the child replies
``("sampling-shared", None)`` and continues from that phase instead of training it; where it
does not, the child trains the phase, publishes it for the step, and goes on.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from workers.core.child_process import Replies, serve

NICENESS = 19
"""The baseline is off the step's critical path (the transfer run also aligns, transfers and
runs FBO), so it yields every busy core to the transfer run and its aligning children: at
the lowest priority it trains on whatever core they leave free (sampling, the last round of
alignments, the transfer period and the training after it), and barely slows them while
they align. (At niceness 5 its scheduler weight, 335 against an aligning child's 1,024, gave
it about a seventh of two cores beside two aligning children.)"""


def train_scratch(
    kind: str, payload: Any, replies: Replies, should_stop: Callable[[], bool]
) -> None:
    """One ``train`` request: SAC from scratch, its events and then its curves."""
    from workers.core.lifelong.ahead import train_sampling_phase
    from workers.core.lifelong.baseline import train_from_scratch
    from workers.core.lifelong.shared_sampling import SharedSamplings, sampling_key

    os.nice(NICENESS)
    spec, budget, seeds, share = payload
    sampled = None
    if share is not None:
        shared, key = SharedSamplings(Path(share)), sampling_key(spec, budget, seeds)
        sampled = shared.take(key)
        if sampled is not None:
            replies.send("sampling-shared", None)
        else:
            sampled = train_sampling_phase(spec, budget, seeds, budget.sac_config(), should_stop)
            if sampled is None:
                replies.send("stopped", None)
                return
            shared.publish(key, sampled)
    trained = train_from_scratch(
        spec, budget, seeds, lambda event: replies.send("event", event), should_stop, sampled
    )
    if trained is None:
        replies.send("stopped", None)
    else:
        replies.send("done", trained)


if __name__ == "__main__":
    serve(train_scratch)
