"""``simknot api`` and ``simknot migrate``, as a user runs them (real processes, real HTTP)."""

from __future__ import annotations

import json
import os
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

SIMKNOT = [sys.executable, "-m", "workers.cli.main"]
ROOT = Path(__file__).resolve().parents[3]


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    return env


def _start_api(data_dir: Path, port: int) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*SIMKNOT, "api", "--data-dir", str(data_dir), "--port", str(port)],
        cwd=ROOT,
        env=_clean_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _start_serve(data_dir: Path, port: int) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*SIMKNOT, "serve", "--data-dir", str(data_dir), "--port", str(port)],
        cwd=ROOT,
        env=_clean_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _wait_live(port: int, process: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise AssertionError(
                f"simknot api exited: {process.stdout.read() if process.stdout else ''}"
            )
        try:
            if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=1).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise AssertionError("simknot api did not become ready in 60 s")


def _stop(process: subprocess.Popen[str]) -> str:
    process.terminate()
    out, _ = process.communicate(timeout=30)
    return out


def test_api_creates_tokens_once_and_serves(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    port = _free_port()
    process = _start_api(data_dir, port)
    try:
        _wait_live(port, process)
        token = (data_dir / "api-token").read_text().strip()
        for name in ("api-token", "worker-token"):
            assert stat.S_IMODE((data_dir / name).stat().st_mode) == 0o600
        base = f"http://127.0.0.1:{port}"
        assert httpx.get(f"{base}/api/v1/tasks").status_code == 401
        made = httpx.post(
            f"{base}/api/v1/tasks",
            headers={"Authorization": f"Bearer {token}"},
            json={"name": "cartpole", "env_id": "CartPole-v1"},
        )
        assert made.status_code == 201, made.text
        assert httpx.get(f"{base}/openapi.json").json()["info"]["title"] == "SimKnoT"
    finally:
        output = _stop(process)
    assert f"user token in {data_dir / 'api-token'}" in output
    assert (data_dir / "simknot.sqlite").exists()

    # A second start keeps the token and the data.
    process = _start_api(data_dir, port)
    try:
        _wait_live(port, process)
        assert (data_dir / "api-token").read_text().strip() == token
        listed = httpx.get(
            f"http://127.0.0.1:{port}/api/v1/tasks", headers={"Authorization": f"Bearer {token}"}
        )
        assert [t["name"] for t in listed.json()["items"]] == ["cartpole"]
    finally:
        _stop(process)


def test_migrate_reports_the_revision(tmp_path: Path) -> None:
    done = subprocess.run(
        [*SIMKNOT, "migrate", "--data-dir", str(tmp_path)],
        cwd=ROOT,
        env=_clean_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    head = sorted(p.stem.split("_")[0] for p in (ROOT / "migrations" / "versions").glob("0*.py"))[
        -1
    ]
    assert report["from"] is None and report["to"] == head


@pytest.mark.parametrize(
    ("argv", "env", "message"),
    [
        (["api", "--port", "0"], {}, "outside 1-65535"),
        (["api", "--port", "http"], {}, "not a port number"),
        (
            ["migrate"],
            {"SIMKNOT_DATABASE_URL": "postgresql+psycopg://postgres@127.0.0.1:1/none"},
            "cannot use the database",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, argv: list[str], env: dict[str, str], message: str
) -> None:
    done = subprocess.run(
        [*SIMKNOT, *argv, "--data-dir", str(tmp_path)],
        cwd=ROOT,
        env={**_clean_env(), **env},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert message in done.stderr


def test_token_create_list_revoke(tmp_path: Path) -> None:
    from fastapi.testclient import TestClient

    from service.app import create_app
    from service.settings import Settings

    def simknot(*argv: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [*SIMKNOT, "token", *argv, "--data-dir", str(tmp_path)],
            cwd=ROOT,
            env=_clean_env(),
            capture_output=True,
            text=True,
            timeout=120,
        )

    made = simknot("create", "--role", "worker", "--name", "gpu-node-1")
    assert made.returncode == 0, made.stderr
    secret = json.loads(made.stdout)["token"]
    listed = json.loads(simknot("list").stdout)
    assert [(t["name"], t["role"], t["revoked_at"]) for t in listed] == [
        ("gpu-node-1", "worker", None)
    ]
    assert secret not in simknot("list").stdout

    settings = Settings(data_dir=tmp_path, run_reaper=False, token_cache_seconds=0)
    with TestClient(create_app(settings)) as client:
        headers = {"Authorization": f"Bearer {secret}"}
        assert client.get("/api/v1/tasks", headers=headers).status_code == 200
        assert client.post("/api/v1/tasks", headers=headers, json={}).status_code == 403
        assert simknot("revoke", str(listed[0]["id"])).returncode == 0
        assert client.get("/api/v1/tasks", headers=headers).status_code == 401
    assert simknot("revoke", "999").returncode == 2


def test_serve_runs_a_worker_beside_the_api_and_stops_it(tmp_path: Path) -> None:
    import signal

    data_dir = tmp_path / "data"
    port = _free_port()
    process = _start_serve(data_dir, port)
    try:
        _wait_live(port, process)
        token = (data_dir / "api-token").read_text().strip()
        headers = {"Authorization": f"Bearer {token}"}
        base = f"http://127.0.0.1:{port}/api/v1"
        task = httpx.post(
            f"{base}/tasks", headers=headers, json={"name": "cp", "env_id": "CartPole-v1"}
        ).json()
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:  # the worker probes it
            body = httpx.get(f"{base}/tasks/{task['id']}", headers=headers).json()
            if body["status"] != "probing":
                break
            time.sleep(0.5)
        assert body["status"] == "ready" and body["kind"] == "hybrid", body
        assert body["spaces"]["action_space"]["n"] == 2
    finally:
        process.send_signal(signal.SIGINT)
        output, _ = process.communicate(timeout=60)
    assert process.returncode == 0, output
    assert "worker pid" in output
    worker_pid = int(output.split("worker pid ")[1].split(",")[0])
    with pytest.raises(ProcessLookupError):
        os.kill(worker_pid, 0)  # the worker went with the API


def test_the_worker_of_serve_dies_with_it_even_on_sigkill(tmp_path: Path) -> None:
    import signal

    data_dir = tmp_path / "data"
    port = _free_port()
    process = _start_serve(data_dir, port)
    _wait_live(port, process)
    process.send_signal(signal.SIGKILL)  # no finally block runs
    output, _ = process.communicate(timeout=30)
    worker_pid = int(output.split("worker pid ")[1].split(",")[0])
    deadline = time.monotonic() + 30
    status = Path(f"/proc/{worker_pid}/status")
    while time.monotonic() < deadline:
        try:
            if "\nState:\tZ" in status.read_text():  # dead, waiting for init to reap it
                return
        except FileNotFoundError:
            return
        time.sleep(0.2)
    os.kill(worker_pid, signal.SIGKILL)
    raise AssertionError("the worker outlived a SIGKILLed serve")
