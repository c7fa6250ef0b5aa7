"""``simknot.Client``: SimKnoT's REST API from Python, with pages, retries and errors handled.

::

    import simknot

    client = simknot.Client()  # $SIMKNOT_URL and $SIMKNOT_API_TOKEN (else ./data/api-token)
    sequence = client.submit_sequence("examples/lifelong-smoke.yaml")
    done = client.wait(sequence["id"])  # a progress bar in a terminal or a notebook
    client.similarity_frame(done["id"])  # pandas: targets × sources

Every create sends an ``Idempotency-Key`` (a fresh one unless given), so the retry after a
lost connection or a 503 cannot create the thing twice. Lists are followed page by page for
the caller. What the service refuses is raised as :class:`~simknot.errors.ApiError`, whose
message is the server's ``detail``. It needs only ``httpx`` (and ``pandas`` for the frames).
"""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import httpx

from simknot import frames
from simknot.errors import ApiError, SequenceFailedError
from simknot.records import SequenceRecord
from simknot.sequence_files import load_sequence_file, sequence_body

if TYPE_CHECKING:
    import pandas as pd

DEFAULT_URL = "http://127.0.0.1:8000"
TERMINAL = ("succeeded", "failed", "cancelled")
RETRIED_STATUSES = (502, 503, 504)
"""Answers that mean "not now" (a restarting service, a proxy): retried with backoff."""
PAGE_SIZE = 500
"""The largest page the service gives (``?limit=``)."""


def _token(token: str | None, data_dir: Path | None) -> str:
    """The user token: the argument, ``$SIMKNOT_API_TOKEN``, else ``<data dir>/api-token``."""
    found = token or os.environ.get("SIMKNOT_API_TOKEN")
    if found:
        return found
    path = (data_dir or Path(os.environ.get("SIMKNOT_DATA_DIR", "data"))) / "api-token"
    try:
        return path.read_text().strip()
    except OSError:
        raise ApiError(
            0, f"no token: pass token=, set SIMKNOT_API_TOKEN, or point data_dir at {path.parent}"
        ) from None


def _problem(response: httpx.Response) -> ApiError:
    """An error response as :class:`ApiError` (a problem document's ``detail``, else its text)."""
    try:
        problem = response.json()
    except ValueError:
        problem = None
    if isinstance(problem, dict):
        detail = problem.get("detail") or problem.get("title") or response.text
        return ApiError(response.status_code, str(detail), problem)
    return ApiError(response.status_code, response.text or response.reason_phrase)


