"""The browser client's pages and files as the app serves them (FastAPI TestClient on a real store)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from fastapi import HTTPException
from fastapi.testclient import TestClient

from server.api.pages import WEB_DIR, web_file
from server.app import create_app
from server.protocol import PROTOCOL_VERSION
from server.settings import Settings
from sim.config import KitchenConfig

STATIC_REF = re.compile(r"""(?:src|href)="(/static/[^"]+)\"""")
IMPORT = re.compile(r"""^\s*(?:import|export)\b[^;]*?from\s+"([^"]+)";""", re.MULTILINE | re.DOTALL)


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path))) as test_client:
        yield test_client


def _module_graph(client, entry: str) -> set[str]:
    """Every module reachable from ``entry`` (a /static/ URL) by its static imports, each one fetched."""
    seen: set[str] = set()
    todo = [entry]
    while todo:
        url = todo.pop()
        if url in seen:
            continue
        seen.add(url)
        response = client.get(url)
        assert response.status_code == 200, url
        assert response.headers["content-type"].startswith("text/javascript"), url
        for spec in IMPORT.findall(response.text):
            assert spec.startswith("."), f"{url} imports {spec!r}: only relative imports of served files"
            todo.append(str((Path(url).parent / spec).resolve()))
    return seen


@pytest.mark.parametrize("route", ["/", "/watch", "/data"])
def test_each_page_is_served_with_every_file_and_module_it_needs(client, route):
    page = client.get(route)
    assert page.status_code == 200
    assert page.headers["content-type"] == "text/html; charset=utf-8"
    refs = STATIC_REF.findall(page.text)
    scripts = [r for r in refs if r.endswith(".js")]
    assert scripts and any(r.endswith(".css") for r in refs), refs
    for ref in refs:
        assert client.get(ref).status_code == 200, ref
    modules = set().union(*(_module_graph(client, s) for s in scripts))
    assert "/static/js/protocol.js" in modules or route == "/data"


def test_the_client_fetches_nothing_from_the_internet():
    for path in WEB_DIR.rglob("*"):
        if path.suffix in (".html", ".js", ".css"):
            text = path.read_text()
            assert not re.search(r"""(?:src|href|url|from|import)\s*[=(]?\s*["']?(?:https?:)?//""", text), (
                path
            )


def test_files_outside_the_client_or_not_served_are_not_found(client):
    for url in (
        "/static/../server/app.py",
        "/static/%2e%2e/server/app.py",
        "/static/js/../../pyproject.toml",
        "/static/package.json",  # the unit tests' module marker, not part of the site
        "/static/js/nothing-here.js",
        "/static/js",
    ):
        assert client.get(url).status_code == 404, url
    # The HTTP client normalises dot segments away; the resolver must refuse them on its own too.
    for relative in ("../server/app.py", "js/../../pyproject.toml", "/etc/passwd"):
        with pytest.raises(HTTPException):
            web_file(relative)
    assert web_file("js/../index.html") == WEB_DIR / "index.html"


def test_a_missing_client_folder_says_what_to_do(tmp_path):
    with pytest.raises(HTTPException) as caught:
        web_file("index.html", web_dir=tmp_path / "absent")
    assert caught.value.status_code == 404
    assert "source checkout" in caught.value.detail


def test_client_config_agrees_with_the_kitchen_and_the_protocol(client):
    config = client.get("/api/client-config").json()
    kitchen = KitchenConfig()
    assert config["workspace_lo"] == list(kitchen.scene.workspace_lo)
    assert config["workspace_hi"] == list(kitchen.scene.workspace_hi)
    assert config["hand_start"] == list(kitchen.hand_start)
    assert config["protocol_version"] == PROTOCOL_VERSION
    assert config["pose_rate_hz"] == 60.0
    js = (WEB_DIR / "js" / "protocol.js").read_text()
    assert f"export const PROTOCOL_VERSION = {PROTOCOL_VERSION};" in js
