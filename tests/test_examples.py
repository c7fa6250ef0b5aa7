import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_transfer_hooks_example_runs_end_to_end() -> None:
    done = subprocess.run(
        [sys.executable, "examples/transfer_hooks.py", "--steps", "400"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["target_curve_steps"] == [0, 50, 100, 150, 200, 250, 300, 350, 400]
    # Updates: every step past warm-up (400 - 100) plus the 100 FBO updates.
    assert result["target_updates"] == 400


def test_every_sequence_file_is_a_valid_submission() -> None:
    import pytest
    import yaml

    from service.envcheck import check_env_id
    from service.schemas.sequences import SequenceCreate
    from simknot.sequence_files import sequence_body

    files = sorted((ROOT / "examples").glob("*.yaml"))
    assert {f.name for f in files} >= {
        "lifelong-smoke.yaml",
        "sequence-a.yaml",
        "sequence-b.yaml",
        "mujoco-six.yaml",
    }
    for path in files:
        body = SequenceCreate.model_validate(sequence_body(yaml.safe_load(path.read_text())))
        for task in body.tasks:
            assert not isinstance(task, int)
            check_env_id(task.env_id)
        if path.name.startswith("sequence-"):
            assert len(body.tasks) == 6, path
    smoke = yaml.safe_load((ROOT / "examples" / "lifelong-smoke.yaml").read_text())
    assert smoke["budget"] == "smoke" and len(smoke["tasks"]) == 3
    with pytest.raises(ValueError):
        SequenceCreate.model_validate({"name": "x", "tasks": [], "budget": "smoke"})
