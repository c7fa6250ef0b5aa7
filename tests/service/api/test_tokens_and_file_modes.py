"""Given tokens must be real secrets, and the data directory is the owner's alone (issue #13).

These run on the embedded defaults (SQLite database and broker under the data directory),
where the files are.
"""

from __future__ import annotations

import stat
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.auth import MIN_SECRET_LENGTH, TokenError
from service.server import prepare
from service.settings import Settings

GOOD_SECRET = "skt_" + "s" * 28


@pytest.fixture(autouse=True)
def _no_token_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("SIMKNOT_API_TOKEN", raising=False)
    monkeypatch.delenv("SIMKNOT_WORKER_TOKEN", raising=False)


def _settings(data_dir: Path) -> Settings:
    return Settings(data_dir=data_dir, run_reaper=False)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


# ---- tokens ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "is empty"),
        ("  \n\t\n", "is empty"),
        ("x\n", "only 1 characters"),
        ("a" * (MIN_SECRET_LENGTH - 1), f"only {MIN_SECRET_LENGTH - 1} characters"),
        ("sixteen chars ok\n", "spaces"),
        ("ééééééééééééééééé\n", "non-ASCII"),
    ],
)
def test_a_token_file_that_is_no_real_secret_stops_the_start(
    tmp_path: Path, content: str, message: str
) -> None:
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    (data_dir / "api-token").write_text(content)
    with pytest.raises(TokenError, match=message) as caught:
        prepare(_settings(data_dir))
    assert str(data_dir / "api-token") in str(caught.value)
    assert "\n" not in str(caught.value)
    # nothing changed: the file is as it was, and no other token was made
    assert (data_dir / "api-token").read_text() == content
    assert not (data_dir / "worker-token").exists()


def test_the_app_refuses_an_empty_token_file_too(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    (data_dir / "api-token").write_text("\n")
    with pytest.raises(TokenError, match="is empty"), TestClient(create_app(_settings(data_dir))):
        pass


@pytest.mark.parametrize("value", [" ", "short"])
def test_a_token_variable_that_is_no_real_secret_stops_the_start(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, value: str
) -> None:
    monkeypatch.setenv("SIMKNOT_WORKER_TOKEN", value)
    with pytest.raises(TokenError, match="SIMKNOT_WORKER_TOKEN"):
        prepare(_settings(tmp_path / "data"))
    assert not (tmp_path / "data" / "api-token").exists()


def test_a_given_token_of_the_minimum_length_is_adopted_and_made_private(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    token = data_dir / "api-token"
    token.write_text(GOOD_SECRET + "\n")
    token.chmod(0o644)
    settings = _settings(data_dir)
    where = prepare(settings)
    assert where["user"] == token
    assert _mode(token) == 0o600
    with TestClient(create_app(settings)) as client:
        headers = {"Authorization": f"Bearer {GOOD_SECRET}"}
        assert client.get("/api/v1/tasks", headers=headers).status_code == 200


# ---- file modes -----------------------------------------------------------------------------


def test_a_fresh_data_directory_is_private(tmp_path: Path) -> None:
    data_dir = tmp_path / "fresh" / "data"
    settings = _settings(data_dir)
    prepare(settings)
    with TestClient(create_app(settings)) as client:
        token = (data_dir / "api-token").read_text().strip()
        made = client.post(
            "/api/v1/tasks",
            headers={"Authorization": f"Bearer {token}"},
            json={"name": "cartpole", "env_id": "CartPole-v1"},
        )  # a probe job: the broker's file is used too
        assert made.status_code == 201, made.text
    assert _mode(data_dir) == 0o700
    assert _mode(data_dir.parent) == 0o700  # every folder the service made
    files = ["simknot.sqlite", "broker.sqlite", "api-token", "worker-token"]
    for name in files:
        assert _mode(data_dir / name) == 0o600, name
    for companion in data_dir.glob("*.sqlite-*"):
        assert _mode(companion) == 0o600, companion


def test_the_app_alone_makes_its_files_private(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    with TestClient(create_app(_settings(data_dir))):
        pass
    assert _mode(data_dir) == 0o700
    for name in ("simknot.sqlite", "api-token", "worker-token"):
        assert _mode(data_dir / name) == 0o600, name


def test_loose_files_of_an_older_start_are_tightened(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    settings = _settings(data_dir)
    prepare(settings)
    for name in ("simknot.sqlite", "broker.sqlite", "worker-token"):
        (data_dir / name).chmod(0o644)
    prepare(settings)
    for name in ("simknot.sqlite", "broker.sqlite", "worker-token"):
        assert _mode(data_dir / name) == 0o600, name


def test_an_artifact_folder_is_private(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    with TestClient(create_app(_settings(data_dir))) as client:
        worker = {"Authorization": f"Bearer {(data_dir / 'worker-token').read_text().strip()}"}
        made = client.post(
            "/api/v1/worker/artifacts",
            json={"kind": "other", "filename": "x.bin"},
            headers={**worker, "Idempotency-Key": "x"},
        )
        artifact_id = made.json()["id"]
        stored = client.put(
            f"/api/v1/worker/artifacts/{artifact_id}/content", content=b"x", headers=worker
        )
        assert stored.status_code == 200, stored.text
    folder = data_dir / "artifacts"
    assert _mode(folder) == 0o700
    assert _mode(folder / str(artifact_id)) == 0o700
    assert _mode(folder / str(artifact_id) / "x.bin") == 0o600
