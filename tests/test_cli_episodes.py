"""``pancake episodes``: list, show, export, import through the real entry point."""

from __future__ import annotations

import json

import pytest
from factories import make_events, make_frames, make_meta

from server.cli import main
from server.store import EpisodeWriter, Store
from sim.episode import EpisodeStatus, FailureKind, Outcome, Phase, PhaseResult


@pytest.fixture
def data_dir(tmp_path, monkeypatch):
    """An embedded store in a data directory, selected through PANCAKE_DATA_DIR as a user would."""
    monkeypatch.setenv("PANCAKE_DATA_DIR", str(tmp_path / "data"))
    monkeypatch.delenv("PANCAKE_DATABASE_URL", raising=False)
    store = Store.open(f"sqlite:///{tmp_path / 'data' / 'pancake.sqlite3'}")
    for player, results in (
        ("ann", [PhaseResult(Phase.POUR, Outcome.OK)]),
        ("bob", [PhaseResult(Phase.FLIP, Outcome.FAILED, FailureKind.PUSHED_OFF)]),
    ):
        writer = EpisodeWriter(store)
        writer.begin(make_meta(player=player))
        writer.append_frames(make_frames(60))
        writer.append_events(make_events(60))
        writer.finish(EpisodeStatus.COMPLETE, results)
    store.close()
    return tmp_path / "data"


def _listed(capsys, *args) -> list[dict]:
    assert main(["episodes", "list", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_list_filters_and_show(data_dir, capsys):
    assert [e["player"] for e in _listed(capsys)] == ["ann", "bob"]
    failed = _listed(capsys, "--outcome", "failed")
    assert [e["player"] for e in failed] == ["bob"]
    assert _listed(capsys, "--player", "ann")[0]["outcome"] == "ok"
    assert _listed(capsys, "--since", "2999-01-01") == []
    assert main(["episodes", "list"]) == 0
    assert "2 episode(s)" in capsys.readouterr().out
    assert main(["episodes", "show", failed[0]["episode_id"]]) == 0
    shown = capsys.readouterr().out
    assert "flip" in shown and "cup_grasped" in shown and "pushed_off" in shown


def test_export_import_round_trip_through_the_cli(data_dir, tmp_path, capsys, monkeypatch):
    out = tmp_path / "all.parquet"
    assert main(["episodes", "export", "--out", str(out)]) == 0
    assert "wrote 2 episode(s), 120 frames" in capsys.readouterr().out
    assert (
        main(["episodes", "export", "--format", "lerobot", "--outcome", "ok", "--out", str(tmp_path / "lr")])
        == 0
    )
    assert (tmp_path / "lr" / "meta" / "info.json").is_file()
    capsys.readouterr()
    monkeypatch.setenv("PANCAKE_DATA_DIR", str(tmp_path / "fresh"))
    assert main(["episodes", "import", str(out)]) == 0
    assert "imported 2 episode(s)" in capsys.readouterr().out
    assert len(_listed(capsys)) == 2


def test_errors_exit_non_zero_with_a_clear_message(data_dir, tmp_path, capsys):
    assert main(["episodes", "show", "no-such-episode"]) == 1
    assert "error: no episode 'no-such-episode'" in capsys.readouterr().err
    assert main(["episodes", "export", "no-such-episode", "--out", str(tmp_path / "x.parquet")]) == 1
    assert "no episode" in capsys.readouterr().err
    assert not (tmp_path / "x.parquet").exists()
    assert main(["episodes", "import", str(tmp_path / "missing.parquet")]) == 1
    assert "no such file" in capsys.readouterr().err
    assert main(["episodes", "--store", "postgresql://x:y@127.0.0.1:1/db", "list"]) == 1
    assert "cannot open the store" in capsys.readouterr().err
    with pytest.raises(SystemExit) as usage:
        main(["episodes", "list", "--since", "yesterday"])
    assert usage.value.code == 2
