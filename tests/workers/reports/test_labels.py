"""Entry and task labels: task names (never ``entry N`` where a name is known), unique, short."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from contract.specs import TransferMatrixSpec
from workers.client import ServiceError
from workers.jobs.service_ports import TaskNames
from workers.jobs.transfer_matrix import source_labels
from workers.reports.labels import MAX_LABEL, entry_labels, shorten, unique_labels

TASKS = {
    1: {"id": 1, "name": "InvertedPendulum-v5", "env_id": "InvertedPendulum-v5"},
    2: {"id": 2, "name": "ip-dense", "env_id": "InvertedPendulum-v5"},
    3: {"id": 3, "name": "Hopper-v5", "env_id": "Hopper-v5"},
}


class TaskClient:
    """Answers ``GET /tasks/{id}`` from ``TASKS`` (404 otherwise), counting the requests."""

    def __init__(self) -> None:
        self.asked: list[str] = []

    def request(self, method: str, path: str, **kwargs: Any) -> dict[str, Any]:
        assert method == "GET"
        self.asked.append(path)
        task_id = int(path.rsplit("/", 1)[1])
        if task_id not in TASKS:
            raise ServiceError(404, f"no task {task_id}")
        return TASKS[task_id]


def _entry(entry_id: int, task_id: int, name: str | None = None) -> dict[str, Any]:
    metadata = {"seed": 0, "key": f"k{entry_id}"} | ({"name": name} if name else {})
    return {"id": entry_id, "task_id": task_id, "kind": "continuous", "metadata": metadata}


def _run(client: TaskClient) -> Any:
    return SimpleNamespace(client=client)


def test_shorten_cuts_the_middle_and_keeps_both_ends() -> None:
    assert shorten("1: InvertedDoublePendulum-v5") == "1: InvertedDoublePendulum-v5"
    cut = shorten("3: InvertedDoublePendulum-v5-with-long-kwargs #12")
    assert len(cut) == MAX_LABEL and cut.startswith("3: Inverted") and cut.endswith("#12")
    assert "…" in cut


def test_entries_that_share_a_name_get_their_ids() -> None:
    labels = unique_labels([(3, "ip-dense"), (4, "Hopper-v5"), (5, "ip-dense")])
    assert labels == {3: "ip-dense #3", 4: "Hopper-v5", 5: "ip-dense #5"}
    assert unique_labels([(1, "ip"), (2, "ip #1"), (3, "ip")]).keys() == {1, 2, 3}
    assert len(set(unique_labels([(1, "ip"), (2, "ip #1"), (3, "ip")]).values())) == 3
    assert unique_labels([(7, "scratch")], reserved=["scratch"]) == {7: "scratch #7"}


def test_an_entry_is_named_by_its_metadata_else_its_task() -> None:
    client = TaskClient()
    names = TaskNames(_run(client))
    records = [_entry(3, 2, "ip-dense-again"), _entry(4, 3), _entry(5, 3), _entry(6, 99)]
    assert entry_labels(records, names) == {
        3: "ip-dense-again", 4: "Hopper-v5 #4", 5: "Hopper-v5 #5", 6: "entry 6"
    }  # fmt: skip
    assert client.asked == ["/tasks/3", "/tasks/99"]  # once per task, not per entry
    entry_labels(records, names)
    assert len(client.asked) == 2  # remembered for the job


def test_a_transfer_matrix_labels_its_sources_by_task_name() -> None:
    client = TaskClient()
    spec = TransferMatrixSpec(
        targets=[{"id": 2, "name": "ip-dense", "env_id": "InvertedPendulum-v5"}],
        knowledge_base_id=1, seeds=[0],
    )  # fmt: skip
    entries = [_entry(3, 2), _entry(4, 1), _entry(5, 2), _entry(6, 3, "hopper-from-seq")]
    labels = source_labels(_run(client), spec, entries)
    assert labels == {"3": "ip-dense #3", "4": "InvertedPendulum-v5", "5": "ip-dense #5",
                      "6": "hopper-from-seq"}  # fmt: skip
    assert client.asked == ["/tasks/1"]  # the target's task is known already
    entry_ids = {label: int(k) for k, label in labels.items()}  # the result's mapping
    assert entry_ids == {"ip-dense #3": 3, "InvertedPendulum-v5": 4, "ip-dense #5": 5,
                         "hopper-from-seq": 6}  # fmt: skip
