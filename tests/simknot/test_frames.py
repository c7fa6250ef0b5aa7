"""The frames on realistic data: a realised-transfer matrix a real ``cpu`` run wrote."""

import json
from pathlib import Path

import pytest

from simknot import frames

ROOT = Path(__file__).resolve().parents[2]
MATRIX = ROOT / "experiments/results/transfer_matrix/transfer_matrix_cpu/Hopper-v5.json"


def test_the_transfer_matrix_frame_has_a_row_per_cell_with_its_references() -> None:
    matrix = json.loads(MATRIX.read_text())
    frame = frames.transfer_matrix_frame(matrix)
    (row,) = matrix["rows"]
    assert len(frame) == len(row["cells"]) and set(frame["target"]) == {"Hopper-v5"}
    hopper = frame[frame["source"] == "Hopper-v5"].iloc[0]
    cell = row["cells"]["Hopper-v5"]
    assert hopper["realised"] == pytest.approx(cell["realised"])
    assert hopper["random_return"] == pytest.approx(cell["reference_returns"]["random"])
    assert frame["chosen"].sum() == 1 and frame["best"].sum() == 1
    assert frame[frame["chosen"]]["source"].item() == row["chosen"]


def test_a_frame_without_pandas_says_how_to_get_it(monkeypatch: pytest.MonkeyPatch) -> None:
    import builtins

    real_import = builtins.__import__

    def no_pandas(name: str, *args: object, **kwargs: object) -> object:
        if name == "pandas":
            raise ImportError("no pandas here")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(ImportError, match=r"simknot\[notebook\]"):
        frames.similarity_frame({"rows": [], "columns": [], "values": []})
