"""The browser client's pages and files: ``/`` (play), ``/watch``, ``/data`` and ``/static/...``.

Everything the browser needs is served from ``web_static/`` by the app itself (no CDN: the game must
work offline). ``/api/client-config`` tells the page the numbers it must agree on with the server
(protocol version, pose rate, the hand's workspace), so they are defined once, in ``sim/config.py``
and ``server/protocol.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException, status
from fastapi.responses import FileResponse

from server.protocol import PROTOCOL_VERSION
from sim.config import KitchenConfig
from sim.episode import FRAME_RATE_HZ

WEB_DIR = Path(__file__).resolve().parents[2] / "web_static"
"""The browser client's files (a source checkout's ``web_static/``)."""

PAGES = {"/": "index.html", "/watch": "watch.html", "/data": "data.html"}

# Media types set explicitly: browsers refuse ES modules served as anything but JavaScript, and the
# platform's mimetypes table varies between machines.
MEDIA_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".svg": "image/svg+xml",
    ".png": "image/png",
    ".ico": "image/x-icon",
}

router = APIRouter(tags=["pages"])


def web_file(relative: str, web_dir: Path = WEB_DIR) -> Path:
    """The file ``relative`` inside ``web_dir``; 404 for anything outside it, missing or not served."""
    if not web_dir.is_dir():
        raise HTTPException(
            status.HTTP_404_NOT_FOUND,
            f"the browser client is missing: no folder {web_dir}; run the server from a source checkout",
        )
    root = web_dir.resolve()
    path = (root / relative).resolve()
    if not path.is_relative_to(root) or not path.is_file() or path.suffix not in MEDIA_TYPES:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no file {relative!r}")
    return path


def _file_response(path: Path) -> FileResponse:
    # no-cache: the browser revalidates (ETag) so an updated client is picked up on the next load.
    return FileResponse(path, media_type=MEDIA_TYPES[path.suffix], headers={"Cache-Control": "no-cache"})


def _page_route(route: str, file_name: str) -> None:
    def page() -> FileResponse:
        return _file_response(web_file(file_name))

    page.__doc__ = f"The {file_name} page of the browser client."
    router.add_api_route(route, page, methods=["GET"], response_class=FileResponse, name=f"page:{file_name}")


for _route, _file in PAGES.items():
    _page_route(_route, _file)


@router.get("/static/{relative:path}", response_class=FileResponse)
def static_file(relative: str) -> FileResponse:
    """A file of the browser client (CSS, JavaScript modules, images)."""
    return _file_response(web_file(relative))


@router.get("/api/client-config")
def client_config() -> dict[str, Any]:
    """What the browser client must agree on with the server: the protocol version it speaks, the rate
    it sends poses at (Hz), and the hand's workspace (m, world frame) it clamps targets to."""
    cfg = KitchenConfig()
    return {
        "protocol_version": PROTOCOL_VERSION,
        "pose_rate_hz": FRAME_RATE_HZ,
        "workspace_lo": list(cfg.scene.workspace_lo),
        "workspace_hi": list(cfg.scene.workspace_hi),
        "hand_start": list(cfg.hand_start),
        "hand_start_quat": list(cfg.hand_start_quat),
    }
