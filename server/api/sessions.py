"""REST for game sessions: create one, list and show live ones, end one.

``POST /api/sessions`` starts a session (its kitchen in a worker process of its own) and returns
its id, the secret control token, the current episode and the relative URLs of its WebSocket and
viewer. Beyond ``max_sessions`` it answers 503 with ``Retry-After``. ``DELETE`` needs the token as
``Authorization: Bearer <token>``.

Consent: every episode is recorded. A player who consents (``consent: true``) gives the episodes of
the session to the shared dataset ``contributed`` as each one ends; without consent they are
recorded outside any dataset (kept for the player's own downloads and the server's operators,
never trained on by ``pancake train --dataset contributed``).
"""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Header, HTTPException, Request, Response, status
from pydantic import BaseModel, ConfigDict, Field

from server.protocol import DeviceKind
from server.sessions import Session, SessionLimitError, SessionManager, SessionSpec

router = APIRouter(prefix="/api/sessions", tags=["sessions"])


class SessionCreate(BaseModel):
    """A player's request for a game session."""

    model_config = ConfigDict(extra="forbid")

    nickname: str = Field(
        min_length=1, max_length=64, pattern=r"^[\w .@+-]+$", description="shown to spectators"
    )
    consent: bool = Field(description="share this session's episodes in the dataset 'contributed'")
    device: DeviceKind = DeviceKind.GENERIC
    phase: Literal["both", "pour", "flip"] = "both"
    seed: int | None = Field(
        default=None, ge=0, le=2**32 - 1, description="the kitchen's seed (random if unset)"
    )
    pacing: Literal["realtime", "stepped"] = Field(
        default="realtime",
        description="realtime: the kitchen steps with the wall clock and follows the newest pose; "
        "stepped: one 1/60 s tick per pose received, in order (for replays that must reproduce an "
        "episode exactly; the kitchen stands still between poses)",
    )


class SessionCreated(BaseModel):
    """A new session: keep ``token`` secret, it controls the session."""

    session_id: str
    token: str
    episode_id: str
    ws_url: str
    viewer_url: str


class SessionInfo(BaseModel):
    """A live session as spectators see it."""

    session_id: str
    nickname: str
    device: str
    phase: str
    pacing: str
    episode_id: str
    created_at: float = Field(description="Unix time (s)")
    controlled: bool = Field(description="a controller is connected")
    spectators: int
    ws_url: str
    viewer_url: str


def _manager(request: Request) -> SessionManager:
    return request.app.state.sessions


def _live(request: Request, session_id: str) -> Session:
    session = _manager(request).get(session_id)
    if session is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no live session {session_id!r}")
    return session


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=SessionCreated,
    responses={503: {"description": "The server runs its maximum of sessions; retry after Retry-After s"}},
)
async def create_session(body: SessionCreate, request: Request, response: Response) -> SessionCreated:
    """Start a game session (503 with Retry-After when the server is full)."""
    spec = SessionSpec(
        nickname=body.nickname,
        consent=body.consent,
        device=body.device.value,
        phase=body.phase,
        seed=body.seed,
        pacing=body.pacing,
    )
    try:
        session = await _manager(request).create(spec)
    except SessionLimitError as exc:
        raise HTTPException(
            status.HTTP_503_SERVICE_UNAVAILABLE, str(exc), headers={"Retry-After": str(exc.retry_after_s)}
        ) from None
    info = session.public()
    return SessionCreated(
        session_id=session.id,
        token=session.token,
        episode_id=session.episode_id,
        ws_url=info["ws_url"],
        viewer_url=info["viewer_url"],
    )


@router.get("", response_model=list[SessionInfo])
async def list_sessions(request: Request) -> list[dict]:
    """Live sessions, for spectators (no tokens)."""
    return [s.public() for s in _manager(request).list()]


@router.get("/{session_id}", response_model=SessionInfo, responses={404: {"description": "No live session"}})
async def get_session(session_id: str, request: Request) -> dict:
    """One live session (404 when it does not exist or has ended)."""
    return _live(request, session_id).public()


@router.delete(
    "/{session_id}",
    status_code=status.HTTP_202_ACCEPTED,
    responses={
        401: {"description": "Missing or wrong session token"},
        404: {"description": "No live session"},
    },
)
async def end_session(
    session_id: str, request: Request, authorization: Annotated[str | None, Header()] = None
) -> dict[str, str]:
    """End a session (``Authorization: Bearer <token>``); its episode is recorded as aborted if unfinished."""
    session = _live(request, session_id)
    supplied = (authorization or "").removeprefix("Bearer ")
    if not supplied or not session.check_token(supplied):
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED, "the session's token is required (Authorization: Bearer)"
        )
    _manager(request).end(session_id, "ended by the player")
    return {"session_id": session_id, "status": "ending"}
