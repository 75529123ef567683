"""The browser game in Debian's Chromium against the real server (``pancake serve`` on a loopback port).

Keys are held with Playwright's keyboard, as a player holds them; where the hand must reach a place
(the spatula's handle) the test holds a key until the page's own target gets there (closed loop, the
way a player looks and lets go), never for a fixed time. What the hand did is checked on a spectator
WebSocket opened by the test, the server's view, not the page's.
"""

from __future__ import annotations

import json
import math
import os
import re
import time

import httpx
import pytest
from live_server import start_server
from websockets.sync.client import connect

from predictor.defaults import ALERTING_FLIP
from server.protocol import PROTOCOL_VERSION
from sim.config import default_config
from sim.kitchen import Command, Kitchen
from sim.motions import SPATULA_GRASP_QUAT, spatula_grasp_keys
from sim.players.scripted import ScriptedPlayer
from sim.players.session import episode_seeds
from sim.players.styles import get_style

pytestmark = pytest.mark.browser

try:
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
except ImportError:  # conftest's chromium fixture says so: a failure in CI, a skip elsewhere
    if os.environ.get("CI"):
        raise
    pytest.skip("playwright is not installed (the test extra)", allow_module_level=True)

TIMEOUT_S = 60.0
HOLD_S = 2.0
"""s the replayed flip holds still before the player starts (see :func:`scripted_flip`)."""
SERVER_ENV = {"PANCAKE_VIEWER_ENABLED": "0", "PANCAKE_STATE_RATE_HZ": "60"}
"""States every tick, so a replay paced by the simulation's clock sends every command at its tick."""


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with start_server(tmp_path_factory.mktemp("web"), env=SERVER_ENV) as live:
        yield live


# --- the server's view ----------------------------------------------------------------------------


def spectator_state(server, session_id: str, after_t: float = -1.0) -> dict:
    """The first state later than ``after_t`` (s), as a spectator WebSocket receives it."""
    with connect(f"{server.ws_base_url}/ws/sessions/{session_id}", open_timeout=TIMEOUT_S) as ws:
        ws.send(json.dumps({"type": "hello", "protocol_version": PROTOCOL_VERSION}))
        deadline = time.monotonic() + TIMEOUT_S
        while True:
            message = json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic())))
            if message["type"] == "state" and message["t"] > after_t:
                return message


def hand_settles_at(server, session_id: str, goal, tol: float = 0.01) -> dict:
    """The first state whose hand is within ``tol`` m of ``goal`` (the hand follows its target through a
    PID: it gets there a little later). Fails after TIMEOUT_S with the last position seen."""
    deadline = time.monotonic() + TIMEOUT_S
    state = spectator_state(server, session_id)
    while math.dist(state["hand"]["position"], goal) > tol:
        assert time.monotonic() < deadline, f"the hand stays at {state['hand']['position']}, not {goal}"
        state = spectator_state(server, session_id, after_t=state["t"])
    return state


# --- the player's hands ----------------------------------------------------------------------------


def target(page) -> dict:
    return page.evaluate("window.pancake.target")


def yaw(quaternion) -> float:
    """Rotation about z (rad) of a quaternion that turns about z only."""
    w, _, _, z = quaternion
    return 2.0 * math.atan2(z, w)


def hold_until(page, keys: list[str], done, timeout_s: float = TIMEOUT_S) -> None:
    """Hold ``keys`` until ``done(target)`` holds for the page's hand target, then let go."""
    for key in keys:
        page.keyboard.down(key)
    try:
        deadline = time.monotonic() + timeout_s
        while not done(target(page)):
            assert time.monotonic() < deadline, f"holding {keys} never got the target there: {target(page)}"
            page.wait_for_timeout(5)
    finally:
        for key in reversed(keys):
            page.keyboard.up(key)


AXIS_KEYS = {0: ("KeyD", "KeyA"), 1: ("KeyW", "KeyS"), 2: ("KeyR", "KeyF")}
PUSH_OFF = ((1, 0.02), (2, 0.07), (0, 0.24))
"""(axis, goal m) moves of the hand holding the spatula: over the pancake's line (y), down until the
blade just rests on the griddle (z), then slowly right (x) to push the pancake (at x = 0.05) over the
griddle's edge (x = 0.14); a lower hand presses the blade so hard that the grasp can break."""


def move_axis(page, axis: int, goal: float, tol: float = 0.002, gently: bool = False) -> None:
    """Move the target along world ``axis`` to ``goal`` (m): fast, then slow (Shift) for the last cm;
    ``gently`` moves slowly all the way."""
    for slow, near in ((gently, 0.012), (True, tol)):
        now = target(page)["position"][axis]
        if abs(goal - now) <= near:
            continue
        sign = 1 if goal > now else -1
        key = AXIS_KEYS[axis][0 if sign > 0 else 1]
        keys = ["Shift", key] if slow else [key]
        hold_until(page, keys, lambda t, s=sign, n=near: s * (goal - t["position"][axis]) <= n)


