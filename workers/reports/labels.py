"""What figures and results call knowledge-base entries and tasks: names, short and unique.

An entry is named by its task (``metadata.name``, which a sequence step records, else its
task's name). Entries that share a name get their id appended (``ip-dense #3``,
``ip-dense #5``), so the labels stay unique: a transfer matrix keys its cells by them.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from typing import Any, Final

MAX_LABEL: Final = 28
"""The most characters of a tick label (``1: InvertedDoublePendulum-v5`` fits)."""
ELLIPSIS: Final = "…"


def shorten(label: str, limit: int = MAX_LABEL) -> str:
    """``label`` cut in the middle to at most ``limit`` characters (``…`` marks the cut).

    The middle goes, so a label keeps its start (the position and most of the name: two
    thirds) and its end (``-v5``, an entry's ``#id``), which tell two long names apart.

    Args:
        label: The text.
        limit: The most characters to keep (at least 3).

    Returns:
        ``label`` itself if it is short enough, else its head, ``…`` and its tail.
    """
    if len(label) <= limit:
        return label
    keep = max(limit - 1, 2)
    head = max((2 * keep) // 3, 1)
    return label[:head] + ELLIPSIS + label[len(label) - (keep - head) :]


def shorten_all(labels: Sequence[str], limit: int = MAX_LABEL) -> list[str]:
    """Every label shortened, except those that shortening would make identical."""
    short = [shorten(label, limit) for label in labels]
    counts = Counter(short)
    return [s if counts[s] == 1 else full for s, full in zip(short, labels, strict=True)]


def unique_labels(names: Sequence[tuple[int, str]], reserved: Iterable[str] = ()) -> dict[int, str]:
    """``id → label`` for ``(id, name)`` pairs: the name, with `` #id`` where names repeat.

    A label that still collides (a task literally named ``ip #5``), or that is ``reserved``,
    gets suffixed again until every label is unique and none is reserved.

    Args:
        names: Each entry's id and name, ids distinct.
        reserved: Labels taken already (a transfer matrix's ``scratch``).

    Returns:
        One label per id, all distinct.
    """
    taken = Counter(reserved)
    counts = Counter(name for _, name in names) + taken
    labels = {i: name if counts[name] == 1 else f"{name} #{i}" for i, name in names}
    while len(set(labels.values())) < len(labels) or taken.keys() & set(labels.values()):
        seen = Counter(labels.values()) + taken
        labels = {i: label if seen[label] == 1 else f"{label} #{i}" for i, label in labels.items()}
    return labels


def entry_name(record: dict[str, Any], task_name: Callable[[int], str | None]) -> str:
    """An entry record's task name: its ``metadata.name``, else its task's, else ``entry N``.

    Args:
        record: The service's entry record (``id``, ``task_id``, ``metadata``).
        task_name: A task's name by id (``None`` if unknown); asked only when the entry's
            metadata names none (an entry a ``train`` job stored).
    """
    name = (record.get("metadata") or {}).get("name")
    if not name and record.get("task_id") is not None:
        name = task_name(int(record["task_id"]))
    return str(name) if name else f"entry {record['id']}"


def entry_labels(
    records: Iterable[dict[str, Any]],
    task_name: Callable[[int], str | None],
    reserved: Iterable[str] = (),
) -> dict[int, str]:
    """``entry id → label`` for entry records: task names, made unique (``unique_labels``)."""
    return unique_labels([(int(r["id"]), entry_name(r, task_name)) for r in records], reserved)
