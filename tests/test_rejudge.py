"""``pancake episodes rejudge``: recorded episodes replayed on a fresh kitchen and judged again."""

from __future__ import annotations

import numpy as np
import pytest
from factories import make_events, make_frames, make_meta

from server.cli import main
from server.rejudge import Rejudged, first_divergence, offsets, summary_lines
from server.store import EpisodeWriter, Store
from sim.episode import EpisodeStatus, Event, EventKind
from sim.players.session import play_scripted_episode


@pytest.fixture(scope="module")
def recorded_flip(tmp_path_factory):
    """A data directory whose store holds one scripted flip and one aborted episode; the flip's id
    and recorded result."""
    data = tmp_path_factory.mktemp("rejudge") / "data"
    store = Store.open(f"sqlite:///{data / 'pancake.sqlite3'}")
    meta, (result,) = play_scripted_episode(EpisodeWriter(store), "flip", "steady", seed=11)
    aborted = EpisodeWriter(store)
    aborted.begin(make_meta(player="ann"))
    aborted.append_frames(make_frames(60))
    aborted.append_events(make_events(60))
    aborted.finish(EpisodeStatus.ABORTED, [])
    store.close()
    return data, meta.episode_id, f"flip:{result.failure.value if result.failure else result.outcome.value}"


@pytest.fixture
def flip_store(recorded_flip, monkeypatch):
    """The recorded flip's store, selected through PANCAKE_DATA_DIR as a user would."""
    data, episode_id, recorded = recorded_flip
    monkeypatch.setenv("PANCAKE_DATA_DIR", str(data))
    monkeypatch.delenv("PANCAKE_DATABASE_URL", raising=False)
    return episode_id, recorded


def _rows(out: str) -> dict[str, list[str]]:
    """The per-episode lines of the command's output, by episode id."""
    return {line.split()[0]: line.split() for line in out.splitlines() if len(line.split()) >= 4}


