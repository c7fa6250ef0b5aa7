"""A stand-in for ``ServiceClient`` that records what a job handler sends, in order.

Handlers talk to the service through a handful of calls; this records each call and answers
as the service would (ids counted up), so a handler's inputs and requests are tested without
a server. It is a fake of the HTTP client, not of the database: the service's own tests cover
what the service does with the requests.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from contract.baselines import BaselineCreate
from contract.worker import EntryCreate
from workers.jobs.runner import JobRun
from workers.settings import WorkerSettings


class FakeClient:
    """Every request a handler made: ``calls`` as ``(name, arguments)``."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, dict[str, Any]]] = []
        self.baselines: dict[str, dict[str, Any]] = {}
        """What ``keep_baseline`` stored, by key, as the service returns it."""
        self.artifacts: dict[int, tuple[bytes, dict[str, Any]]] = {}
        """Uploaded bytes and their registration, by artifact id."""
        self.knowledge: dict[int, list[dict[str, Any]]] = {}
        """Each knowledge base's entries as the service returns them."""
        self.jobs: dict[int, dict[str, Any]] = {}
        """Child jobs created by a handler, as ``GET /worker/jobs/{id}`` returns them."""
        self.other_worker: Callable[[dict[str, Any]], dict[str, Any]] | None = None
        """Runs a queued child as another worker would (its result), when it is polled."""
        self._keys: dict[str, int] = {}
        self._ids = 0

    def _next_id(self) -> int:
        self._ids += 1
        return self._ids

    def run(
        self, job_id: int, name: str, seed: int, config: dict[str, Any], info: dict[str, Any]
    ) -> int:
        self.calls.append(("run", {"job_id": job_id, "name": name, "seed": seed,
                                   "config": config, "info": info}))  # fmt: skip
        return self._next_id()

    def request(self, method: str, path: str, **kwargs: Any) -> Any:
        self.calls.append(("request", {"method": method, "path": path, **kwargs}))
        return {}

    def metrics(self, run_id: int, key: str, steps: list[int], values: list[float]) -> None:
        self.calls.append(("metrics", {"run_id": run_id, "key": key, "steps": steps,
                                       "values": values}))  # fmt: skip

    def point(self, run_id: int, step: int, values: dict[str, float]) -> None:
        self.calls.append(("point", {"run_id": run_id, "step": step, "values": values}))

    def baseline(self, key: str) -> dict[str, Any] | None:
        self.calls.append(("baseline", {"key": key}))
        return self.baselines.get(key)

    def keep_baseline(self, key: str, body: BaselineCreate) -> dict[str, Any]:
        self.calls.append(("keep_baseline", {"key": key, "body": body}))
        self.baselines[key] = {"key": key, **body.model_dump(mode="json")}
        return self.baselines[key]

    def upload(
        self,
        path: Path,
        kind: str,
        key: str,
        job_id: int,
        media_type: str = "application/octet-stream",
        metadata: dict[str, Any] | None = None,
    ) -> int:
        """Keyed, as the service is: a second upload under one key reuses the artifact."""
        self.calls.append(("upload", {"filename": path.name, "kind": kind, "key": key,
                                      "job_id": job_id, "metadata": metadata or {}}))  # fmt: skip
        if key not in self._keys:
            self._keys[key] = self._next_id()
            self.artifacts[self._keys[key]] = (path.read_bytes(), {"kind": kind, "key": key})
        return self._keys[key]

    def download(self, artifact_id: int, destination: Path) -> Path:
        self.calls.append(("download", {"artifact_id": artifact_id}))
        destination.parent.mkdir(parents=True, exist_ok=True)
        destination.write_bytes(self.artifacts[artifact_id][0])
        return destination

    def add_entry(self, knowledge_base_id: int, body: dict[str, Any], key: str) -> dict[str, Any]:
        self.calls.append(("add_entry", {"knowledge_base_id": knowledge_base_id, "key": key}))
        entries = self.knowledge.setdefault(knowledge_base_id, [])
        for entry in entries:
            if entry["metadata"]["key"] == key:
                return entry
        entries.append({"id": self._next_id(), **EntryCreate.model_validate(body).model_dump()})
        return entries[-1]

    def entries(self, knowledge_base_id: int) -> list[dict[str, Any]]:
        self.calls.append(("entries", {"knowledge_base_id": knowledge_base_id}))
        return list(self.knowledge.get(knowledge_base_id, []))

    def create_child(
        self, kind: str, parent_id: int, spec: dict[str, Any], task_id: int | None, key: str
    ) -> dict[str, Any]:
        """Keyed, as the service is: a redelivered parent finds the same child."""
        arguments = {"kind": kind, "parent_id": parent_id, "spec": spec, "task_id": task_id}
        self.calls.append(("create_child", {**arguments, "key": key}))
        for job in self.jobs.values():
            if job["key"] == key:
                return job
        job_id = self._next_id()
        self.jobs[job_id] = {"id": job_id, "kind": kind, "spec": spec, "key": key,
                             "status": "queued", "result": None, "error": None}  # fmt: skip
        return self.jobs[job_id]

    def job(self, job_id: int) -> dict[str, Any]:
        """The child; a queued one is first run by :attr:`other_worker`, if there is one."""
        self.calls.append(("job", {"job_id": job_id}))
        job = self.jobs[job_id]
        if job["status"] == "queued" and self.other_worker is not None:
            job.update(status="succeeded", result=self.other_worker(job))
        return dict(job)

    def named(self, name: str) -> list[dict[str, Any]]:
        """The arguments of every call of ``name``."""
        return [arguments for called, arguments in self.calls if called == name]

    def series(self) -> dict[tuple[int, str], list[tuple[int, float]]]:
        """Every metric point posted, by (run id, key), in the order posted."""
        points: dict[tuple[int, str], list[tuple[int, float]]] = {}
        for name, arguments in self.calls:
            if name == "request" and arguments["path"].endswith("/metrics"):
                batches = [(arguments["path"], s) for s in arguments["json"]["series"]]
            elif name == "metrics":
                batches = [(f"/worker/runs/{arguments['run_id']}/metrics", arguments)]
            else:
                continue
            for path, one in batches:
                run_id = int(path.split("/")[-2])
                points.setdefault((run_id, one["key"]), []).extend(
                    zip(one["steps"], one["values"], strict=True)
                )
        return points


def fake_run(spec: dict[str, Any], tmp_path: Path, job_id: int = 7) -> tuple[JobRun, FakeClient]:
    """A claimed job of ``spec`` whose client is a :class:`FakeClient`."""
    client = FakeClient()
    settings = WorkerSettings(data_dir=tmp_path, worker_token="t")
    job = {"id": job_id, "kind": spec["kind"], "spec": spec}
    return JobRun(job, 1, client, settings, "test:1"), client  # type: ignore[arg-type]
