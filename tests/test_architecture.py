"""The dependency rules of DEVELOPERS.md, checked on the source and on real imports."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# What the algorithm core may import besides the standard library and itself.
CORE_ALLOWED = {"numpy", "torch", "gymnasium", "mujoco", "scipy", "sklearn", "numba", "workers"}
SERVICE_FORBIDDEN = {"torch", "mujoco", "workers", "gymnasium.envs.mujoco"}


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_core_imports_only_numeric_and_rl_libraries() -> None:
    stdlib = sys.stdlib_module_names
    offenders = []
    for path in (ROOT / "workers" / "core").rglob("*.py"):
        for name in _imports(path):
            top = name.split(".")[0]
            if top not in stdlib and top not in CORE_ALLOWED:
                offenders.append(f"{path.relative_to(ROOT)}: {name}")
            if name.startswith("workers.") and not name.startswith("workers.core"):
                offenders.append(f"{path.relative_to(ROOT)}: {name}")
    assert not offenders, offenders


def test_service_never_imports_torch_mujoco_or_workers() -> None:
    offenders = []
    for path in (ROOT / "service").rglob("*.py"):
        for name in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in SERVICE_FORBIDDEN):
                offenders.append(f"{path.relative_to(ROOT)}: {name}")
    assert not offenders, offenders


def test_importing_the_core_starts_nothing_and_sets_no_torch_state() -> None:
    code = (
        "import torch; n = torch.get_num_threads(); "
        "import workers.core.sac, workers.core.envs; "
        "assert torch.get_num_threads() == n; import sys; "
        "assert not any(m.split('.')[0] in ('celery', 'httpx', 'fastapi', 'sqlalchemy') "
        "for m in sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
