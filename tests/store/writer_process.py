"""A separate process that records one episode into a store (used by the durability tests).

Usage: python writer_process.py URL EPISODE_ID N_FRAMES FRAMES_PER_SECOND FLUSH_S [READY_FILE]

Writes ``N_FRAMES`` frames at ``FRAMES_PER_SECOND`` wall-clock rate through an
:class:`~server.store.EpisodeWriter` (flush every FLUSH_S seconds), touching READY_FILE after each flush
with the number of frames flushed so far, then finishes the episode as complete.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from factories import make_events, make_frame, make_meta

from server.store import EpisodeWriter, Store
from sim.episode import EpisodeStatus, Outcome, Phase, PhaseResult


def main() -> None:
    url, episode_id, n_frames, rate = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
    flush_s = float(sys.argv[5])
    ready = Path(sys.argv[6]) if len(sys.argv) > 6 else None
    store = Store.open(url, recover=False)
    writer = EpisodeWriter(store, flush_interval_s=flush_s)
    writer.begin(make_meta(episode_id=episode_id, player=f"writer-{episode_id[:6]}"))
    writer.append_events(make_events(n_frames)[:1])
    last_flushed = 0
    for i in range(n_frames):
        writer.append_frames([make_frame(i)])
        flushed = store.summary(episode_id).n_frames if ready else 0
        if ready and flushed != last_flushed:
            last_flushed = flushed
            ready.write_text(str(flushed))
        if rate > 0:
            time.sleep(1.0 / rate)
    writer.append_events(make_events(n_frames)[1:])
    writer.finish(EpisodeStatus.COMPLETE, [PhaseResult(Phase.POUR, Outcome.OK)])


if __name__ == "__main__":
    main()
