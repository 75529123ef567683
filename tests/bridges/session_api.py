"""Creating a game session on a live server, for the end-to-end tests."""

from __future__ import annotations

import httpx

TIMEOUT_S = 60.0


def create_session(base_url: str, **body) -> dict:
    """``POST /api/sessions`` (a flip session by default); its answer: id, token, episode, URLs."""
    body = {"nickname": "bridge-test", "consent": False, "phase": "flip", **body}
    response = httpx.post(f"{base_url}/api/sessions", json=body, timeout=TIMEOUT_S)
    assert response.status_code == 201, response.text
    return response.json()
