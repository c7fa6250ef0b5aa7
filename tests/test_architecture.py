"""The dependency rules of README.md ("Layout"), checked on the source and on real imports.

Dependencies point one way: the core imports only numeric and RL libraries and nothing else of
``workers``; the service never imports torch, MuJoCo or ``workers``; and no module of
``service/`` or ``workers/`` imports itself back through others (rules of the cycle check in
:func:`import_graph`).
"""

import ast
import itertools
import re
import subprocess
import sys
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# What the algorithm core may import besides the standard library and itself.
CORE_ALLOWED = {
    "numpy",
    "torch",
    "gymnasium",
    "mujoco",
    "scipy",
    "sklearn",
    "numba",
    "faiss",
    "yaml",  # data files people edit with comments (APGT's state mappings), parsed, no I/O else
    "workers",
}
CONTRACT_ALLOWED = {"pydantic", "pydantic_core", "contract"}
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


def test_the_contract_imports_only_pydantic() -> None:
    """``contract`` is shared by the service and the workers: it depends on neither."""
    offenders = [
        f"{path.relative_to(ROOT)}: {name}"
        for path in (ROOT / "contract").rglob("*.py")
        for name in _imports(path)
        if name.split(".")[0]
        not in {*sys.stdlib_module_names, "pydantic", "pydantic_core", "contract"}
    ]
    assert not offenders, offenders


def test_service_never_imports_torch_mujoco_or_workers() -> None:
    offenders = []
    for path in (ROOT / "service").rglob("*.py"):
        for name in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in SERVICE_FORBIDDEN):
                offenders.append(f"{path.relative_to(ROOT)}: {name}")
    assert not offenders, offenders


OUTSIDE_TESTS = ("contract", "service", "workers", "simknot", "bench", "experiments", "examples")


def test_nothing_outside_tests_imports_tests() -> None:
    offenders = [
        f"{path.relative_to(ROOT)}: {name}"
        for folder in OUTSIDE_TESTS
        for path in (ROOT / folder).rglob("*.py")
        for name in _imports(path)
        if name == "tests" or name.startswith("tests.")
    ]
    assert not offenders, offenders


def test_the_python_package_imports_no_torch_and_runs_the_rest_as_processes() -> None:
    offenders = [
        f"{path.relative_to(ROOT)}: {name}"
        for path in (ROOT / "simknot").rglob("*.py")
        for name in _imports(path)
        if name.split(".")[0] in {"torch", "gymnasium", "mujoco", "workers", "service"}
    ]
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


# ---- import cycles ----------------------------------------------------------------------------

PACKAGES = (
    "contract",
    "service",
    "workers",
    "simknot",
    "bench",
    "experiments",
    "examples",
    "tests",
)

ImportGraph = dict[str, dict[str, int]]
"""Importing module -> {imported module: line of its first import statement}."""


def module_name(root: Path, path: Path) -> str:
    """``root/a/b/c.py`` -> ``a.b.c``; a package's ``__init__.py`` is the package."""
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_modules(root: Path, packages: Sequence[str]) -> dict[str, Path]:
    """Every module of ``packages`` under ``root`` by name."""
    paths = (path for package in packages for path in sorted((root / package).rglob("*.py")))
    return {module_name(root, path): path for path in paths}


def _import_statements(path: Path) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement of a file, wherever it is (functions, classes, if, try)."""
    tree = ast.parse(path.read_text(), str(path))
    return [node for node in ast.walk(tree) if isinstance(node, ast.Import | ast.ImportFrom)]


def _ancestors(module: str) -> set[str]:
    """The packages above ``module``: ``a.b.c`` -> ``{a, a.b}``."""
    parts = module.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts))}


def _from_module(importer: str, is_package: bool, statement: ast.ImportFrom) -> str:
    """The absolute name of the module a ``from`` statement imports from."""
    if statement.level == 0:
        return statement.module or ""
    base = importer.split(".") if is_package else importer.split(".")[:-1]
    base = base[: len(base) - statement.level + 1]
    return ".".join([*base, *([statement.module] if statement.module else [])])


def _longest_project_prefix(name: str, modules: Mapping[str, Path]) -> str | None:
    """``name`` or its longest prefix that is a project module; ``None`` outside the project."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def _named_modules(
    statement: ast.Import | ast.ImportFrom, importer: str, modules: Mapping[str, Path]
) -> set[str]:
    """The project modules a statement names (rules 2 and 3 of :func:`import_graph`)."""
    if isinstance(statement, ast.Import):
        named = {_longest_project_prefix(alias.name, modules) for alias in statement.names}
    else:
        base = _from_module(importer, modules[importer].name == "__init__.py", statement)
        named = {
            f"{base}.{alias.name}"
            if f"{base}.{alias.name}" in modules
            else _longest_project_prefix(base, modules)
            for alias in statement.names
        }
    return {name for name in named if name is not None}