def turn_to_yaw(page, goal: float, tol: float = 0.01) -> None:
    """Turn the target about z to ``goal`` rad with Q/E, fast then slow."""
    for slow, near in ((False, 0.08), (True, tol)):
        now = yaw(target(page)["quaternion"])
        if abs(goal - now) <= near:
            continue
        sign = 1 if goal > now else -1
        key = "KeyQ" if sign > 0 else "KeyE"
        keys = ["Shift", key] if slow else [key]
        hold_until(page, keys, lambda t, s=sign, n=near: s * (goal - yaw(t["quaternion"])) <= n)


def wait_for_hud(page, condition: str, what: str, timeout_s: float = TIMEOUT_S) -> None:
    """Wait until the JavaScript ``condition`` holds on the page; fail with the HUD's event log."""
    try:
        page.wait_for_function(condition, timeout=timeout_s * 1000)
    except PlaywrightTimeout:
        held = page.inner_text("#held")
        pytest.fail(
            f"{what} never showed in {timeout_s:g} s; holding {held}; events:\n{page.inner_text('#events')}"
        )


def shows_event(kind: str) -> str:
    return f"document.querySelector('#events li[data-kind={kind}]') !== null"


def start_game(page, server, nickname: str = "tester", phase: str = "flip") -> str:
    """Fill in the lobby and start; returns the session id once the first state has arrived."""
    page.goto(f"{server.base_url}/")
    page.fill("#nickname", nickname)
    page.check("#consent")
    page.select_option("#device", "keyboard")
    page.check(f"input[name=phase][value={phase}]")
    page.click("#start")
    page.wait_for_function("window.pancake.state !== null && window.pancake.target !== null", timeout=90_000)
    page.wait_for_selector("#connection[data-state=open]")
    return page.evaluate("window.pancake.sessionId")


def end_session(server, session_id: str, token: str) -> None:
    httpx.delete(
        f"{server.base_url}/api/sessions/{session_id}",
        headers={"Authorization": f"Bearer {token}"},
        timeout=TIMEOUT_S,
    )


def stored_token(page) -> str:
    return page.evaluate("JSON.parse(sessionStorage.getItem('pancake.session')).token")


# --- scenarios -------------------------------------------------------------------------------------


