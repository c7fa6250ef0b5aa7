import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from workers.cli.main import main
from workers.core.dataset import Dataset
from workers.core.sac import GaussianPolicy

ARGS = [
    "train",
    "--env",
    "InvertedPendulum-v5",
    "--reward",
    "dense",
    "--seeds",
    "0,1",
    "--eval-every",
    "100",
    "--eval-episodes",
    "2",
    "--no-progress",
]


def _summary(capsys: pytest.CaptureFixture[str]) -> dict:
    lines = capsys.readouterr().out.strip().splitlines()
    return json.loads(lines[-1])


def test_train_writes_a_run_folder_and_a_json_summary(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert main([*ARGS, "--steps", "250", "--out", str(out)]) == 0
    summary = _summary(capsys)
    assert summary["steps"] == 250 and summary["seeds"] == [0, 1]
    assert set(summary["final_return"]) == {"0", "1"}
    assert summary["steps_per_second"] > 0
    run = json.loads((out / "run.json").read_text())
    assert run["seeds"] == [0, 1] and run["config"]["batch_size"] == 64
    assert run["task"] == {"env_id": "InvertedPendulum-v5", "env_kwargs": {}, "reward": "dense"}
    assert {"torch", "gymnasium", "numpy"} <= set(run["packages"])
    assert "commit" in run["git"]
    assert run["cpu"]["kernels"] in {"DEFAULT", "AVX2", "AVX512", "ZVECTOR", "VSX", "SVE256"}
    curve = json.loads((out / "curve.json").read_text())
    assert curve["steps"] == [0, 100, 200, 250]  # the grid plus a final evaluation
    assert len(Dataset.load(out / "seed_1" / "dataset.npz")) == 250
    policy = GaussianPolicy.load(out / "seed_0")
    assert policy.act(np.zeros(4, np.float32)).shape == (1,)


def test_resume_continues_the_same_run(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    main([*ARGS, "--steps", "150", "--out", str(out), "--checkpoint-every", "50"])
    capsys.readouterr()
    assert main([*ARGS, "--steps", "300", "--out", str(out), "--resume"]) == 0
    assert _summary(capsys)["steps"] == 300
    assert len(Dataset.load(out / "seed_0" / "dataset.npz")) == 300


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--env", "NoSuchEnv-v0", "--steps", "10"], "env_id"),
        (["--env", "CartPole-v1", "--steps", "10"], "continuous"),
        (["--env", "HalfCheetah-v5", "--reward", "dense", "--steps", "10"], "reward"),
        (["--env", "InvertedPendulum-v5", "--steps", "0"], "--steps"),
        (["--env", "InvertedPendulum-v5", "--steps", "5", "--seeds", "1,1"], "--seeds"),
        (["--env", "InvertedPendulum-v5", "--steps", "5", "--config", '{"nope": 1}'], "nope"),
        (["--env", "InvertedPendulum-v5", "--steps", "5", "--env-kwargs", "[1]"], "JSON"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(
    tmp_path: Path, capsys, extra: list[str], message: str
) -> None:
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--no-progress", "--out", str(out), *extra])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()


def test_an_existing_run_is_never_overwritten(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "precious.txt").write_text("keep me")
    with pytest.raises(SystemExit) as exit_info:
        main([*ARGS, "--steps", "10", "--out", str(out)])
    assert exit_info.value.code == 2
    assert (out / "precious.txt").read_text() == "keep me"
    assert sorted(p.name for p in out.iterdir()) == ["precious.txt"]


def test_train_accepts_a_module_env_id_and_env_modules(
    tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--env module:Id`` (Gymnasium's form) and plain ids of ``SIMKNOT_ENV_MODULES``."""
    from tests.workers.core.envs.test_registry import write_env_module

    monkeypatch.syspath_prepend(str(tmp_path))
    module, name = write_env_module(tmp_path)
    try:
        _train_with_module(tmp_path, capsys, monkeypatch, module, name)
    finally:  # leave the registry as Gymnasium's own (the catalog test reads it)
        sys.modules.pop(module, None)
        gym.registry.pop(f"{name}-v0", None)


def _train_with_module(
    tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch, module: str, name: str
) -> None:
    common = ["--steps", "60", "--seeds", "0", "--eval-every", "30", "--no-progress"]
    assert (
        main(["train", "--env", f"{module}:{name}-v0", *common, "--out", str(tmp_path / "a")]) == 0
    )
    assert _summary(capsys)["env_id"] == f"{module}:{name}-v0"
    monkeypatch.setenv("SIMKNOT_ENV_MODULES", module)
    assert main(["train", "--env", f"{name}-v0", *common, "--out", str(tmp_path / "b")]) == 0
    assert _summary(capsys)["final_return"]
    monkeypatch.setenv("SIMKNOT_ENV_MODULES", "absent_env_module_y")
    with pytest.raises(SystemExit) as exited:
        main(["train", "--env", f"{name}-v0", *common, "--out", str(tmp_path / "c")])
    assert exited.value.code == 2
    assert "absent_env_module_y" in capsys.readouterr().err
