"""Per-state separability of failures from successes: the automatic replacement of the Fig. 4 look.

For state ``s`` and feature ``d`` let ``A_sd`` be the area under the ROC curve of feature ``d``
between the failure frames and the success frames that Viterbi aligned to ``s``, every frame
weighted by ``1 / (frames its segment has in s)`` so that every segment counts once (long or
stalled segments do not dominate). The separability of ``(s, d)`` is ``|2 A_sd - 1|``: 0 when the
two classes are distributed alike along ``d``, 1 when a single threshold on ``d`` splits them. A
state's score is its best feature's separability; a state that one class never visits scores 0.

:func:`choose_states` then takes the best-scoring non-absorbing states (the paper picks "early
states with high scattering"), at most ``max_states`` of those scoring at least ``min_score``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.metrics import roc_auc_score


@dataclass(frozen=True)
class Separability:
    """Per-state scores ``(n_states,)`` in [0, 1], per-(state, feature) separabilities ``(n_states,
    n_features)``, each state's best feature index, and the segments of each class in each state."""

    scores: np.ndarray
    per_feature: np.ndarray
    best_feature: np.ndarray
    n_failed_segments: np.ndarray
    n_ok_segments: np.ndarray


def state_separability(
    features: Sequence[np.ndarray], states: Sequence[np.ndarray], failed: Sequence[bool], n_states: int
) -> Separability:
    """Separability of each state (see the module docstring).

    ``features``: per segment ``(n_i, n_features)``; ``states``: per segment Viterbi states ``(n_i,)``;
    ``failed``: per segment label.
    """
    if not (len(features) == len(states) == len(failed)):
        raise ValueError(
            f"features, states and failed must have one entry per segment, got {len(features)}, "
            f"{len(states)} and {len(failed)}"
        )
    n_features = features[0].shape[1]
    per_feature = np.zeros((n_states, n_features))
    n_fail = np.zeros(n_states, dtype=np.int64)
    n_ok = np.zeros(n_states, dtype=np.int64)
    for s in range(n_states):
        xs, ys, ws = [], [], []
        for f, st, bad in zip(features, states, failed, strict=True):
            mask = st == s
            k = int(mask.sum())
            if k == 0:
                continue
            xs.append(f[mask])
            ys.append(np.full(k, int(bad)))
            ws.append(np.full(k, 1.0 / k))
            if bad:
                n_fail[s] += 1
            else:
                n_ok[s] += 1
        if n_fail[s] == 0 or n_ok[s] == 0:
            continue
        x, y, w = np.concatenate(xs), np.concatenate(ys), np.concatenate(ws)
        for d in range(n_features):
            per_feature[s, d] = abs(2.0 * roc_auc_score(y, x[:, d], sample_weight=w) - 1.0)
    return Separability(
        scores=per_feature.max(axis=1),
        per_feature=per_feature,
        best_feature=per_feature.argmax(axis=1),
        n_failed_segments=n_fail,
        n_ok_segments=n_ok,
    )


def choose_states(scores: np.ndarray, max_states: int = 3, min_score: float = 0.3) -> tuple[int, ...]:
    """States for detectors: the ``max_states`` best-scoring states scoring ``>= min_score`` among all
    but the absorbing last one; the single best of them when none reaches ``min_score``. Sorted."""
    scores = np.asarray(scores, dtype=np.float64)
    if scores.ndim != 1 or scores.size < 2:
        raise ValueError(f"scores: expected one score per state for >= 2 states, got shape {scores.shape}")
    if max_states < 1:
        raise ValueError(f"max_states: must be >= 1, got {max_states}")
    candidates = scores[:-1]
    order = np.argsort(-candidates, kind="stable")
    chosen = [int(s) for s in order[:max_states] if candidates[s] >= min_score]
    if not chosen:
        chosen = [int(order[0])]
    return tuple(sorted(chosen))
