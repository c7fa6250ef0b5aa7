"""The docs cite only result files that exist (``bench/results/...``, globs and ``{a,b}`` too)."""

import itertools
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CITED = re.compile(r"bench/results/[^\s`)\"']+")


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
    texts = {p.relative_to(ROOT).as_posix(): p.read_text() for p in ROOT.glob("docs/*.md")}
    texts["README.md"] = (ROOT / "README.md").read_text()
    assert not missing_citations(texts, ROOT)


def test_the_citation_check_sees_a_missing_file(tmp_path: Path) -> None:
    (tmp_path / "bench" / "results").mkdir(parents=True)
    (tmp_path / "bench" / "results" / "a.json").write_text("{}")
    text = "`bench/results/a.json`, bench/results/{a,b}.json and bench/results/<run>.json."
    assert missing_citations({"doc": text}, tmp_path) == ["doc: bench/results/{a,b}.json"]
