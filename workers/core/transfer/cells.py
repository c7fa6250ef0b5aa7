"""One cell of a similarity matrix: a (target, entry) pair's results over the target's seeds.

Each seed aligns and scores on its own (its own sampling data); a cell reports the mean score
beside the mean reference scores of the same seeds, the margin over the collapse reference,
the spread over seeds, each space's mean diagnostics, whether any seed's alignment collapsed
(among the seeds whose score is the learned map's), and how many seeds' scores are the
identity maps' (:mod:`workers.core.transfer.candidates`). This is what the service stores per cell
and shows with every score.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

import numpy as np

from workers.core.transfer.pairwise import PairResult

DIAGNOSTIC_FIELDS = ("reconstruction_ratio", "mapped_spread", "code_cosine")

Result = TypeVar("Result")


def mean_over_seeds(
    rows: Sequence[Mapping[str, Result]], score_of: Callable[[Result], float]
) -> dict[str, float]:
    """Entry id → the mean of ``score_of`` over the seeds' rows that scored it."""
    scores: dict[str, list[float]] = {}
    for row in rows:
        for entry_id, result in row.items():
            scores.setdefault(entry_id, []).append(score_of(result))
    return {entry_id: float(np.mean(values)) for entry_id, values in scores.items()}


def most_chosen(chosen: Sequence[str | None]) -> str | None:
    """The source most seeds chose (ties: the one the lowest seed chose); ``None``: none."""
    found = Counter(c for c in chosen if c is not None).most_common(1)
    return found[0][0] if found else None


def cell_details(pairs: Sequence[PairResult]) -> dict[str, Any]:
    """The JSON details of one cell from its seeds' results (at least one)."""
    if not pairs:
        raise ValueError("a cell needs the result of at least one seed")
    scores = np.array([p.similarity.score for p in pairs])
    names = set.intersection(*(set(p.similarity.reference_scores) for p in pairs))
    references = {
        name: float(np.mean([p.similarity.reference_scores[name] for p in pairs]))
        for name in sorted(names)
    }
    diagnostics: dict[str, Any] = {}
    measured = [p.alignment.diagnostics for p in pairs if p.alignment.diagnostics]
    learned = [
        p.alignment.diagnostics
        for p in pairs
        if p.alignment.diagnostics and p.similarity.mapping == "reba"
    ]
    for space in ("states", "actions"):
        if measured:
            diagnostics[space] = {
                key: float(np.mean([d[space][key] for d in measured])) for key in DIAGNOSTIC_FIELDS
            }
            diagnostics[space]["collapsed"] = any(d[space]["collapsed"] for d in measured)
    return {
        "seeds": len(pairs),
        "score_std": float(scores.std()),
        "reference_scores": references,
        "margin": float(scores.mean()) - references["collapse"]
        if "collapse" in references
        else None,
        "diagnostics": diagnostics or None,
        "collapsed": any(d.get("collapsed", False) for d in learned),
        "identity_seeds": sum(p.similarity.mapping in IDENTITY_MAPPINGS for p in pairs),
        "dynamics_seeds": sum(p.similarity.mapping == "dynamics" for p in pairs),
        "hand_written_seeds": sum(p.similarity.mapping == "hand_written" for p in pairs),
    }


IDENTITY_MAPPINGS = ("identity", "identity_env")
"""The mappings that are an identity (the normalised one of ``bd8a71a``, or in env units)."""


def row_details(
    rows: Sequence[dict[str, PairResult]], to_key: dict[str, Any] | None = None
) -> dict[str, dict[str, Any]]:
    """:func:`cell_details` of every entry of per-seed rows, keyed by ``to_key[entry]``."""
    by_entry: dict[str, list[PairResult]] = {}
    for row in rows:
        for entry_id, pair in row.items():
            by_entry.setdefault(entry_id, []).append(pair)
    return {
        str(to_key[entry_id] if to_key else entry_id): cell_details(pairs)
        for entry_id, pairs in by_entry.items()
    }
