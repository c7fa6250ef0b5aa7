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
