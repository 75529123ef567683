"""``/api/leaderboard`` on a real store: ranking, the people-only default, filters and bad input."""

from __future__ import annotations

import pytest
from factories import make_events, make_frames, make_meta
from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings
from server.store import EpisodeWriter
from sim.episode import EpisodeStatus, FailureKind, Outcome, Phase, PhaseResult

OK_FLIP = [PhaseResult(Phase.FLIP, Outcome.OK)]
FELL = [PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.FELL_OFF)]
OK_BOTH = [PhaseResult(Phase.POUR, Outcome.OK), PhaseResult(Phase.FLIP, Outcome.OK)]
GOOD_POUR_ONLY = [PhaseResult(Phase.POUR, Outcome.OK), PhaseResult(Phase.FLIP, Outcome.NOT_ATTEMPTED)]


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(Settings(data_dir=tmp_path))) as test_client:
        yield test_client


def _record(client, player, results, status=EpisodeStatus.COMPLETE, device="keyboard", dataset=""):
    writer = EpisodeWriter(client.app.state.store)
    writer.begin(make_meta(player=player, device=device, dataset=dataset))
    writer.append_frames(make_frames(3))
    writer.append_events(make_events(3))
    writer.finish(status, results)


def test_players_rank_by_pancakes_then_perfect_games_then_pours_then_fewer_games(client):
    _record(client, "ada", OK_BOTH)
    _record(client, "ada", FELL)
    _record(client, "bo", OK_FLIP)
    _record(client, "bo", OK_FLIP)
    _record(client, "cy", OK_BOTH)  # what ada did, in one game instead of two
    _record(client, "dee", GOOD_POUR_ONLY)
    _record(client, "eve", FELL, status=EpisodeStatus.ABORTED)  # never judged: not on the board
    board = client.get("/api/leaderboard").json()
    assert [(row["rank"], row["player"]) for row in board] == [(1, "bo"), (2, "cy"), (3, "ada"), (4, "dee")]
    ada = board[2]
    assert (ada["pancakes"], ada["perfect"], ada["pours"], ada["games"]) == (1, 1, 1, 2)
    assert ada["success_rate"] == 0.5
    assert ada["last_played"].endswith("+00:00")
    assert board[3]["pancakes"] == 0 and board[3]["pours"] == 1


def test_scripted_players_stay_off_the_board_unless_asked_for(client):
    _record(client, "scripted-careful", OK_FLIP, device="scripted")
    _record(client, "ada", FELL, dataset="evening")
    assert [row["player"] for row in client.get("/api/leaderboard").json()] == ["ada"]
    everyone = client.get("/api/leaderboard", params={"include_machines": "true"}).json()
    assert [row["player"] for row in everyone] == ["scripted-careful", "ada"]
    evening = client.get("/api/leaderboard", params={"dataset": "evening"}).json()
    assert [row["player"] for row in evening] == ["ada"]
    assert (
        client.get("/api/leaderboard", params={"limit": 1, "include_machines": True}).json()[0]["rank"] == 1
    )


def test_an_empty_store_has_an_empty_board_and_bad_limits_are_refused(client):
    assert client.get("/api/leaderboard").json() == []
    for bad in (0, 1001, "many"):
        response = client.get("/api/leaderboard", params={"limit": bad})
        assert response.status_code == 422, bad
        assert response.json()["detail"][0]["loc"] == ["query", "limit"]
