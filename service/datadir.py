"""Permissions of what the service keeps on disk: its owner's alone.

Folders the service creates (the data directory, the artifact folder and its sub-folders) are
mode 0700; the embedded SQLite database and broker, their ``-wal``/``-shm``/``-journal``
companions and the token files are 0600. A SQLite file is created empty (which SQLite takes as
a new database) before anything opens it, so it is never readable by others even for a moment;
SQLite gives its companions the database's mode. An existing file is tightened to 0600; an
existing folder keeps its mode (it may be one the operator chose, such as a mounted volume).
"""

from __future__ import annotations

import contextlib
import logging
import os
import stat
from pathlib import Path

from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError

from service.settings import Settings

log = logging.getLogger(__name__)

PRIVATE_DIR = 0o700
PRIVATE_FILE = 0o600
SQLITE_COMPANIONS = ("-wal", "-shm", "-journal")


def private_dir(path: Path) -> None:
    """Create ``path`` and its missing parents, each mode 0700; existing ones are left alone."""
    missing: list[Path] = []
    current = path
    while not current.exists() and current != current.parent:
        missing.append(current)
        current = current.parent
    for directory in reversed(missing):
        with contextlib.suppress(FileExistsError):  # another process made it meanwhile
            directory.mkdir(mode=PRIVATE_DIR)


def tighten(path: Path) -> None:
    """Make an existing file 0600 if group or others may use it (a warning if we cannot)."""
    try:
        mode = stat.S_IMODE(path.stat().st_mode)
        if mode & 0o077:
            path.chmod(PRIVATE_FILE)
    except FileNotFoundError:
        return
    except OSError as exc:  # e.g. a file of another user on a shared volume
        log.warning("cannot make %s private (mode 0600): %s", path, exc)


def private_file(path: Path) -> None:
    """Create ``path`` empty with mode 0600 unless it exists; tighten it if it does."""
    private_dir(path.parent)
    try:
        os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, PRIVATE_FILE))
    except FileExistsError:
        tighten(path)


def sqlite_files(settings: Settings) -> list[Path]:
    """The SQLite files of the configured database and broker (none for PostgreSQL/Redis)."""
    files = []
    for url in (settings.resolved_database_url(), settings.resolved_broker_url()):
        try:
            parsed = make_url(url.removeprefix("sqla+"))
        except ArgumentError:
            continue
        if parsed.get_backend_name() == "sqlite" and parsed.database not in (None, "", ":memory:"):
            files.append(Path(str(parsed.database)))
    return files


def secure_data_dir(settings: Settings) -> None:
    """Create the embedded SQLite files 0600 (and their folders 0700) before first use."""
    for path in sqlite_files(settings):
        private_file(path)
        for suffix in SQLITE_COMPANIONS:
            tighten(path.with_name(path.name + suffix))
