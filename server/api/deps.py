"""Typed dependencies shared by the routers: the settings and the store of the running app."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, Header, HTTPException, Request, status

from server.settings import Settings
from server.store import Store


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_store(request: Request) -> Store:
    return request.app.state.store


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[Store, Depends(get_store)]


def require_admin(settings: SettingsDep, authorization: Annotated[str | None, Header()] = None) -> None:
    """Admin routes need ``Authorization: Bearer <PANCAKE_ADMIN_TOKEN>`` (compared in constant time)."""
    if not settings.admin_token:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "admin routes are disabled: set PANCAKE_ADMIN_TOKEN")
    supplied = (authorization or "").removeprefix("Bearer ").encode()
    if not hmac.compare_digest(supplied, settings.admin_token.encode()):
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, "a valid admin token is required")


AdminDep = Annotated[None, Depends(require_admin)]
