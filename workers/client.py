"""The worker's HTTP client of the service: retries with backoff, idempotency keys.

Everything a task learns or produces goes through here; tasks never touch the database.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
from pydantic import BaseModel

from contract.baselines import BaselineCreate
from contract.jobs import JobKind
from contract.worker import (
    ArtifactCreate,
    ArtifactKind,
    ChildJobCreate,
    EntryCreate,
    Heartbeat,
    JobFail,
    JobStart,
    JobSucceed,
    RunCreate,
    StepUpdate,
)

log = logging.getLogger(__name__)

RETRY_STATUSES = frozenset({502, 503, 504})
METRIC_CHUNK = 10_000


def body_of(model: BaseModel) -> dict[str, Any]:
    """A request body built and checked with its ``contract.worker`` model: the fields set."""
    return model.model_dump(mode="json", exclude_unset=True)


class ServiceError(Exception):
    """The service refused a request (4xx): ``status`` and its problem ``detail``."""

    def __init__(self, status: int, detail: str) -> None:
        super().__init__(f"HTTP {status}: {detail}")
        self.status = status
        self.detail = detail


class JobTakenError(ServiceError):
    """409 on a job: it was cancelled, finished, or taken by another worker. Stop."""


class ServiceClient:
    """Calls to ``/api/v1`` with a worker token."""

    def __init__(self, base_url: str, token: str, retries: int = 6, timeout: float = 60.0) -> None:
        self.http = httpx.Client(
            base_url=base_url.rstrip("/") + "/api/v1",
            headers={"Authorization": f"Bearer {token}"},
            timeout=timeout,
        )
        self.retries = retries

    def close(self) -> None:
        """Close the connection pool."""
        self.http.close()

    def request(self, method: str, path: str, **kwargs: Any) -> Any:
        """One request, retried on connection errors and 502/503/504 with backoff.

        Raises:
            JobTakenError: on 409.
            ServiceError: on any other 4xx, or when the retries run out.
        """
        delay = 0.5
        for attempt in range(self.retries + 1):
            try:
                response = self.http.request(method, path, **kwargs)
            except httpx.TransportError as exc:
                if attempt == self.retries:
                    raise ServiceError(0, f"service unreachable: {exc}") from exc
                log.warning("%s %s: %s; retrying in %.1f s", method, path, exc, delay)
            else:
                if response.status_code not in RETRY_STATUSES:
                    return self._result(response)
                if attempt == self.retries:
                    return self._result(response)
            time.sleep(delay)
            delay = min(delay * 2, 10.0)
        raise AssertionError("unreachable")

    @staticmethod
    def _result(response: httpx.Response) -> Any:
        if response.status_code < 400:
            return response.json() if response.content else None
        try:
            detail = str(response.json().get("detail", response.text))
        except ValueError:
            detail = response.text
        error = JobTakenError if response.status_code == 409 else ServiceError
        raise error(response.status_code, detail)

    # ---- jobs --------------------------------------------------------------------------

    def start(self, job_id: int, worker: str) -> dict[str, Any]:
        """Claim a job; its body and the delivery number."""
        body: dict[str, Any] = self.request(
            "POST", f"/worker/jobs/{job_id}/start", json=body_of(JobStart(worker=worker))
        )
        return body

    def heartbeat(
        self, job_id: int, worker: str, progress: float | None, phase: str | None
    ) -> dict[str, Any]:
        """Liveness and progress; the answer says whether to stop."""
        body: dict[str, Any] = self.request(
            "POST",
            f"/worker/jobs/{job_id}/heartbeat",
            json=body_of(Heartbeat(worker=worker, progress=progress, phase=phase)),
        )
        return body

    def succeed(self, job_id: int, worker: str, result: dict[str, Any]) -> None:
        """Finish a job."""
        body = body_of(JobSucceed(worker=worker, result=result))
        self.request("POST", f"/worker/jobs/{job_id}/succeed", json=body)

    def fail(self, job_id: int, worker: str, error: str, phase: str | None) -> None:
        """Fail a job with the exception's message and its phase."""
        self.request(
            "POST",
            f"/worker/jobs/{job_id}/fail",
            json=body_of(JobFail(worker=worker, error=error[:20_000], phase=phase)),
        )

    def job(self, job_id: int) -> dict[str, Any]:
        """A job's state."""
        body: dict[str, Any] = self.request("GET", f"/jobs/{job_id}")
        return body

    def create_child(
        self, kind: JobKind, parent_id: int, spec: dict[str, Any], task_id: int | None, key: str
    ) -> dict[str, Any]:
        """Fan out a child job (keyed: a redelivered parent finds the same child)."""
        body: dict[str, Any] = self.request(
            "POST",
            "/worker/jobs",
            json=body_of(
                ChildJobCreate(kind=kind, parent_id=parent_id, spec=spec, task_id=task_id)
            ),
            headers={"Idempotency-Key": key},
        )
        return body

    # ---- results -----------------------------------------------------------------------

    def run(
        self, job_id: int, name: str, seed: int, config: dict[str, Any], info: dict[str, Any]
    ) -> int:
        """Get or create the run ``(job, name, seed)``; its id."""
        body = self.request(
            "POST",
            "/worker/runs",
            json=body_of(RunCreate(job_id=job_id, name=name, seed=seed, config=config, info=info)),
        )
        run_id: int = body["id"]
        return run_id

    def metrics(self, run_id: int, key: str, steps: list[int], values: list[float]) -> None:
        """Post a series in chunks (each step stored once, however often it is posted)."""
        for start in range(0, len(steps), METRIC_CHUNK):
            self.request(
                "POST",
                f"/worker/runs/{run_id}/metrics",
                json={
                    "series": [
                        {
                            "key": key,
                            "steps": steps[start : start + METRIC_CHUNK],
                            "values": values[start : start + METRIC_CHUNK],
                        }
                    ]
                },  # validated by the service (a model here would walk 10k points twice)
            )

    def point(self, run_id: int, step: int, values: dict[str, float]) -> None:
        """One step's value of several keys, in one request."""
        series = [{"key": k, "steps": [step], "values": [v]} for k, v in values.items()]
        self.request("POST", f"/worker/runs/{run_id}/metrics", json={"series": series})

    def upload(
        self,
        path: Path,
        kind: ArtifactKind,
        key: str,
        job_id: int,
        media_type: str = "application/octet-stream",
        metadata: dict[str, Any] | None = None,
    ) -> int:
        """Register an artifact (keyed, so a redelivery reuses it) and upload its bytes."""
        body = self.request(
            "POST",
            "/worker/artifacts",
            json=body_of(
                ArtifactCreate(
                    kind=kind,
                    filename=path.name,
                    media_type=media_type,
                    metadata=metadata or {},
                    job_id=job_id,
                )
            ),
            headers={"Idempotency-Key": key},
        )
        artifact_id: int = body["id"]
        if not body["stored"]:
            with path.open("rb") as handle:
                self.request(
                    "PUT", f"/worker/artifacts/{artifact_id}/content", content=handle.read()
                )
        return artifact_id

    def download(self, artifact_id: int, destination: Path) -> Path:
        """Save an artifact's bytes to ``destination`` (written whole, then renamed)."""
        destination.parent.mkdir(parents=True, exist_ok=True)
        partial = destination.with_suffix(destination.suffix + ".part")
        with self.http.stream("GET", f"/artifacts/{artifact_id}/content") as response:
            if response.status_code >= 400:
                response.read()
                self._result(response)
            with partial.open("wb") as handle:
                for chunk in response.iter_bytes():
                    handle.write(chunk)
        partial.replace(destination)
        return destination

    def add_entry(self, knowledge_base_id: int, body: dict[str, Any], key: str) -> dict[str, Any]:
        """Consolidate an entry (keyed: a redelivered job adds it once)."""
        entry: dict[str, Any] = self.request(
            "POST",
            f"/worker/knowledge-bases/{knowledge_base_id}/entries",
            json=body_of(EntryCreate.model_validate(body)),
            headers={"Idempotency-Key": key},
        )
        return entry

    def entries(self, knowledge_base_id: int) -> list[dict[str, Any]]:
        """Every entry of a knowledge base, oldest first."""
        return list(self._pages(f"/knowledge-bases/{knowledge_base_id}/entries"))

    def sequence(self, sequence_id: int) -> dict[str, Any]:
        """A sequence with its steps."""
        body: dict[str, Any] = self.request("GET", f"/sequences/{sequence_id}")
        return body

    def update_step(self, sequence_id: int, position: int, update: StepUpdate) -> None:
        """What this worker knows about a step (the fields it sets; the rest stay)."""
        path = f"/worker/sequences/{sequence_id}/steps/{position}"
        self.request("PATCH", path, json=body_of(update))

    # ---- scratch baselines ---------------------------------------------------------------

    def baseline(self, key: str) -> dict[str, Any] | None:
        """The scratch baseline stored under ``key`` (``None``: there is none)."""
        try:
            body: dict[str, Any] = self.request("GET", f"/baselines/{key}")
        except ServiceError as exc:
            if exc.status == 404:
                return None
            raise
        return body

    def keep_baseline(self, key: str, body: BaselineCreate) -> dict[str, Any]:
        """Store a trained baseline (the first one under a key stays)."""
        stored: dict[str, Any] = self.request("PUT", f"/worker/baselines/{key}", json=body_of(body))
        return stored

    def _pages(self, path: str) -> Iterator[dict[str, Any]]:
        cursor = None
        while True:
            params: dict[str, Any] = {"limit": 500}
            if cursor:
                params["cursor"] = cursor
            page = self.request("GET", path, params=params)
            yield from page["items"]
            cursor = page["next_cursor"]
            if cursor is None:
                return