def test_an_unchanged_replay_judges_the_episode_as_recorded(flip_store, capsys):
    episode_id, recorded = flip_store
    assert main(["episodes", "rejudge", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "left out 1 episode(s) that are not complete" in out
    row = _rows(out)[episode_id]
    # the kitchen is deterministic: the recorded commands (their quaternions normalised again, which
    # can move a last bit) move the hand along the recorded path to well under a micrometre
    # and its events come at the same frames as the recorded ones: they never diverge
    assert row[2:7] == ["0.000", "0.000", "-", recorded, recorded]
    assert "0 of 1 episode(s) judged differently (0.0%)" in out


def test_an_offset_reaches_the_physics(flip_store, capsys):
    # 30 cm is a hand that never reaches the spatula: the physics must judge another result,
    # which shows the offset is applied to the commands the kitchen plays
    episode_id, recorded = flip_store
    assert main(["episodes", "rejudge", episode_id, "--offset-mm", "300"]) == 0
    out = capsys.readouterr().out
    row = _rows(out)[episode_id]
    assert row[5] == recorded and row[6] != recorded and row[-1] == "(changed)"
    # the hand no longer follows its recorded path shifted by 30 cm: it pushes against the scene,
    # and its events diverge from the recorded ones (a clamped target, a grasp elsewhere or never)
    assert float(row[2]) > 1.0
    assert row[4] != "-" and float(row[4]) >= 0.0
    assert float(row[3]) <= float(row[2])
    assert "1 of 1 episode(s) judged differently (100.0%)" in out
    assert f"| {recorded} | {row[6]} | 1 |" in out


@pytest.mark.parametrize(
    "argv", [["--offset-mm", "-1"], ["--offset-mm", "nan"], ["--every", "0"], ["--workers", "0"]]
)
def test_bad_arguments_are_refused_with_an_error(flip_store, capsys, argv):
    assert main(["episodes", "rejudge", *argv]) == 1
    assert capsys.readouterr().err.startswith("error: ")


def test_an_unknown_episode_is_an_error(flip_store, capsys):
    assert main(["episodes", "rejudge", "no-such-episode"]) == 1
    assert "no-such-episode" in capsys.readouterr().err


def test_an_episode_without_commands_is_an_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PANCAKE_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.delenv("PANCAKE_DATABASE_URL", raising=False)
    store = Store.open(f"sqlite:///{tmp_path / 'data' / 'pancake.sqlite3'}")
    writer = EpisodeWriter(store)
    writer.begin(make_meta(player="ann"))
    writer.append_frames(make_frames(1))
    writer.finish(EpisodeStatus.COMPLETE, [])
    store.close()
    assert main(["episodes", "rejudge"]) == 1
    assert "has no commands to replay" in capsys.readouterr().err


def test_offsets_have_the_length_asked_for_and_depend_only_on_the_seed_and_the_place():
    many = np.array(offsets(50, 1e-4, seed=3))
    assert np.allclose(np.linalg.norm(many, axis=1), 1e-4)
    assert np.array_equal(np.array(offsets(5, 1e-4, seed=3)), many[:5])
    assert not np.array_equal(np.array(offsets(5, 1e-4, seed=4)), many[:5])
    # directions spread over the sphere: their mean is far shorter than any one of them
    assert np.linalg.norm(many.mean(axis=0)) < 0.5e-4
    assert np.array(offsets(3, 0.0, seed=0)).tolist() == [[0.0, 0.0, 0.0]] * 3


def test_the_summary_counts_changes_by_recorded_result():
    def r(recorded, replayed):
        if recorded == replayed:
            return Rejudged("e", "p", recorded, replayed, (0.0, 0.0, 0.0), 1e-4, 1e-4, None)
        return Rejudged("e", "p", recorded, replayed, (0.0, 0.0, 0.0), 3e-4, 2e-5, 1.5)

    lines = summary_lines(
        [r("pour:ok", "pour:ok"), r("pour:ok", "pour:spilled"), r("pour:too_much", "pour:ok")]
    )
    assert lines[0] == "2 of 3 episode(s) judged differently (66.7%)"
    assert lines[1] == "hand path's deviation from the recorded one, mm (all): median 0.300, largest 0.300"
    assert lines[2] == (
        "hand path's deviation from the recorded one until the events diverged, mm (all): "
        "median 0.020, largest 0.100"
    )
    assert (
        lines[3] == "hand path's deviation from the recorded one, mm (changed): median 0.300, largest 0.300"
    )
    assert lines[4] == (
        "hand path's deviation from the recorded one until the events diverged, mm (changed): "
        "median 0.020, largest 0.020"
    )
    assert "| pour:ok | 2 | 1 (50.0%) |" in lines
    assert "| pour:too_much | 1 | 1 (100.0%) |" in lines
    assert "| pour:ok | pour:spilled | 1 |" in lines


def test_the_events_diverge_at_the_first_kind_or_frame_that_differs():
    def ev(kind, frame):
        return Event(kind, frame / 60.0, frame, {"n": frame})

    recorded = [
        ev(EventKind.CUP_GRASPED, 10),
        ev(EventKind.POUR_STARTED, 90),
        ev(EventKind.CUP_RELEASED, 300),
    ]
    # event data may differ (particle counts); kinds and frames agree
    same = [Event(e.kind, e.t, e.frame_index, {"n": -1}) for e in recorded]
    assert first_divergence(recorded, same) is None
    # a pour that starts a frame sooner diverges there, whichever list has it
    sooner = [recorded[0], ev(EventKind.POUR_STARTED, 89), recorded[2]]
    assert first_divergence(recorded, sooner) == sooner[1]
    assert first_divergence(sooner, recorded) == sooner[1]
    # another kind at the same frame
    spill = [recorded[0], ev(EventKind.BATTER_SPILLED, 90), recorded[2]]
    assert first_divergence(recorded, spill).frame_index == 90
    # one list goes on where the other ended
    assert first_divergence(recorded[:2], recorded) == recorded[2]
    assert first_divergence(recorded, recorded[:1]) == recorded[1]
    assert first_divergence([], []) is None
