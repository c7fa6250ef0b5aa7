"""The service runs without torch, MuJoCo or ``workers`` (checked in a fresh interpreter)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

CODE = """
import sys, tempfile
from pathlib import Path
from fastapi.testclient import TestClient
from service.app import create_app
from service.settings import Settings

data = Path(tempfile.mkdtemp())
app = create_app(Settings(data_dir=data, run_reaper=False))
with TestClient(app) as client:
    token = (data / "api-token").read_text().strip()
    auth = {"Authorization": f"Bearer {token}"}
    made = client.post("/api/v1/tasks", headers=auth,
                       json={"name": "ip", "env_id": "InvertedPendulum-v5"})
    assert made.status_code == 201, made.text
    assert client.get("/api/v1/tasks", headers=auth).status_code == 200
forbidden = sorted(m for m in sys.modules
                   if m.split(".")[0] in ("torch", "mujoco", "workers")
                   or m.startswith("gymnasium.envs.mujoco."))
print(",".join(forbidden))
"""


def test_the_app_serves_requests_without_torch_mujoco_or_workers() -> None:
    done = subprocess.run(
        [sys.executable, "-c", CODE], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "", f"the service imported: {done.stdout.strip()}"
