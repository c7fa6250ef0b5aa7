"""Serving the dashboard: ``/`` redirects to ``/ui/``; every ``/ui/…`` page is one shell.

The pages are plain ES modules and CSS shipped in ``service/ui/static`` (no build step, no
front-end library, nothing fetched from another origin): ``index.html`` loads ``app.js``,
the router, which draws the page of ``pages/`` the path names. Pages embed ``panels/`` and
share the banner, polling and navigation through ``shell.js``, never through the router; they
read ``/api/v1`` with the token the user signed in with (kept in the browser's
``localStorage``). The shell itself holds no data, so it needs no token; every
read and write behind it is the API's, with the API's checks.

The Content-Security-Policy lets the pages talk to this origin only: a script, style, image or
request to any other host is refused by the browser, so no request leaves the machine.
"""

from __future__ import annotations

import os
from os import PathLike
from pathlib import Path
from typing import Final

from fastapi import APIRouter
from fastapi.responses import FileResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.types import Scope

STATIC: Final = Path(__file__).parent / "static"
"""The pages' files (package data)."""

CONTENT_SECURITY_POLICY: Final = (
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "connect-src 'self'; font-src 'self'; base-uri 'none'; form-action 'self'; "
    "frame-ancestors 'none'"
)
SHELL_HEADERS: Final = {
    "Content-Security-Policy": CONTENT_SECURITY_POLICY,
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-cache",
}

router = APIRouter(include_in_schema=False)


class UiFiles(StaticFiles):
    """The pages' scripts and styles, with the shell's security headers."""

    def file_response(
        self,
        full_path: PathLike[str] | str,
        stat_result: os.stat_result,
        scope: Scope,
        status_code: int = 200,
    ) -> Response:
        """The file, revalidated on each load (``no-cache``: a new release shows at once)."""
        response = super().file_response(full_path, stat_result, scope, status_code)
        response.headers.update(SHELL_HEADERS)
        return response


def static_files() -> UiFiles:
    """The app mounts this at ``/ui/static``."""
    return UiFiles(directory=STATIC)


@router.get("/")
async def root() -> RedirectResponse:
    """The dashboard."""
    return RedirectResponse("/ui/", status_code=307)


@router.get("/ui")
async def ui_without_slash() -> RedirectResponse:
    """``/ui`` is ``/ui/``."""
    return RedirectResponse("/ui/", status_code=307)


@router.get("/ui/{page:path}")
async def ui_page(page: str) -> FileResponse:
    """Every page is the shell; ``app.js`` draws the one the path names."""
    return FileResponse(STATIC / "index.html", media_type="text/html", headers=SHELL_HEADERS)
