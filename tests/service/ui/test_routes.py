"""Serving the dashboard: redirects, the shell on every ``/ui/`` path, its headers, its files."""

from __future__ import annotations

import re
import tomllib
from fnmatch import fnmatch
from pathlib import Path
from typing import Any

from service.ui.routes import CONTENT_SECURITY_POLICY, STATIC

ROOT = Path(__file__).resolve().parents[3]


def test_root_and_ui_redirect_to_the_dashboard(api: Any) -> None:
    for path in ("/", "/ui"):
        response = api.client.get(path, follow_redirects=False)
        assert response.status_code == 307
        assert response.headers["location"] == "/ui/"


def test_every_ui_path_is_the_shell_with_its_policy(api: Any) -> None:
    for path in ("/ui/", "/ui/sequences/12", "/ui/jobs", "/ui/anything/else"):
        response = api.client.get(path)  # no token: the shell holds no data
        assert response.status_code == 200, path
        assert response.headers["content-type"].startswith("text/html")
        assert response.headers["content-security-policy"] == CONTENT_SECURITY_POLICY
        assert response.headers["x-content-type-options"] == "nosniff"
        assert '<script type="module" src="/ui/static/app.js">' in response.text
    assert api.client.post("/ui/jobs").status_code == 405


def test_static_files_are_served_and_unknown_ones_are_404(api: Any) -> None:
    script = api.client.get("/ui/static/app.js")
    assert script.status_code == 200
    assert "javascript" in script.headers["content-type"]
    assert api.client.get("/ui/static/style.css").headers["content-type"].startswith("text/css")
    assert api.client.get("/ui/static/nope.js").status_code == 404
    escaped = api.client.get("/ui/static/%2e%2e/routes.py")
    assert escaped.status_code == 404  # never the module beside the static folder
    assert escaped.headers["content-type"] == "application/problem+json"


def test_every_module_a_page_imports_exists_and_ships_with_the_package() -> None:
    files = {p.relative_to(STATIC).as_posix() for p in STATIC.rglob("*") if p.is_file()}
    for name in files:
        if not name.endswith(".js"):
            continue
        for target in re.findall(r'from "(\.{1,2}/[^"]+)"', (STATIC / name).read_text()):
            resolved = (STATIC / name).parent.joinpath(target).resolve()
            assert resolved.is_file(), f"{name} imports {target}, which does not exist"
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = config["tool"]["setuptools"]["package-data"]["service"]
    for name in files:
        assert any(fnmatch(f"ui/static/{name}", p) for p in patterns), f"{name} is not shipped"


def test_the_shell_preloads_every_module() -> None:
    """One round of fetches, not one per import level (the page's time to interactive)."""
    shell = (STATIC / "index.html").read_text()
    preloaded = set(re.findall(r'rel="modulepreload" href="/ui/static/([^"]+)"', shell))
    modules = {p.relative_to(STATIC).as_posix() for p in STATIC.rglob("*.js")}
    assert preloaded == modules - {"app.js"}
