"""The live viewer: each session's scene in viser (:class:`SessionViewer`, in the session's worker)
and the app's one-port proxy to it (:mod:`server.viewer.proxy`).

``SessionViewer`` is imported on first use, so the app process that only proxies never loads viser.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from server.viewer.session_viewer import SessionViewer

__all__ = ["SessionViewer"]


def __getattr__(name: str) -> Any:
    if name == "SessionViewer":
        from server.viewer.session_viewer import SessionViewer

        return SessionViewer
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
