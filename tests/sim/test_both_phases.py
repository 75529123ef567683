"""A whole game, pour then flip, by a scripted player on the real engines (pybullet + the SPH batter).

The player only moves the hand; the pancake it flips is the one its own pour made on the griddle,
and both phases are judged by the physics. Slow: about half a minute of wall time.
"""

from __future__ import annotations

import pytest

from sim.episode import EventKind, FailureKind, MemorySink, Outcome, Phase
from sim.players.session import play_scripted_episode

fluid = pytest.importorskip("fluid")
if not hasattr(fluid, "FluidWorld"):
    pytest.skip("fluid/ (the SPH solver, issue 3) has not landed", allow_module_level=True)

pytestmark = pytest.mark.slow

STYLE, SEED = "careful", 3  # a careful player's low, centred pour: the physics forms a pancake


@pytest.fixture(scope="module")
def game():
    sink = MemorySink()
    meta, results = play_scripted_episode(sink, "both", STYLE, SEED)
    return sink, meta, {r.phase: r for r in results}


def _kinds(sink: MemorySink) -> list[EventKind]:
    return [e.kind for e in sink.events]


def test_the_pour_makes_the_pancake_that_is_then_flipped(game):
    sink, _, results = game
    assert set(results) == {Phase.POUR, Phase.FLIP}
    assert results[Phase.POUR].outcome is Outcome.OK, results[Phase.POUR]
    kinds = _kinds(sink)
    for kind in (EventKind.CUP_GRASPED, EventKind.POUR_STARTED, EventKind.PANCAKE_FORMED):
        assert kind in kinds, kind
    formed = next(e for e in sink.events if e.kind is EventKind.PANCAKE_FORMED)
    assert formed.data["blobs"] == 1 and not formed.data["over_edge"]
    # the flip is played on that pancake, after it formed and after the cup was let go
    assert (
        kinds.index(EventKind.PANCAKE_FORMED)
        < kinds.index(EventKind.SPATULA_GRASPED)
        < kinds.index(EventKind.BLADE_UNDER_PANCAKE)
    )
    assert kinds.index(EventKind.CUP_RELEASED) < kinds.index(EventKind.SPATULA_GRASPED)


def test_the_flip_is_judged_from_what_the_pancake_did(game):
    sink, _, results = game
    flip = results[Phase.FLIP]
    kinds = set(_kinds(sink))
    lifted, off = EventKind.PANCAKE_LIFTED in kinds, EventKind.PANCAKE_OFF_GRIDDLE in kinds
    if flip.outcome is Outcome.OK:
        assert lifted and EventKind.PANCAKE_TURNED in kinds and not off
        return
    assert flip.failure is not None, flip
    # whatever went wrong, the judgement is what the pancake's events say happened
    expected = {
        FailureKind.FELL_OFF: lambda: lifted and off,
        FailureKind.PUSHED_OFF: lambda: off and not lifted,
        FailureKind.NOT_TURNED: lambda: not off,
        FailureKind.SPATULA_DROPPED: lambda: EventKind.SPATULA_RELEASED in kinds,
    }
    assert flip.failure in expected and expected[flip.failure](), (flip, sorted(k.value for k in kinds))


def test_the_game_is_recorded_at_a_constant_frame_rate(game):
    sink, meta, _ = game
    assert meta.player == f"scripted-{STYLE}" and meta.scene_config["phase"] == "both"
    frames = sink.frames
    assert [f.frame_index for f in frames] == list(range(len(frames)))
    t0 = frames[0].t
    assert max(abs(f.t - t0 - f.frame_index / meta.frame_rate_hz) for f in frames) < 1e-6
    assert sink.events[-1].kind is EventKind.EPISODE_ENDED