def test_a_game_played_with_the_keys_grasps_the_spatula_pushes_the_pancake_off_and_plays_again(
    server, new_page, artifacts
):
    page = new_page()
    page.goto(f"{server.base_url}/")
    page.wait_for_selector("#lobby-form")
    page.screenshot(path=artifacts / "lobby.png")
    # A nickname the server would refuse is stopped in the lobby, with the browser's own message.
    before = httpx.get(f"{server.base_url}/api/sessions", timeout=TIMEOUT_S).json()
    page.fill("#nickname", "no <tags>")
    page.click("#start")
    assert page.evaluate("document.getElementById('nickname').validity.patternMismatch")
    assert page.is_visible("#lobby") and page.is_hidden("#game")
    assert httpx.get(f"{server.base_url}/api/sessions", timeout=TIMEOUT_S).json() == before
    session_id = start_game(page, server)
    try:
        first_episode = httpx.get(f"{server.base_url}/api/sessions/{session_id}", timeout=TIMEOUT_S).json()
        start = target(page)["position"]
        hand = spectator_state(server, session_id)["hand"]["position"]
        assert math.dist(hand, start) < 0.01  # the target starts where the hand is

        # D moves right (+x) only.
        hold_until(page, ["KeyD"], lambda t: t["position"][0] >= start[0] + 0.08)
        moved = target(page)["position"]
        assert moved[1:] == start[1:]
        state = hand_settles_at(server, session_id, moved)
        assert state["hand"]["position"][0] > hand[0] + 0.07

        # Take the spatula as the scripted player does: turn, reach above the handle, lower, close.
        keys = spatula_grasp_keys(default_config("flip"), moved)
        above, touch = keys[1].position, keys[2].position
        goal_yaw = yaw(SPATULA_GRASP_QUAT)
        turn_to_yaw(page, goal_yaw)
        for axis in (0, 1, 2):
            move_axis(page, axis, above[axis])
        hand = hand_settles_at(server, session_id, target(page)["position"])["hand"]
        assert abs(yaw(hand["quaternion"]) - goal_yaw) < 0.05  # the hand turned as the keys said
        move_axis(page, 2, touch[2], tol=0.001)
        hand_settles_at(server, session_id, target(page)["position"], tol=0.006)
        page.keyboard.down("Space")
        try:
            wait_for_hud(page, shows_event("spatula_grasped"), "spatula grasped")
            wait_for_hud(
                page, "document.getElementById('held').textContent === 'spatula'", "holding the spatula"
            )
            page.keyboard.press("KeyG")  # latch the grip before Space goes up: the spatula stays held
        finally:
            page.keyboard.up("Space")
        assert "spatula grasped" in page.inner_text("#events")
        assert page.inner_text("#phase-title") == "Flip the pancake"
        hold_until(page, ["KeyR"], lambda t: t["position"][2] >= touch[2] + 0.08)
        assert spectator_state(server, session_id)["held"] == "spatula"
        page.screenshot(path=artifacts / "game.png")

        # Blade low across the griddle, then push the pancake over the +x edge; let go once it is off.
        for axis, goal in PUSH_OFF:
            move_axis(page, axis, goal, gently=axis == 0)  # a fast push can break the grasp
        wait_for_hud(page, shows_event("pancake_off_griddle"), "pancake off griddle")
        assert page.inner_text("#held") == "spatula"
        page.keyboard.press("KeyG")  # open the hand: putting the spatula down ends the flip
        wait_for_hud(page, "!document.getElementById('outcome').hidden", "the outcome")
        outcome = page.locator("#outcome")
        page.screenshot(path=artifacts / "outcome.png")
        recorded = httpx.get(
            f"{server.base_url}/api/episodes/{first_episode['episode_id']}", timeout=TIMEOUT_S
        )
        (flip,) = recorded.json()["results"]
        expected = (flip["failure"] or flip["outcome"]).replace("_", " ")
        assert outcome.locator("li").first.inner_text() == f"flip: {expected}"
        assert page.inner_text("#outcome-score") == ("100" if flip["outcome"] == "ok" else "0")
        assert recorded.json()["dataset"] == "contributed"  # the player ticked the consent box

        page.click("#play-again")
        page.wait_for_function(
            "() => { const items = [...document.querySelectorAll('#events li')];"
            " return items.length === 1 && items[0].dataset.kind === 'episode_started'; }"
        )
        assert page.is_hidden("#outcome")
        # episode_started drops the old episode's state; the title follows the new episode's first
        # state, which may arrive after the event on a loaded machine
        wait_for_hud(
            page,
            "document.getElementById('phase-title').textContent === 'Take the spatula'",
            "the new episode's phase title",
        )
        live = httpx.get(f"{server.base_url}/api/sessions/{session_id}", timeout=TIMEOUT_S).json()
        assert live["episode_id"] != first_episode["episode_id"]
        page.wait_for_function("window.pancake.target !== null && window.pancake.target.position[2] > 0.2")
    finally:
        end_session(server, session_id, stored_token(page))


def test_a_watch_page_a_reload_and_a_dropped_connection_all_follow_the_same_session(
    server, new_page, artifacts
):
    page = new_page()
    session_id = start_game(page, server, nickname="watched")
    try:
        watcher = new_page()
        watcher.goto(f"{server.base_url}/watch")
        card = watcher.locator(f"article[data-session='{session_id}']")
        card.wait_for()
        assert "watched" in card.inner_text()
        watcher.wait_for_function(
            "id => document.querySelector(`article[data-session='${id}'] .status-line`)"
            ".textContent.includes('Take the spatula')",
            arg=session_id,
        )
        # The player restarts: the spectator sees the old episode end and a new one start.
        page.click("#reset")
        card.locator(".events li", has_text="episode started").wait_for()
        watcher.screenshot(path=artifacts / "watch.png")

        # A reload resumes the session from sessionStorage, in control again.
        page.reload()
        page.wait_for_selector("#connection[data-state=open]")
        page.wait_for_function("window.pancake.target !== null")
        assert page.evaluate("window.pancake.sessionId") == session_id
        assert page.is_hidden("#lobby")
        start = target(page)["position"]
        hold_until(page, ["KeyR"], lambda t: t["position"][2] >= start[2] + 0.05)
        hand_settles_at(server, session_id, target(page)["position"])

        # A dropped connection comes back by itself, still in control.
        seen = len(page.evaluate("window.pancake.statusLog"))
        page.evaluate("window.pancake.drop()")
        page.wait_for_function(
            "n => { const log = window.pancake.statusLog.slice(n);"
            " return log.includes('waiting') && log.at(-1) === 'open'; }",
            arg=seen,
        )
        start = target(page)["position"]
        hold_until(page, ["KeyS"], lambda t: t["position"][1] <= start[1] - 0.05)
        hand_settles_at(server, session_id, target(page)["position"])
        listed = httpx.get(f"{server.base_url}/api/sessions/{session_id}", timeout=TIMEOUT_S).json()
        assert listed["controlled"] is True

        # A drag on the control pad moves the hand in the plane: right and up the pad is +x and +y.
        start = target(page)["position"]
        box = page.locator("#pad").bounding_box()
        cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.mouse.move(cx - 40, cy + 20)
        page.mouse.down()
        page.mouse.move(cx + 40, cy - 20, steps=8)
        page.mouse.up()
        page.wait_for_function("x => window.pancake.target.position[0] > x + 0.03", arg=start[0])
        dragged = target(page)["position"]
        assert dragged[1] > start[1] + 0.015 and dragged[2] == start[2]
        hand_settles_at(server, session_id, dragged)

        # A gamepad, polled every animation frame: the left stick pushed forward moves away (+y).
        page.evaluate(
            "() => { const pad = {id: 'test pad', connected: true, axes: [0, -1, 0, 0],"
            " buttons: Array.from({length: 17}, () => ({value: 0, pressed: false}))};"
            " window.testPad = pad; navigator.getGamepads = () => [pad]; }"
        )
        page.wait_for_function("y => window.pancake.target.position[1] > y + 0.05", arg=dragged[1])
        page.evaluate("() => { window.testPad.axes[1] = 0; }")
        assert page.inner_text("#input-status") == "gamepad: test pad"
        hand_settles_at(server, session_id, target(page)["position"])
    finally:
        end_session(server, session_id, stored_token(page))
    # The ended session leaves the watch page.
    watcher.locator(f"article[data-session='{session_id}']").wait_for(state="detached")


