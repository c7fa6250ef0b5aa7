"""Folders as ``.tar.gz`` artifacts: entry bundles and alignments travel between workers so."""

from __future__ import annotations

import shutil
import tarfile
from pathlib import Path

TOP = "content"
"""The one top-level folder of an archive written here (entry bundles of older versions
call it ``entry``; reading takes whichever single folder there is)."""


def pack_folder(directory: Path, archive: Path) -> Path:
    """``directory`` as a ``.tar.gz`` at ``archive``."""
    with tarfile.open(archive, "w:gz") as tar:
        tar.add(directory, arcname=TOP)
    return archive


def unpack_folder(archive: Path, directory: Path) -> Path:
    """The folder packed in ``archive``, extracted to ``directory`` (replaced atomically)."""
    partial = directory.with_name(f".{directory.name}.partial")
    shutil.rmtree(partial, ignore_errors=True)
    with tarfile.open(archive) as tar:
        tops = {Path(member.name).parts[0] for member in tar.getmembers() if member.name}
        if len(tops) != 1:
            raise ValueError(f"{archive.name} holds {len(tops)} top-level entries, not one folder")
        tar.extractall(partial, filter="data")
    shutil.rmtree(directory, ignore_errors=True)
    (partial / tops.pop()).replace(directory)
    shutil.rmtree(partial, ignore_errors=True)
    return directory