def _modules_run(named: str, importer: str) -> set[str]:
    """``named`` and the packages above it that importing it runs (rule 4)."""
    return {named} | (_ancestors(named) - _ancestors(importer))


def import_graph(root: Path, packages: Sequence[str] = PACKAGES) -> ImportGraph:
    """Which project module imports which, statically.

    1. Every import statement counts, wherever it is: inside a function (it only postpones the
       cycle to the first call), under ``if TYPE_CHECKING:`` (a dependency of the design all
       the same) or in ``try``.
    2. ``import a.b.c`` imports ``a.b.c``; ``from a.b import c`` imports the submodule
       ``a.b.c`` if there is one, and otherwise takes the name ``c`` from ``a/b/__init__.py``,
       so it imports the package ``a.b``. Relative imports are resolved first.
    3. That holds for the importer's own package too: ``from workers.core.sac import
       SACConfig`` inside ``workers/core/sac/agent.py`` needs ``sac/__init__.py`` to have
       finished, so if that ``__init__`` imports ``agent`` the two are a cycle (importing
       ``agent`` first fails halfway).
    4. Importing ``a.b.c`` also runs the packages ``a`` and ``a.b``, and they count, except
       the importer's own enclosing packages: those began running before the importer did,
       and Python does not run them again. So a package ``__init__`` re-exporting its
       submodules, which import each other by absolute name, is no cycle; a module outside
       ``a.b`` importing ``a.b.c`` while ``a/b/__init__.py`` leads back to it is one.
    """
    modules = project_modules(root, packages)
    graph: ImportGraph = {}
    for importer, path in modules.items():
        edges = graph.setdefault(importer, {})
        for statement in _import_statements(path):
            for named in _named_modules(statement, importer, modules):
                for imported in _modules_run(named, importer) & modules.keys() - {importer}:
                    edges[imported] = min(edges.get(imported, statement.lineno), statement.lineno)
    return graph


def _reachable(graph: ImportGraph, start: str) -> set[str]:
    seen: set[str] = set()
    todo = [start]
    while todo:
        for imported in graph.get(todo.pop(), {}):
            if imported not in seen:
                seen.add(imported)
                todo.append(imported)
    return seen


def import_cycles(graph: ImportGraph) -> list[list[str]]:
    """The strongly connected components of more than one module, each and all sorted."""
    reach = {module: _reachable(graph, module) for module in graph}
    components = {
        frozenset({module} | {other for other in reach[module] if module in reach[other]})
        for module in graph
        if module in reach[module]
    }
    return sorted(sorted(component) for component in components if len(component) > 1)


def cycle_path(graph: ImportGraph, component: Sequence[str]) -> list[str]:
    """A shortest import chain from ``component[0]`` back to itself, inside the component."""
    start, inside = component[0], set(component)
    came_from: dict[str, str] = {}
    queue = deque([start])
    while queue:
        module = queue.popleft()
        for imported in sorted(graph[module]):
            if imported == start:
                path = [module]
                while path[-1] != start:
                    path.append(came_from[path[-1]])
                return [*reversed(path), start]
            if imported in inside and imported not in came_from:
                came_from[imported] = module
                queue.append(imported)
    raise ValueError(f"{list(component)} is no cycle")


def describe_cycle(graph: ImportGraph, component: Sequence[str]) -> str:
    """The modules of a cycle and one chain through it, with the line of each import."""
    path = cycle_path(graph, component)
    hops = [f"{a} (line {graph[a][b]})" for a, b in itertools.pairwise(path)]
    return f"{', '.join(component)}:\n    " + " -> ".join([*hops, path[-1]])


def test_no_import_cycles_including_function_local_imports() -> None:
    graph = import_graph(ROOT)
    cycles = import_cycles(graph)
    assert not cycles, "import cycles:\n" + "\n".join(describe_cycle(graph, c) for c in cycles)


JS_IMPORT = re.compile(
    r"""^\s*(?:import|export)\b[^"'`;]*?\bfrom\s*["'](\.{1,2}/[^"']+)["']"""
    r"""|^\s*import\s*["'](\.{1,2}/[^"']+)["']""",
    re.M,
)
"""A static ES-module import (or re-export) of a relative path, as the dashboard writes them."""


