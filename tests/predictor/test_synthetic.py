"""The synthetic episodes are reproducible from their seed, ids included."""

from __future__ import annotations

from predictor.synthetic import make_dataset


def test_a_seed_reproduces_the_episodes_and_their_ids():
    first, again = (make_dataset("pour", 4, 3, n_styles=2, seed=5) for _ in range(2))
    assert [e.meta.episode_id for e in first] == [e.meta.episode_id for e in again]
    assert len({e.meta.episode_id for e in first}) == len(first)
    for a, b in zip(first, again, strict=True):
        assert a.frames.equals(b.frames) and a.events == b.events
    # other arguments or another phase: other ids, so such sets can share a store
    others = (
        make_dataset("pour", 4, 3, n_styles=2, seed=6),
        make_dataset("pour", 5, 3, n_styles=2, seed=5),
        make_dataset("flip", 4, 3, n_styles=2, seed=5),
        make_dataset("pour", 4, 3, n_styles=2, seed=5, dataset="other"),
    )
    ids = {e.meta.episode_id for e in first}
    for other in others:
        assert not ids & {e.meta.episode_id for e in other}
    # and another seed draws another trajectory
    assert not first[0].frames.column("hand_pos").equals(others[0][0].frames.column("hand_pos"))
