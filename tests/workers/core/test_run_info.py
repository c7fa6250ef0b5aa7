"""The machine facts a run records."""

from __future__ import annotations

from pathlib import Path

from workers.core.run_info import cpu_description


def test_the_cpu_model_is_read_from_cpuinfo(tmp_path: Path) -> None:
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nmodel name\t: Example CPU 9000\nflags\t: fpu\n")
    described = cpu_description(cpuinfo)
    assert described["model"] == "Example CPU 9000"
    assert described["kernels"]  # torch's dispatch level, e.g. "AVX2"


def test_a_missing_cpuinfo_still_gives_the_kernels(tmp_path: Path) -> None:
    described = cpu_description(tmp_path / "absent")
    assert described["kernels"]
    assert "model" in described