def js_import_graph(static: Path) -> ImportGraph:
    """Which dashboard module imports which (paths relative to ``static``), with the line."""
    graph: ImportGraph = {}
    for path in sorted(static.rglob("*.js")):
        name, text = path.relative_to(static).as_posix(), path.read_text()
        graph[name] = {}
        for match in JS_IMPORT.finditer(text):
            target = (path.parent / (match.group(1) or match.group(2))).resolve()
            line = text.count("\n", 0, match.start()) + 1
            graph[name].setdefault(target.relative_to(static.resolve()).as_posix(), line)
    return graph


def test_the_dashboards_modules_import_no_circle_and_pages_not_the_router() -> None:
    static = ROOT / "service" / "ui" / "static"
    graph = js_import_graph(static)
    cycles = import_cycles(graph)
    assert not cycles, "JS import cycles:\n" + "\n".join(describe_cycle(graph, c) for c in cycles)
    assert not [m for m, imported in graph.items() if "app.js" in imported]  # the router only
    routed = graph["app.js"].keys() - {"api.js", "dom.js", "shell.js"}
    assert routed and all(m.startswith("pages/") for m in routed)
    embedded = {t for m in graph if m.startswith("pages/") for t in graph[m] if "/" in t}
    assert all(t.startswith("panels/") for t in embedded - routed), embedded - routed


def test_the_js_cycle_check_sees_a_circle(tmp_path: Path) -> None:
    (tmp_path / "pages").mkdir()
    (tmp_path / "app.js").write_text('import * as a from "./pages/a.js";\n')
    (tmp_path / "pages" / "a.js").write_text('// a page\nimport { navigate } from "../app.js";\n')
    (tmp_path / "b.js").write_text('import "./pages/a.js";\nexport { x } from "./c.js";\n')
    (tmp_path / "c.js").write_text("export const x = 1;\n")
    graph = js_import_graph(tmp_path)
    assert graph["pages/a.js"] == {"app.js": 2} and graph["b.js"] == {"pages/a.js": 1, "c.js": 2}
    assert import_cycles(graph) == [["app.js", "pages/a.js"]]


RULE_CASES = {
    "function-local import": (
        {
            "pkg/__init__.py": "",
            "pkg/a.py": "from pkg.b import B\nA = B\n",
            "pkg/b.py": "B = 1\n\n\ndef f():\n    from pkg.a import A\n    return A\n",
        },
        [["pkg.a", "pkg.b"]],
    ),
    "import for the type checker": (
        {
            "pkg/__init__.py": "",
            "pkg/a.py": "from pkg.b import B\nA = B\n",
            "pkg/b.py": "import typing\nif typing.TYPE_CHECKING:\n    import pkg.a\nB = 1\n",
        },
        [["pkg.a", "pkg.b"]],
    ),
    "relative imports": (
        {
            "pkg/__init__.py": "",
            "pkg/a.py": "from .b import B\nA = 1\n",
            "pkg/b.py": "from . import a\nB = 2\n",
        },
        [["pkg.a", "pkg.b"]],
    ),
    "an __init__ re-exporting submodules that import each other": (
        {
            "pkg/__init__.py": "from pkg.a import A\nfrom pkg.b import B\n",
            "pkg/a.py": "from pkg.b import B\nimport pkg.c\nA = B\n",
            "pkg/b.py": "from pkg import c\nB = 1\n",
            "pkg/c.py": "",
        },
        [],
    ),
    "a submodule taking a name from its re-exporting __init__": (
        {
            "pkg/__init__.py": "from pkg.a import A\nB = 1\n",
            "pkg/a.py": "from pkg import B\nA = B\n",
        },
        [["pkg", "pkg.a"]],
    ),
    "an outside module whose import runs a package leading back to it": (
        {
            "pkg/__init__.py": "from pkg.a import A\n",
            "pkg/a.py": "from other.x import X\nA = X\n",
            "pkg/b.py": "B = 1\n",
            "other/__init__.py": "",
            "other/x.py": "import pkg.b\nX = 1\n",
        },
        [["other.x", "pkg", "pkg.a"]],
    ),
}


@pytest.mark.parametrize(("files", "cycles"), RULE_CASES.values(), ids=RULE_CASES.keys())
def test_the_cycle_check_follows_its_rules(
    tmp_path: Path, files: dict[str, str], cycles: list[list[str]]
) -> None:
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    graph = import_graph(tmp_path, ("pkg", "other"))
    assert import_cycles(graph) == cycles
    for component in cycles:
        path = cycle_path(graph, component)
        assert path[0] == path[-1] and set(path) == set(component)
