"""The default models shipped with the package, and how they are made.

The game's server loads ``settings.model_dir`` first, then the packaged default of the segment
(:func:`default_model_path`): ``predictor/models/<segment>.npz``, a model file of
:mod:`predictor.persistence` (plain arrays, no pickle) whose model card names its training episodes,
metrics and software versions. Each default is made, from the repository root, by its entry of
:data:`DEFAULT_MODEL_COMMANDS` (the episodes are fully determined by the dataset seed, so the same
commands give the same episodes and the same model).

:data:`ALERTING_FLIP` names a scripted flip, ``(style, seed)`` for
:func:`sim.players.session.play_scripted_episode`, that the physics judges as a failure (the pancake
leaves the griddle) and that the default flip model alerts on *before* it does, frame by frame
through :meth:`predictor.online.DetectorSpec.new_session`: a deterministic failing flip for the
server's tests. ``tests/predictor/test_default_model.py`` asserts exactly that on the packaged
model, so a retrained model (or changed physics) that loses it is caught.
"""

from __future__ import annotations

from pathlib import Path

SEGMENTS = ("pour", "flip")
"""The segment kinds a model is trained for (one model each)."""

DEFAULT_MODEL_COMMANDS = {
    "pour": (
        "pancake generate --phase pour --seed 1 --dataset pour-large --episodes 320 --workers 2",
        "pancake generate --phase pour --seed 2 --dataset pour-seed2 --episodes 320 --workers 2",
        "pancake generate --phase pour --seed 3 --dataset pour-seed3 --episodes 320 --workers 2",
        "pancake train --dataset pour-large,pour-seed2,pour-seed3 --phase pour --frame-stride 2 "
        "--elapsed-time --onset-window=-1,6 --max-states 0 --detectors forest --vote soft --no-time-prior "
        "--false-alarm-budget 0.1 --out predictor/models/pour.npz",
    ),
    "flip": (
        "pancake generate --phase flip --seed 4 --dataset flip-960 --episodes 960 --workers 2",
        "pancake train --dataset flip-960 --phase flip --frame-stride 2 --out predictor/models/flip.npz",
    ),
}
"""Per segment, the command sequence that makes ``predictor/models/<segment>.npz`` (run from the repository
root). The pour's model has the elapsed-time feature (:class:`predictor.training.OutcomePredictor`'s
``elapsed_time``; on the pour set's grouped cross-validation it did better than the defaults, on the flip
set's it did not), and its detector is a forest on the onset window alone (``onset_window``, ``max_states=0``,
``detector_kinds=("forest",)``): trained on the failures' frames from 1 s before the cup starts to pour to
6 s after (up to the failure event: past nearly every pour's failure) against every success frame, it votes
with its failure probability at every frame, without the time prior, against the threshold that alarms on
at most 10 % of the successes in inner CV. Under the grouped split (``pancake evaluate`` with the same
options, 958 pours, each of the 4 styles held out in turn) its accuracy is 83.6 %, 3.2 points below the
oracle's (86.8 %) at the same 10.8 % false alarms; it catches 77.8 % of the failures at a median lead of
1.38 s before the failure event. The HMM states' detectors (``--selection auc --elapsed-time`` and the same
budget, the model before the window) were at 83.2 %, alarming on 14.3 % at 0.87 s; the window ending 0.25 s
after the start, with tree, naive Bayes and forest, at 78.1 %, alarming on 9.2 % at 1.18 s, catching 40 %
of the pours held too long (68 % now). The three kinds on the 6 s window (the same command without
``--detectors forest``) had the same accuracy (83.6 %: 10.4 % false alarms, 77.4 % caught) at a median lead
of 1.14 s, and their false alarms spread more between the held-out styles (4.8-14.9 % against 9.7-12.3 %).
The 10.8 % is just over the 10 % goal: the threshold chosen on three styles does not hold exactly on the
fourth. Both models learn from more episodes than one 320-episode set holds, which did better in grouped
cross-validation. The pour's learns
from three such sets pooled (about half an hour each to generate with two workers). On the same test folds,
the third set took the grouped false alarms from 25 % to 18 %; a fourth (seed 4) changed them by less than
a point and lowered the accuracy by 1.5 points. The flip's learns from 960 episodes (a flip episode costs a
tenth of a pour's). On the 960 flips Weka's J48 no longer beats the scikit-learn tree, as it did on
320-episode sets."""

ALERTING_FLIP = ("clumsy", 644602188)
"""``(style, seed)`` of a scripted flip that fails and that the default flip model alerts on before the
pancake leaves the griddle (see the module docstring)."""


def packaged_model_file(segment: str) -> Path:
    """Where the package keeps the default model of ``segment`` (``pour`` or ``flip``), whether or not
    it ships one: ``predictor/models/<segment>.npz``."""
    if segment not in SEGMENTS:
        raise ValueError(f"segment: must be one of {SEGMENTS}, got {segment!r}")
    return Path(__file__).parent / "models" / f"{segment}.npz"


def default_model_path(segment: str) -> Path | None:
    """The default model of ``segment`` shipped with the package, or None when it ships none."""
    path = packaged_model_file(segment)
    return path if path.is_file() else None
