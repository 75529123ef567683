"""``/api/leaderboard``: the players ranked by the pancakes they turned, from the store's episodes.

Only complete episodes count (aborted ones were never judged). A player's row: ``pancakes`` (flips
judged ok: a turned pancake on the griddle), ``perfect`` (episodes whose every attempted phase was ok),
``pours`` (pours judged ok), ``games`` (complete episodes) and ``success_rate`` (perfect / games).
Ranked by pancakes, then perfect games, then good pours, then fewer games (the same results in fewer
tries rank higher), then name. Scripted and replayed episodes are left out unless asked for: the
board is for people.
"""

from __future__ import annotations

from datetime import UTC
from typing import Annotated, Any

from fastapi import APIRouter, Query
from sqlalchemy import Integer, case, func, select

from server.api.deps import StoreDep
from server.store.tables import EpisodeRow, PlayerRow
from sim.episode import EpisodeStatus, Outcome

MACHINE_DEVICES = ("scripted", "replay")
"""Devices of episodes that no person played."""

router = APIRouter(prefix="/api", tags=["leaderboard"])


def _count_ok(column) -> Any:
    return func.sum(case((column == Outcome.OK.value, 1), else_=0)).cast(Integer)


@router.get("/leaderboard")
def leaderboard(
    store: StoreDep,
    limit: Annotated[int, Query(ge=1, le=1000)] = 20,
    include_machines: Annotated[bool, Query(description="count scripted and replayed episodes too")] = False,
    dataset: Annotated[str | None, Query(max_length=200)] = None,
) -> list[dict[str, Any]]:
    """The best ``limit`` players, best first (see the module docstring for the ranking)."""
    pancakes = _count_ok(EpisodeRow.flip_outcome).label("pancakes")
    perfect = _count_ok(EpisodeRow.outcome).label("perfect")
    pours = _count_ok(EpisodeRow.pour_outcome).label("pours")
    games = func.count().label("games")
    query = (
        select(PlayerRow.name, pancakes, perfect, pours, games, func.max(EpisodeRow.started_at))
        .join(PlayerRow, EpisodeRow.player_id == PlayerRow.id)
        .where(EpisodeRow.status == EpisodeStatus.COMPLETE.value)
        .group_by(PlayerRow.name)
        .order_by(pancakes.desc(), perfect.desc(), pours.desc(), games.asc(), PlayerRow.name)
        .limit(limit)
    )
    if not include_machines:
        query = query.where(EpisodeRow.device.not_in(MACHINE_DEVICES))
    if dataset is not None:
        query = query.where(EpisodeRow.dataset == dataset)
    with store.session() as session:
        rows = session.execute(query).all()
    return [
        {
            "rank": rank,
            "player": name,
            "pancakes": n_pancakes,
            "perfect": n_perfect,
            "pours": n_pours,
            "games": n_games,
            "success_rate": n_perfect / n_games,
            # SQLite hands back naive datetimes; every stored datetime is UTC.
            "last_played": last.replace(tzinfo=last.tzinfo or UTC).isoformat() if last else None,
        }
        for rank, (name, n_pancakes, n_perfect, n_pours, n_games, last) in enumerate(rows, start=1)
    ]
