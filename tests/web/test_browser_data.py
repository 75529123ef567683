"""The data page in Debian's Chromium against the real server: leaderboard, datasets, outcome filters and
downloads of the store's episodes."""

from __future__ import annotations

import pytest
from factories import make_events, make_frames, make_meta
from live_server import start_server

from server.store import EpisodeWriter, Store
from sim.episode import EpisodeStatus, FailureKind, Outcome, Phase, PhaseResult

pytestmark = pytest.mark.browser

OK = [PhaseResult(Phase.FLIP, Outcome.OK)]
FELL = [PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.FELL_OFF)]
EPISODES = [  # player, device, dataset, results
    ("ada", "keyboard", "contributed", OK),
    ("ada", "keyboard", "contributed", FELL),
    ("bo", "gamepad", "contributed", FELL),
    ("scripted-careful", "scripted", "contributed", OK),  # no person: off the leaderboard
    ("cy", "keyboard", "flip-ref", OK),  # not shared by consent: not in the default listing
]


@pytest.fixture
def server(tmp_path):
    with start_server(tmp_path / "server", env={"PANCAKE_VIEWER_ENABLED": "0"}) as live:
        store = Store.open(f"sqlite:///{live.data_dir / 'pancake.sqlite3'}", recover=False)
        try:
            for player, device, dataset, results in EPISODES:
                writer = EpisodeWriter(store)
                writer.begin(make_meta(player=player, device=device, dataset=dataset))
                writer.append_frames(make_frames(12))
                writer.append_events(make_events(12))
                writer.finish(EpisodeStatus.COMPLETE, results)
        finally:
            store.close()
        yield live


def rows(page, table: str) -> list[list[str]]:
    return page.eval_on_selector_all(
        f"#{table} tbody tr", "trs => trs.map(tr => [...tr.cells].map(td => td.textContent.trim()))"
    )


def test_the_data_page_ranks_players_lists_datasets_filters_episodes_and_downloads_them(
    server, new_page, artifacts
):
    page = new_page()
    page.goto(f"{server.base_url}/data")
    page.wait_for_selector("body[data-loaded=true]")
    assert [r[:3] for r in rows(page, "leaderboard")] == [["1", "ada", "1"], ["2", "bo", "0"]]
    assert rows(page, "leaderboard")[0][-1] == "50 %"
    assert sorted(r[0] for r in rows(page, "datasets")) == ["contributed", "flip-ref"]
    listed = rows(page, "episodes")
    assert sorted(r[1] for r in listed) == ["ada", "ada", "bo", "scripted-careful"]
    assert {r[6] for r in listed} == {"ok", "fell off"}
    page.screenshot(path=artifacts / "data.png", full_page=True)

    page.select_option("#f-outcome", "failed")
    page.fill("#f-player", "bo")
    page.click("#filters button[type=submit]")
    page.wait_for_function("document.querySelectorAll('#episodes tbody tr').length === 1")
    (only,) = rows(page, "episodes")
    assert only[1:5] == ["bo", "gamepad", "complete", "failed"]

    link = page.locator("#episodes tbody a").first
    download = page.request.get(f"{server.base_url}{link.get_attribute('href')}")
    assert download.ok and download.body()[:4] == b"PAR1"

    page.select_option("#f-dataset", "flip-ref")
    page.select_option("#f-outcome", "")
    page.fill("#f-player", "")
    page.click("#filters button[type=submit]")
    page.wait_for_function(
        "document.querySelector('#episodes tbody tr td:nth-child(2)')?.textContent === 'cy'"
    )

    page.fill("#f-player", "nobody")
    page.click("#filters button[type=submit]")
    page.locator("#episodes-empty").wait_for(state="visible")
