"""docker-compose.yml: one image, several commands, workers that scale."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def _compose() -> dict[str, Any]:
    loaded: dict[str, Any] = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    return loaded


def test_compose_has_the_stack_and_one_image_for_simknot() -> None:
    services = _compose()["services"]
    assert set(services) == {"postgres", "redis", "minio", "buckets", "migrate", "api", "worker"}
    simknot = {name: services[name] for name in ("migrate", "api", "worker")}
    assert {s["image"] for s in simknot.values()} == {"simknot:latest"}
    assert [s["command"][:2] for s in simknot.values()] == [
        ["simknot", "migrate"],
        ["simknot", "api"],
        ["simknot", "worker"],
    ]
    env = services["api"]["environment"]
    assert env["SIMKNOT_DATABASE_URL"].startswith("postgresql+psycopg://")
    assert env["SIMKNOT_BROKER_URL"].startswith("redis://")
    assert env["SIMKNOT_ARTIFACT_URL"].startswith("s3://")
    assert env["SIMKNOT_MIGRATE_ON_START"] == "false"
    assert services["api"]["depends_on"]["migrate"]["condition"] == (
        "service_completed_successfully"
    )


def test_workers_can_be_scaled() -> None:
    worker = _compose()["services"]["worker"]
    assert "ports" not in worker and "container_name" not in worker


@pytest.mark.skipif(shutil.which("docker-compose") is None, reason="docker-compose not installed")
def test_docker_compose_accepts_the_file() -> None:
    env = {**os.environ, "SIMKNOT_API_TOKEN": "skt_user", "SIMKNOT_WORKER_TOKEN": "skt_worker"}
    done = subprocess.run(
        ["docker-compose", "-f", str(ROOT / "docker-compose.yml"), "config", "-q"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr


def test_the_image_copies_every_package_the_project_installs() -> None:
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    packages = [p.rstrip("*") for p in project["tool"]["setuptools"]["packages"]["find"]["include"]]
    dockerfile = (ROOT / "Dockerfile").read_text()
    copied = {line.split()[1] for line in dockerfile.splitlines() if line.startswith("COPY ")}
    assert not [p for p in packages if p not in copied], (packages, copied)