def scripted_flip(style: str, seed: int, hold_s: float = HOLD_S) -> tuple[int, list[dict]]:
    """The kitchen seed and the commands (``pancake play`` command file form) of the scripted flip
    ``(style, seed)`` (as :func:`sim.players.session.scripted_commands` plays it), played closed-loop
    on a local kitchen after ``hold_s`` s of holding still at the start pose.

    The hold makes the replay independent of when the page starts it: the scene has come to rest by
    then (the pancake settles in its first second), as it has in the session by the time the page
    is up, so the player's plan fits both kitchens."""
    kitchen_seed, player_seed = episode_seeds(seed)
    cfg = default_config("flip")
    kitchen = Kitchen(cfg)
    try:
        state = kitchen.reset(kitchen_seed)
        hold = Command(tuple(state.hand_pos), tuple(state.hand_quat), 0.0)
        commands = [hold.to_dict()] * round(hold_s / cfg.command_dt)
        for _ in commands:
            state = kitchen.step(hold).state
        player = ScriptedPlayer(cfg, get_style(style), player_seed)
        while (command := player.act(state)) is not None:
            commands.append(command.to_dict())
            result = kitchen.step(command)
            state = result.state
            if result.done:
                break
    finally:
        kitchen.close()
    return kitchen_seed, commands


def test_an_alert_is_shown_when_a_failing_scripted_flip_is_played_through_the_page(
    server, new_page, artifacts
):
    style, seed = ALERTING_FLIP  # a failing flip that the default flip model alerts on early
    seed, commands = scripted_flip(style, seed)
    created = httpx.post(
        f"{server.base_url}/api/sessions",
        json={
            "nickname": f"scripted-{style}",
            "consent": False,
            "device": "replay",
            "phase": "flip",
            "seed": seed,
        },
        timeout=TIMEOUT_S,
    ).json()
    page = new_page()
    try:
        # The page takes the session over from sessionStorage, as after a reload.
        page.goto(f"{server.base_url}/")
        page.evaluate(
            "s => sessionStorage.setItem('pancake.session', JSON.stringify(s))",
            {**created, "nickname": f"scripted-{style}", "device": "replay", "phase": "flip"},
        )
        page.reload()
        page.wait_for_function(
            "window.pancake.state !== null && window.pancake.target !== null", timeout=90_000
        )
        page.evaluate("commands => { window.replayed = window.pancake.replay(commands); }", commands)
        banner = page.locator("#alert-banner")
        banner.wait_for(state="visible", timeout=TIMEOUT_S * 1000)  # while the flip goes on
        text = banner.inner_text()
        assert re.search(r"flip predicted to fail at \d+\.\d s \(score \S+ > \S+\) · \d\d:\d\d:\d\d", text), (
            text
        )
        alerts = page.locator("#alerts li")
        assert alerts.count() >= 1 and "flip predicted to fail" in alerts.first.inner_text()
        page.screenshot(path=artifacts / "alert.png")
    finally:
        end_session(server, created["session_id"], created["token"])