class Client:
    """A user's client of one SimKnoT service.

    Args:
        url: The service (``$SIMKNOT_URL``, else ``$SIMKNOT_API_URL``, else 127.0.0.1:8000).
        token: The user token (``$SIMKNOT_API_TOKEN``, else ``<data_dir>/api-token``).
        data_dir: Where ``simknot serve`` keeps its token (``$SIMKNOT_DATA_DIR``, else ``data``).
        timeout: Seconds per request.
        retries: Further tries after a connection error or a 502/503/504.
        backoff: Seconds before the first retry; doubled after each.
        page_size: Items asked for per page of a list (the service gives at most 500).
    """

    def __init__(
        self,
        url: str | None = None,
        token: str | None = None,
        *,
        data_dir: str | Path | None = None,
        timeout: float = 60.0,
        retries: int = 5,
        backoff: float = 0.5,
        page_size: int = PAGE_SIZE,
    ) -> None:
        found = url or os.environ.get("SIMKNOT_URL") or os.environ.get("SIMKNOT_API_URL")
        self.url = (found or DEFAULT_URL).rstrip("/")
        self.retries, self.backoff, self.page_size = retries, backoff, page_size
        self._http = httpx.Client(
            base_url=f"{self.url}/api/v1",
            headers={
                "Authorization": f"Bearer {_token(token, Path(data_dir) if data_dir else None)}"
            },
            timeout=timeout,
        )

    def close(self) -> None:
        """Close the connections."""
        self._http.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # ---- HTTP ----------------------------------------------------------------------------

    def request(
        self, method: str, path: str, *, idempotency_key: str | None = None, **kwargs: Any
    ) -> httpx.Response:
        """One request, retried on connection errors and 502/503/504; the response.

        A ``POST`` is retried only with an ``idempotency_key`` (every create has one), so a
        retry never does a thing twice.

        Raises:
            ApiError: the service refused (4xx, 5xx) or stayed unreachable.
        """
        headers = dict(kwargs.pop("headers", None) or {})
        if idempotency_key is not None:
            headers["Idempotency-Key"] = idempotency_key
        may_retry = method.upper() != "POST" or idempotency_key is not None
        delay = self.backoff
        for attempt in range(self.retries + 1):
            last = attempt == self.retries or not may_retry
            try:
                response = self._http.request(method, path, headers=headers, **kwargs)
            except httpx.TransportError as exc:
                if last:
                    raise ApiError(0, f"cannot reach the service at {self.url}: {exc}") from exc
            else:
                if response.status_code not in RETRIED_STATUSES or last:
                    if response.status_code >= 400:
                        raise _problem(response)
                    return response
            time.sleep(delay)
            delay *= 2
        raise AssertionError("unreachable")  # the last attempt returns or raises

    def get(self, path: str, **params: Any) -> Any:
        """``GET path`` with ``params`` (``None`` values left out); the JSON body."""
        query = {k: v for k, v in params.items() if v is not None}
        return self.request("GET", path, params=query).json()

    def create(self, path: str, body: dict[str, Any], idempotency_key: str | None = None) -> Any:
        """``POST path`` with an idempotency key (a fresh one unless given); the JSON body."""
        key = idempotency_key or f"simknot-client-{uuid.uuid4()}"
        return self.request("POST", path, json=body, idempotency_key=key).json()

    def pages(self, path: str, **params: Any) -> Iterator[dict[str, Any]]:
        """Every item of a paginated list, page after page (``next_cursor`` followed)."""
        query: dict[str, Any] = {"limit": self.page_size, **params}
        while True:
            page = self.get(path, **query)
            yield from page["items"]
            if not page.get("next_cursor"):
                return
            query["cursor"] = page["next_cursor"]

    # ---- resources -----------------------------------------------------------------------

    def create_task(self, name: str, env_id: str, **fields: Any) -> dict[str, Any]:
        """Register a task (``reward``, ``env_kwargs``, ``threshold``...)."""
        task: dict[str, Any] = self.create("/tasks", {"name": name, "env_id": env_id, **fields})
        return task

    def tasks(self) -> list[dict[str, Any]]:
        """Every task."""
        return list(self.pages("/tasks"))

    def task(self, task_id: int) -> dict[str, Any]:
        """One task."""
        found: dict[str, Any] = self.get(f"/tasks/{task_id}")
        return found

    def create_knowledge_base(self, name: str) -> dict[str, Any]:
        """A new, empty knowledge base."""
        created: dict[str, Any] = self.create("/knowledge-bases", {"name": name})
        return created

    def knowledge_bases(self) -> list[dict[str, Any]]:
        """Every knowledge base."""
        return list(self.pages("/knowledge-bases"))

    def entries(self, knowledge_base_id: int) -> list[dict[str, Any]]:
        """A knowledge base's entries."""
        return list(self.pages(f"/knowledge-bases/{knowledge_base_id}/entries"))

    def submit_sequence(
        self, spec_or_path: dict[str, Any] | str | Path, idempotency_key: str | None = None
    ) -> dict[str, Any]:
        """Submit a sequence: a ``simknot submit`` file (a path) or its content (a dict).

        A dict with ``knowledge_base_id`` is taken as ``POST /sequences``'s body as it is.
        Returns the sequence as ``GET /sequences/{id}`` does.

        Raises:
            SequenceFileError: the file is not a sequence file.
            ApiError: the service refused it (an unknown env id, a bad budget...).
        """
        if isinstance(spec_or_path, dict) and "knowledge_base_id" in spec_or_path:
            body = dict(spec_or_path)  # already ``POST /sequences``'s body
        elif isinstance(spec_or_path, dict):
            body = sequence_body(spec_or_path)
        else:
            body = sequence_body(load_sequence_file(Path(spec_or_path)))
        created = self.create("/sequences", body, idempotency_key)
        return self.sequence(created["id"])

    def sequences(self) -> list[dict[str, Any]]:
        """Every sequence's summary."""
        return list(self.pages("/sequences"))

    def sequence(self, sequence_id: int) -> dict[str, Any]:
        """A sequence with its steps."""
        found: dict[str, Any] = self.get(f"/sequences/{sequence_id}")
        return found

    def cancel_sequence(self, sequence_id: int) -> dict[str, Any]:
        """Ask the sequence to stop; its finished steps stay."""
        self.request("POST", f"/sequences/{sequence_id}/cancel")
        return self.sequence(sequence_id)

    def wait(
        self,
        sequence_id: int,
        progress: bool = True,
        poll: float = 1.0,
        timeout: float | None = None,
    ) -> dict[str, Any]:
        """Poll the sequence until it ends; the sequence, if it succeeded.

        ``progress`` draws a tqdm bar (``tqdm.auto``: a widget in a notebook).

        Raises:
            SequenceFailedError: it ended ``failed`` or ``cancelled``.
            TimeoutError: ``timeout`` seconds passed first.
        """
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=1000, unit="‰", bar_format="{desc:<40} {bar} {percentage:3.0f}%")
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while True:
                sequence = self.sequence(sequence_id)
                if bar is not None:
                    self._draw(bar, sequence)
                if sequence["status"] in TERMINAL:
                    break
                if deadline is not None and time.monotonic() > deadline:
                    raise TimeoutError(f"sequence {sequence_id} still {sequence['status']}")
                time.sleep(poll)
        finally:
            if bar is not None:
                bar.close()
        if sequence["status"] != "succeeded":
            raise SequenceFailedError(sequence)
        return sequence

    def _draw(self, bar: Any, sequence: dict[str, Any]) -> None:
        steps = sequence["steps"]
        done = sum(s["status"] == "succeeded" for s in steps)
        job = self.job(sequence["job_id"]) if sequence.get("job_id") else {"progress": 0.0}
        phase = job.get("phase") or sequence["status"]
        bar.set_description_str(f"step {min(done + 1, len(steps))}/{len(steps)} {phase}")
        bar.n = int(1000 * (job["progress"] if sequence["status"] != "succeeded" else 1.0))
        bar.refresh()

    def submit_job(self, kind: str, idempotency_key: str | None = None, **body: Any) -> Any:
        """Create a job (``train``, ``align``, ``transfer``, ``transfer-matrix``...)."""
        return self.create("/jobs", {"kind": kind, **body}, idempotency_key)

    def jobs(self, **filters: Any) -> list[dict[str, Any]]:
        """Jobs, filtered as ``GET /jobs`` allows (``sequence_id``, ``kind``, ``status``)."""
        return list(self.pages("/jobs", **filters))

    def job(self, job_id: int) -> dict[str, Any]:
        """One job: status, phase, progress, result or error."""
        found: dict[str, Any] = self.get(f"/jobs/{job_id}")
        return found

    def cancel_job(self, job_id: int) -> dict[str, Any]:
        """Ask a job to stop."""
        self.request("POST", f"/jobs/{job_id}/cancel")
        return self.job(job_id)

    def job_events(self, job_id: int) -> list[dict[str, Any]]:
        """A job's events (claims, phases, retries, its end)."""
        return list(self.pages(f"/jobs/{job_id}/events"))

    def runs(self, **filters: Any) -> list[dict[str, Any]]:
        """Runs (one learning curve each), filtered as ``GET /runs`` allows."""
        return list(self.pages("/runs", **filters))

    def run(self, run_id: int) -> dict[str, Any]:
        """One run: its name, seed, config and metadata."""
        found: dict[str, Any] = self.get(f"/runs/{run_id}")
        return found

    def metrics(
        self, run_id: int, key: str = "episode_return", max_points: int | None = None
    ) -> list[dict[str, Any]]:
        """A run's points of ``key`` (``[{"step", "value"}]``), downsampled to ``max_points``."""
        found = self.get(f"/runs/{run_id}/metrics", key=key, max_points=max_points)
        points: list[dict[str, Any]] = found["points"] if isinstance(found, dict) else found
        return points

    def similarity_matrix(self, matrix_id: int) -> dict[str, Any]:
        """A similarity matrix: ``rows`` (targets), ``columns`` (entries), ``values``."""
        found: dict[str, Any] = self.get(f"/similarity-matrices/{matrix_id}")
        return found

    def artifacts(self, **filters: Any) -> list[dict[str, Any]]:
        """Artifacts (datasets, policies, figures...), filtered as ``GET /artifacts`` allows."""
        return list(self.pages("/artifacts", **filters))

    def download(self, artifact_id: int, path: str | Path) -> Path:
        """Stream an artifact's bytes into ``path`` (its folder made); the path."""
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_name(target.name + ".part")
        with self._http.stream("GET", f"/artifacts/{artifact_id}/content") as response:
            if response.status_code >= 400:
                response.read()
                raise _problem(response)
            with partial.open("wb") as out:
                for chunk in response.iter_bytes():
                    out.write(chunk)
        partial.replace(target)
        return target

    # ---- DataFrames (pandas) ---------------------------------------------------------------

    def similarity_frame(self, sequence_id: int) -> pd.DataFrame:
        """The sequence's similarity matrix: targets × sources, labelled by task name."""
        sequence = self.sequence(sequence_id)
        return frames.similarity_frame(self.similarity_matrix(sequence["similarity_matrix_id"]))

    def steps_frame(self, sequence_id: int) -> pd.DataFrame:
        """One row per step: task, source, score, margin, Eq. 6.1, jumpstart, forgetting."""
        return frames.steps_frame(self.sequence(sequence_id))

    def curves_frame(self, sequence_id: int, max_points: int | None = None) -> pd.DataFrame:
        """Every step's learning curves, long: one row per (run, step) point.

        Columns ``task``, ``position``, ``method``, ``seed``, ``run_id``, ``phase``, ``step``,
        ``return``: ``seaborn.lineplot(data, x="step", y="return", hue="method")`` draws
        each method's seed band.
        """
        sequence = self.sequence(sequence_id)
        runs = frames.sequence_runs(sequence)
        points = {
            run_id: self.metrics(run_id, max_points=max_points)
            for run_id in dict.fromkeys(r.run_id for r in runs)  # each run read once
        }
        return frames.curves_frame(runs, points, frames.step_phases(sequence))

    def transfer_matrix_frame(self, job_id: int) -> pd.DataFrame:
        """A finished ``transfer-matrix`` job's cells, long (see ``frames``)."""
        job = self.job(job_id)
        if job["kind"] != "transfer-matrix" or not job.get("result"):
            raise ApiError(0, f"job {job_id} is not a finished transfer-matrix job")
        return frames.transfer_matrix_frame(job["result"])

    def record(self, sequence_id: int) -> SequenceRecord:
        """The whole sequence (steps, matrix, every curve at full resolution, figures)."""
        sequence = self.sequence(sequence_id)
        runs = frames.sequence_runs(sequence)
        points = {
            run_id: self.metrics(run_id)
            for run_id in dict.fromkeys(r.run_id for r in runs)  # each run read once
        }
        figures = {
            f"{name}.png": self.request("GET", f"/sequences/{sequence_id}/figures/{name}").content
            for name in self.get(f"/sequences/{sequence_id}/figures")  # name → its artifact
        }
        return SequenceRecord(
            name=sequence["name"], method=sequence["method"], budget=sequence["budget"],
            seeds=list(sequence["seeds"]), steps=sequence["steps"],
            matrix=self.similarity_matrix(sequence["similarity_matrix_id"]), runs=runs,
            points=points, figures=figures, summary=sequence, id=sequence_id,
            source=f"{self.url}/api/v1/sequences/{sequence_id}",
        )  # fmt: skip

    def entries_frame(self, knowledge_base_id: int) -> pd.DataFrame:
        """A knowledge base's entries, one row each, with their tasks' names."""
        names = {t["id"]: t["name"] for t in self.tasks()}
        return frames.entries_frame(self.entries(knowledge_base_id), names)
