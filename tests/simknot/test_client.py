"""``simknot.Client`` against a real ``simknot api`` (SQLite, and PostgreSQL + Redis).

No worker runs here: tasks stay ``probing`` and jobs ``queued``, which is all the resource
calls need. The end-to-end wait and the frames are ``test_client_sequence.py``.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

import simknot
from simknot.local import LocalSystem, free_port, stop, wait_for
from tests.support.databases import service_environment, service_stores


@pytest.fixture(params=["sqlite", "postgresql"])
def api(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[LocalSystem]:
    """A running ``simknot api`` with no worker."""
    with service_stores(request, request.param, "simknot_client", 5) as extra:
        data_dir = tmp_path / "data"
        with LocalSystem(data_dir, service_environment(data_dir, extra)) as system:
            system.start_api()
            yield system


def test_the_url_and_token_come_from_the_environment(
    api: LocalSystem, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SIMKNOT_URL", api.url)
    monkeypatch.setenv("SIMKNOT_API_TOKEN", api.token)
    with simknot.Client() as client:
        assert client.url == api.url and client.knowledge_bases() == []
    monkeypatch.delenv("SIMKNOT_API_TOKEN")
    with simknot.Client(api.url, data_dir=api.data_dir) as client:  # the served token file
        assert client.tasks() == []


def test_every_resource_reads_back_what_was_created(api: LocalSystem) -> None:
    with simknot.Client(api.url, api.token) as client:
        task = client.create_task("ip-dense", "InvertedPendulum-v5", reward="dense")
        assert client.task(task["id"])["reward"] == "dense"
        assert [t["id"] for t in client.tasks()] == [task["id"]]
        kb = client.create_knowledge_base("kb")
        assert [k["id"] for k in client.knowledge_bases()] == [kb["id"]]
        assert client.entries(kb["id"]) == []
        probes = client.jobs(kind="probe")
        assert [j["kind"] for j in probes] == ["probe"] and probes[0]["status"] == "queued"
        body = {"name": "s", "knowledge_base_id": kb["id"], "tasks": [task["id"]],
                "budget": "smoke", "seeds": [0]}  # fmt: skip
        sequence = client.submit_sequence(body)
        assert sequence["status"] == "queued" and sequence["steps"][0]["task_id"] == task["id"]
        assert [s["id"] for s in client.sequences()] == [sequence["id"]]
        assert client.job(sequence["job_id"])["kind"] == "sequence"
        assert client.job_events(sequence["job_id"])  # its creation, at least
        assert client.cancel_sequence(sequence["id"])["status"] == "cancelled"
        matrix = client.similarity_matrix(sequence["similarity_matrix_id"])
        assert matrix["rows"][0]["label"] == "0: ip-dense"
        assert client.runs() == [] and client.artifacts() == []


def test_a_sequence_file_is_submitted_as_simknot_submit_reads_it(
    api: LocalSystem, tmp_path: Path
) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(
        "name: file\nbudget: smoke\nseeds: [0, 1]\n"
        "tasks:\n  - {name: ip, env_id: InvertedPendulum-v5, reward: dense}\n"
    )
    with simknot.Client(api.url, api.token) as client:
        sequence = client.submit_sequence(path)
        assert sequence["seeds"] == [0, 1] and sequence["steps"][0]["task_name"] == "ip"
        path.write_text("name: bad\ntasks: []\n")
        with pytest.raises(simknot.SequenceFileError, match="non-empty"):
            client.submit_sequence(path)
        assert len(client.sequences()) == 1  # the bad file changed nothing


def test_lists_are_followed_past_one_page(api: LocalSystem) -> None:
    with simknot.Client(api.url, api.token, page_size=2) as client:
        made = [client.create_knowledge_base(f"kb-{i}")["id"] for i in range(5)]
        assert sorted(k["id"] for k in client.knowledge_bases()) == sorted(made)


def test_the_same_idempotency_key_creates_one_thing(api: LocalSystem) -> None:
    with simknot.Client(api.url, api.token) as client:
        first = client.create("/knowledge-bases", {"name": "once"}, idempotency_key="k-1")
        again = client.create("/knowledge-bases", {"name": "once"}, idempotency_key="k-1")
        assert first["id"] == again["id"] and len(client.knowledge_bases()) == 1
        other = client.create_knowledge_base("once")  # a fresh key: a second one
        assert other["id"] != first["id"]


def test_a_create_retried_until_the_service_is_up_creates_one(tmp_path: Path) -> None:
    system = LocalSystem(tmp_path / "data", service_environment(tmp_path / "data", {}))
    system.data_dir.mkdir(parents=True)
    (system.data_dir / "api-token").write_text("a-token-known-before-the-start\n")
    starter = threading.Timer(1.0, system.start_api)
    try:
        starter.start()
        with simknot.Client(system.url, data_dir=system.data_dir, retries=8) as client:
            created = client.create_knowledge_base("while-starting")
            starter.join()
            assert [k["id"] for k in client.knowledge_bases()] == [created["id"]]
    finally:
        starter.join()
        system.stop()


def test_errors_carry_the_servers_detail(api: LocalSystem) -> None:
    with simknot.Client(api.url, api.token) as client:
        with pytest.raises(simknot.ApiError) as missing:
            client.task(987654)
        assert missing.value.status == 404 and "987654" in missing.value.detail
        assert str(missing.value) == f"404: {missing.value.detail}"
        with pytest.raises(simknot.ApiError) as unknown:
            client.create_task("nope", "NoSuchEnv-v0")
        assert unknown.value.status == 422 and "NoSuchEnv-v0" in unknown.value.detail
        assert client.tasks() == []  # refused, nothing changed
    with simknot.Client(api.url, "not-the-token", retries=0) as stranger:
        with pytest.raises(simknot.ApiError) as refused:
            stranger.tasks()
        assert refused.value.status == 401


def test_an_unreachable_service_is_one_error_after_the_retries() -> None:
    started = time.monotonic()
    client = simknot.Client(f"http://127.0.0.1:{free_port()}", "t", retries=2, backoff=0.05)
    with client, pytest.raises(simknot.ApiError, match="cannot reach the service") as error:
        client.tasks()
    assert error.value.status == 0 and time.monotonic() - started < 10


def test_a_missing_token_says_where_it_looked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("SIMKNOT_API_TOKEN", raising=False)
    with pytest.raises(simknot.ApiError, match="no token"):
        simknot.Client("http://127.0.0.1:1", data_dir=tmp_path)


FLAKY_SERVER = """
import http.server, json, sys
calls = {"n": 0}
class Handler(http.server.BaseHTTPRequestHandler):
    def do_GET(self):
        calls["n"] += 1
        if calls["n"] <= int(sys.argv[2]):
            self.send_response(503)
            self.send_header("Content-Type", "application/problem+json")
            self.end_headers()
            self.wfile.write(json.dumps({"title": "Service Unavailable", "status": 503,
                                         "detail": f"busy {calls['n']}"}).encode())
            return
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.end_headers()
        self.wfile.write(json.dumps({"items": [{"id": calls["n"]}], "next_cursor": None}).encode())
    def log_message(self, *args):
        pass
http.server.HTTPServer(("127.0.0.1", int(sys.argv[1])), Handler).serve_forever()
"""


@pytest.mark.parametrize(("busy", "retries", "outcome"), [(2, 3, "answer"), (3, 2, "503")])
def test_a_503_is_retried_with_backoff_and_the_last_one_raised(
    busy: int, retries: int, outcome: str
) -> None:
    port = free_port()
    server = subprocess.Popen([sys.executable, "-c", FLAKY_SERVER, str(port), str(busy)])
    try:

        def listening() -> bool:
            with socket.socket() as probe:
                return probe.connect_ex(("127.0.0.1", port)) == 0

        assert wait_for(listening, 30, every=0.05)
        with simknot.Client(f"http://127.0.0.1:{port}", "t", retries=retries, backoff=0.01) as c:
            if outcome == "answer":
                assert c.tasks() == [{"id": busy + 1}]  # the third request was answered
            else:
                with pytest.raises(simknot.ApiError) as error:
                    c.tasks()
                assert error.value.status == 503 and error.value.detail == "busy 3"
    finally:
        stop(server, seconds=5)
