"""Knowledge-base entries between the service and a worker's local cache.

An entry is consolidated locally with the core's ``KnowledgeBase.add`` (data, neighbour
index, source models), then uploaded as three artifacts: the dataset (``.npz`` with
``obs, actions, rewards, next_obs, terminated, truncated``), the policy (``policy.pt``
state_dict, with ``policy.json``'s config in the artifact's metadata), and the whole entry
folder as a ``.tar.gz`` bundle, which other workers download once and cache by entry id.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from typing import Any

from contract.specs import TaskRecord
from workers.core.knowledge import KnowledgeBase, KnowledgeEntry
from workers.core.lifelong import Knowledge
from workers.core.lifelong.folder import FolderEntries
from workers.jobs.archives import pack_folder, unpack_folder
from workers.jobs.runner import JobRun

BUNDLE = "entry.tar.gz"


STORAGE_FIELDS = ("n_stored", "subsample", "memory_bytes", "disk_bytes")
"""What an entry's ``metadata.storage`` says of its size (``workers.core.knowledge.base``)."""


def consolidate(
    run: JobRun, knowledge_base_id: int, knowledge: Knowledge, task: TaskRecord, key: str
) -> dict[str, Any]:
    """Store a step's (or a training's) knowledge as an entry, keyed by ``key``: once only.

    It is consolidated locally (``KnowledgeBase.add``: index, models), then uploaded: the
    policy (``policy.pt`` with ``policy.json`` as its metadata) and dataset (``.npz``), or
    the Q table (``.npy``), and the entry bundle. ``knowledge.metadata`` joins the entry's
    record (a sequence step adds the source it transferred from and that alignment's
    references, margin and diagnostics).
    """
    run.report(phase="consolidating")
    scratch = run.settings.resolved_cache_dir() / "consolidating" / key
    shutil.rmtree(scratch, ignore_errors=True)
    folder = KnowledgeBase(scratch)
    local_metadata = {**knowledge.metadata, "service_task_id": task.id}
    local_id = FolderEntries(folder).store(
        replace(knowledge, metadata=local_metadata),
        run.should_stop,  # indexing takes long
    )
    local = folder.entry(local_id)
    run.check()
    record = {"seed": knowledge.seed, **knowledge.metadata}
    if knowledge.kind == "discrete":
        fields = {"task_id": task.id, "kind": "discrete", **_upload_q_table(run, local, key)}
        record |= {"n_states": local.meta["n_states"], "n_actions": local.meta["n_actions"]}
    else:
        fields = {"task_id": task.id, "kind": "continuous", **_upload_policy(run, local, key)}
    entry = publish_entry(run, knowledge_base_id, local, key, fields, record)
    shutil.rmtree(scratch, ignore_errors=True)
    return entry


def _upload_policy(run: JobRun, local: KnowledgeEntry, key: str) -> dict[str, int]:
    dataset_id = run.client.upload(
        local.directory / "dataset.npz", "dataset", f"{key}:dataset", run.id
    )
    policy_config = json.loads((local.directory / "policy.json").read_text())
    policy_id = run.client.upload(
        local.directory / "policy.pt", "policy", f"{key}:policy", run.id, metadata=policy_config
    )
    return {"policy_artifact_id": policy_id, "dataset_artifact_id": dataset_id}


def _upload_q_table(run: JobRun, local: KnowledgeEntry, key: str) -> dict[str, int]:
    shape = [int(local.meta["n_states"]), int(local.meta["n_actions"])]
    table_id = run.client.upload(
        local.directory / "q_table.npy", "policy", f"{key}:q-table", run.id,
        metadata={"format": "npy", "content": "Q table", "shape": shape},
    )  # fmt: skip
    return {"policy_artifact_id": table_id}


def publish_entry(
    run: JobRun,
    knowledge_base_id: int,
    local: KnowledgeEntry,
    key: str,
    fields: dict[str, Any],
    metadata: dict[str, Any],
) -> dict[str, Any]:
    """Upload a consolidated entry's folder as the bundle workers cache, and register it.

    ``fields`` are the entry's own (task, kind, artifact ids); the bundle, the key and the
    job are added here. Keyed by ``key``, so a redelivery registers it once only.
    """
    bundle = pack_folder(local.directory, local.directory.parent / f".{local.id}.{BUNDLE}")
    bundle_id = run.client.upload(
        bundle, "entry", f"{key}:bundle", run.id, "application/gzip", {"format": "tar.gz"}
    )
    bundle.unlink()
    body = {
        **fields,
        "n_transitions": int(local.meta["n_transitions"]),
        "final_return": local.meta["final_return"],
        "job_id": run.id,
        "metadata": {
            **metadata,
            "bundle_artifact_id": bundle_id,
            "key": key,
            "storage": {name: local.meta.get(name) for name in STORAGE_FIELDS},
        },
    }
    return run.client.add_entry(knowledge_base_id, body, key)


def find_entry(run: JobRun, knowledge_base_id: int, key: str) -> dict[str, Any] | None:
    """The entry consolidated under ``key`` before (a redelivered job), if any."""
    return next(
        (e for e in run.client.entries(knowledge_base_id) if e["metadata"].get("key") == key),
        None,
    )


def load_entry(run: JobRun, record: dict[str, Any]) -> KnowledgeEntry:
    """A service entry as a local one: its bundle downloaded into the cache once."""
    cache = run.settings.resolved_cache_dir() / "entries"
    folder = cache / str(record["id"])
    if not (folder / "entry.json").exists():
        bundle_id = record["metadata"].get("bundle_artifact_id")
        if bundle_id is None:
            raise RuntimeError(f"entry {record['id']} has no bundle artifact to load")
        archive = run.client.download(bundle_id, cache / f".{record['id']}.tar.gz")
        unpack_folder(archive, folder)
        archive.unlink()
    return KnowledgeEntry(folder)


def local_entries(
    run: JobRun,
    knowledge_base_id: int,
    only: set[int] | None = None,
    kind: str | None = "continuous",
) -> dict[int, KnowledgeEntry]:
    """The knowledge base's entries by service id, downloaded into the cache once.

    ``only``: just these ids. ``kind``: only entries of this kind (a target is only compared
    with entries of its own kind); ``None``: all of them.
    """
    return {
        record["id"]: load_entry(run, record)
        for record in run.client.entries(knowledge_base_id)
        if (only is None or record["id"] in only) and (kind is None or record["kind"] == kind)
    }


def service_ids(entries: dict[int, KnowledgeEntry]) -> dict[str, int]:
    """Local entry id (the core's) → service entry id."""
    return {entry.id: service_id for service_id, entry in entries.items()}
