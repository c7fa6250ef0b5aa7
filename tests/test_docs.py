"""The docs cite only files that exist: results (globs and ``{a,b}`` too) and scripts.

Results live under ``bench/results/<benchmark>/`` and ``experiments/results/<experiment>/``.
A script the docs name (``bench/<name>.py``, ``experiments/<name>.sh``) exists, or is one of
the answered investigations ``docs/results.md`` lists as removed (git keeps their code).
"""

import itertools
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CITED = re.compile(r"(?:bench|experiments)/results/[^\s`)\"']+")
SCRIPT = re.compile(r"(?<![/\w.])(?:bench|experiments)/(?:support/)?[a-z0-9_]+\.(?:py|sh)\b")
REMOVED = re.compile(r"^\| `(bench/[a-z0-9_]+\.(?:py|sh))` \|[^|\n]+\|[^|\n]+\|$", re.M)
"""A row of ``docs/results.md``'s table of removed investigations (script, question, answer)."""


def expand(cited: str) -> list[str]:
    """``a/{x,y}.json`` as ``a/x.json`` and ``a/y.json``; ``<name>`` as ``*``."""
    cited = re.sub(r"<[^>]+>", "*", cited.rstrip(".,;:"))
    parts = re.split(r"\{([^}]*)\}", cited)
    choices = [[p] if i % 2 == 0 else p.split(",") for i, p in enumerate(parts)]
    return ["".join(combo) for combo in itertools.product(*choices)]


def missing_citations(texts: dict[str, str], root: Path) -> list[str]:
    """Each ``file: citation`` whose pattern matches no file under ``root``."""
    missing = []
    for name, text in texts.items():
        for cited in sorted(set(CITED.findall(text))):
            if not all(any(root.glob(pattern)) for pattern in expand(cited)):
                missing.append(f"{name}: {cited}")
    return missing


def test_every_result_file_the_docs_cite_exists() -> None:
    assert not missing_citations(doc_texts(), ROOT)


def test_the_citation_check_sees_a_missing_file(tmp_path: Path) -> None:
    (tmp_path / "bench" / "results").mkdir(parents=True)
    (tmp_path / "bench" / "results" / "a.json").write_text("{}")
    text = "`bench/results/a.json`, bench/results/{a,b}.json and bench/results/<run>.json."
    assert missing_citations({"doc": text}, tmp_path) == ["doc: bench/results/{a,b}.json"]


def doc_texts() -> dict[str, str]:
    texts = {p.relative_to(ROOT).as_posix(): p.read_text() for p in ROOT.glob("docs/*.md")}
    texts["README.md"] = (ROOT / "README.md").read_text()
    return texts


def test_every_script_the_docs_name_exists_or_is_listed_as_removed() -> None:
    texts = doc_texts()
    removed = set(REMOVED.findall(texts["docs/results.md"]))
    assert removed, "docs/results.md lists no removed investigations"
    assert not [r for r in removed if (ROOT / r).exists()], "listed as removed but present"
    named = {s for text in texts.values() for s in SCRIPT.findall(text)}
    assert not sorted(s for s in named if not (ROOT / s).exists() and s not in removed)


def test_every_benchmark_and_experiment_is_named_in_the_results_or_the_makefile() -> None:
    named = (ROOT / "docs" / "results.md").read_text() + (ROOT / "Makefile").read_text()
    scripts = [*ROOT.glob("bench/*.py"), *ROOT.glob("bench/*.sh")]
    scripts += [*ROOT.glob("experiments/*.py"), *ROOT.glob("experiments/*.sh")]
    unnamed = [
        p.relative_to(ROOT).as_posix()
        for p in scripts
        if p.name != "__init__.py"
        and p.relative_to(ROOT).as_posix() not in named
        and f"{p.parent.name}.{p.stem}" not in named
    ]
    assert not unnamed


def layout_paths(readme: str) -> list[str]:
    """The paths in the first column of the README's layout table."""
    table = readme.split("## Layout", 1)[1].split("\n\n", 2)[1]
    rows = [line.split("|")[1] for line in table.splitlines()[2:] if line.startswith("|")]
    return [path for cell in rows for path in re.findall(r"`([^`]+)`", cell)]


def test_the_readme_layout_table_matches_the_tree() -> None:
    paths = layout_paths((ROOT / "README.md").read_text())
    assert not [p for p in paths if not (ROOT / p).exists()], "named but missing"
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    top = {f.split("/")[0] + ("/" if "/" in f else "") for f in tracked} - {"README.md"}
    core = {f"workers/core/{p.name}/" for p in (ROOT / "workers" / "core").iterdir() if p.is_dir()}
    core.discard("workers/core/__pycache__/")
    unnamed = sorted(t for t in top | core if not any(p.startswith(t) for p in paths))
    assert not unnamed, f"in the tree but not in the layout table: {unnamed}"
