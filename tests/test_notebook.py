"""``examples/notebook.ipynb`` runs top to bottom against a live ``simknot serve`` (nbclient).

The notebook is executed as a user would run it: its kernel finds the service through
``SIMKNOT_URL`` and ``SIMKNOT_API_TOKEN``, and writes MLflow runs where
``MLFLOW_TRACKING_URI`` points. A cell that raises fails the test, so the notebook cannot rot.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from simknot.local import LocalSystem

ROOT = Path(__file__).resolve().parents[1]


def test_the_notebook_runs_against_a_live_service(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import nbformat
    from mlflow import MlflowClient
    from nbclient import NotebookClient

    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    with LocalSystem(tmp_path / "data", env) as system:
        system.start_serve()
        tracking_uri = f"sqlite:///{tmp_path}/mlflow.db"
        monkeypatch.setenv("SIMKNOT_URL", system.url)
        monkeypatch.setenv("SIMKNOT_API_TOKEN", system.token)
        monkeypatch.setenv("MLFLOW_TRACKING_URI", tracking_uri)
        monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel draws inline
        notebook = nbformat.read(ROOT / "examples" / "notebook.ipynb", as_version=4)
        NotebookClient(
            notebook, timeout=600, kernel_name="python3",
            resources={"metadata": {"path": str(tmp_path)}},
        ).execute()  # fmt: skip
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    last = notebook.cells[-1].outputs[-1]["data"]["text/plain"]
    assert "1: ip-again seed 1" in last  # the nested MLflow runs the export made
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == 2  # the heatmap and the seed bands
    experiments = MlflowClient(tracking_uri).search_experiments()
    assert "simknot/notebook-smoke" in {e.name for e in experiments}
