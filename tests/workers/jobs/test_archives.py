"""Folders as ``.tar.gz`` artifacts: round trips, older bundles, and archives that are no folder."""

import io
import tarfile
from pathlib import Path

import pytest

from workers.jobs.archives import pack_folder, unpack_folder


def _folder(root: Path) -> Path:
    (root / "sub").mkdir(parents=True)
    (root / "a.json").write_text("{}")
    (root / "sub" / "b.npz").write_bytes(b"\x00\x01")
    return root


def test_a_folder_comes_back_as_it_was_and_replaces_what_was_there(tmp_path: Path) -> None:
    archive = pack_folder(_folder(tmp_path / "made"), tmp_path / "made.tar.gz")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "stale.txt").write_text("old")
    out = unpack_folder(archive, tmp_path / "out")
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*")) == [
        "a.json", "sub", "sub/b.npz",
    ]  # fmt: skip
    assert (out / "sub" / "b.npz").read_bytes() == b"\x00\x01"
    assert not list(tmp_path.glob(".out.partial"))


def test_an_older_bundle_named_entry_unpacks_too(tmp_path: Path) -> None:
    folder = _folder(tmp_path / "entry")
    archive = tmp_path / "old.tar.gz"
    with tarfile.open(archive, "w:gz") as tar:
        tar.add(folder, arcname="entry")
    assert (unpack_folder(archive, tmp_path / "read") / "a.json").read_text() == "{}"


def _archive_of(tmp_path: Path, names: list[str]) -> Path:
    archive = tmp_path / "odd.tar.gz"
    with tarfile.open(archive, "w:gz") as tar:
        for name in names:
            info = tarfile.TarInfo(name)
            info.size = 2
            tar.addfile(info, io.BytesIO(b"{}"))
    return archive


def test_an_archive_of_several_tops_or_escaping_paths_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="2 top-level entries"):
        unpack_folder(_archive_of(tmp_path, ["one/a", "two/b"]), tmp_path / "out")
    with pytest.raises(tarfile.OutsideDestinationError):
        unpack_folder(_archive_of(tmp_path, ["../escape"]), tmp_path / "out")
    assert not (tmp_path / "escape").exists() and not (tmp_path / "out").exists()
