"""A stand-in for ``ServiceClient`` that records what a job handler sends, in order.

Handlers talk to the service through a handful of calls; this records each call and answers
as the service would (ids counted up), so a handler's inputs and requests are tested without
a server. It is a fake of the HTTP client, not of the database: the service's own tests cover
what the service does with the requests.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from contract.baselines import BaselineCreate
from workers.jobs.runner import JobRun
from workers.settings import WorkerSettings


class FakeClient:
    """Every request a handler made: ``calls`` as ``(name, arguments)``."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, dict[str, Any]]] = []
        self.baselines: dict[str, dict[str, Any]] = {}
        """What ``keep_baseline`` stored, by key, as the service returns it."""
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
