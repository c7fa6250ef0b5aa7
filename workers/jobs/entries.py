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
import tarfile
from pathlib import Path
from typing import Any

from workers.core.envs import TaskSpec
from workers.core.envs.factory import EnvInfo
from workers.core.knowledge import KnowledgeBase, KnowledgeEntry
from workers.core.sac import SACTrainer
from workers.jobs.runner import JobRun

BUNDLE = "entry.tar.gz"


def consolidate(
    run: JobRun,
    knowledge_base_id: int,
    trainer: SACTrainer,
    task: dict[str, Any],
    env_info: EnvInfo,
    model_config: Any,
    key: str,
    metadata: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Store seed 0's policy and replay data as an entry (keyed by ``key``: once only).

    ``metadata`` joins the entry's record (a sequence step adds the source it transferred
    from and that alignment's references, margin and diagnostics).
    """
    run.report(phase="consolidating")
    spec = TaskSpec.from_dict(task)
    final = trainer.curve.mean_returns()[-1] if trainer.curve.steps else None
    scratch = run.settings.resolved_cache_dir() / "consolidating" / key
    shutil.rmtree(scratch, ignore_errors=True)
    local = KnowledgeBase(scratch).add(
        trainer.dataset(0),
        trainer.policy(0),
        spec,
        env_info,
        None if final is None else float(final[0]),
        model_config,
        seed=trainer.seeds[0],
        extra={"service_task_id": task["id"]},
        should_stop=run.should_stop,  # indexing and fitting a big dataset take long
    )
    run.check()
    dataset_id = run.client.upload(
        local.directory / "dataset.npz", "dataset", f"{key}:dataset", run.id
    )
    policy_config = json.loads((local.directory / "policy.json").read_text())
    policy_id = run.client.upload(
        local.directory / "policy.pt", "policy", f"{key}:policy", run.id, metadata=policy_config
    )
    fields = {
        "task_id": task["id"],
        "kind": "continuous",
        "policy_artifact_id": policy_id,
        "dataset_artifact_id": dataset_id,
    }
    record = {"seed": trainer.seeds[0], **(metadata or {})}
    entry = publish_entry(run, knowledge_base_id, local, key, fields, record)
    shutil.rmtree(scratch, ignore_errors=True)
    return entry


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
    bundle = local.directory.parent / f".{local.id}.{BUNDLE}"
    with tarfile.open(bundle, "w:gz") as archive:
        archive.add(local.directory, arcname="entry")
    bundle_id = run.client.upload(
        bundle, "entry", f"{key}:bundle", run.id, "application/gzip", {"format": "tar.gz"}
    )
    bundle.unlink()
    body = {
        **fields,
        "n_transitions": int(local.meta["n_transitions"]),
        "final_return": local.meta["final_return"],
        "job_id": run.id,
        "metadata": {**metadata, "bundle_artifact_id": bundle_id, "key": key},
    }
    return run.client.add_entry(knowledge_base_id, body, key)


def find_entry(run: JobRun, knowledge_base_id: int, key: str) -> dict[str, Any] | None:
    """The entry consolidated under ``key`` before (a redelivered job), if any."""
    for entry in run.client.entries(knowledge_base_id):
        if entry["metadata"].get("key") == key:
            return entry
    return None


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
    found: dict[int, KnowledgeEntry] = {}
    cache = run.settings.resolved_cache_dir() / "entries"
    for entry in run.client.entries(knowledge_base_id):
        if only is not None and entry["id"] not in only:
            continue
        if kind is not None and entry["kind"] != kind:
            continue
        folder = cache / str(entry["id"])
        if not (folder / "entry.json").exists():
            bundle_id = entry["metadata"].get("bundle_artifact_id")
            if bundle_id is None:
                raise RuntimeError(f"entry {entry['id']} has no bundle artifact to load")
            archive = run.client.download(bundle_id, cache / f".{entry['id']}.tar.gz")
            partial = cache / f".{entry['id']}.partial"
            shutil.rmtree(partial, ignore_errors=True)
            with tarfile.open(archive) as bundle:
                bundle.extractall(partial, filter="data")
            (partial / "entry").replace(folder)
            shutil.rmtree(partial, ignore_errors=True)
            archive.unlink()
        found[entry["id"]] = KnowledgeEntry(folder)
    return found


def service_ids(entries: dict[int, KnowledgeEntry]) -> dict[str, int]:
    """Local entry id (the core's) → service entry id."""
    return {entry.id: service_id for service_id, entry in entries.items()}


def scratch_dir(run: JobRun, name: str) -> Path:
    """A per-job scratch folder in the cache."""
    path = run.settings.resolved_cache_dir() / "jobs" / str(run.id) / name
    path.mkdir(parents=True, exist_ok=True)
    return path
