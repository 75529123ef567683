"""Per-frame cost of the whole online detector (features, standardisation, all detectors, eq. 10)
against the same computation through sklearn's per-call ``predict`` on one row.

Run: ``python benchmarks/predictor_online.py`` (trains on a synthetic flip set first, ~10 s).
Goal: <= 50 microseconds per frame. The packaged default models (``predictor/models/flip.npz`` and
``pour.npz``, trained on scripted episodes; the pour's with the elapsed-time feature) are timed on
synthetic frames of their phase. Times are this process's CPU time
(``time.process_time``), so a machine shared with other jobs does not count their share.
"""

from __future__ import annotations

import time

from scipy.stats import norm

from predictor import OutcomePredictor, default_model_path, extract_segments, load_detector
from predictor.features import CausalFeatureFilter
from predictor.online import ONSET_STATE
from predictor.synthetic import make_dataset


def main() -> None:
    segments = extract_segments(make_dataset("flip", 30, 20, n_styles=4, seed=0), "flip")
    model = OutcomePredictor(cv_splits=3, random_state=0).fit(segments)
    spec = model.to_spec()
    kinds = ", ".join(f"{k}@{s + 1}" for s, k, _ in model.detectors_)
    print(
        f"detectors: {kinds}; forests of {model.forest_n_estimators} trees, depth <= {model.forest_max_depth}"
    )
    frames = [(p, e) for seg in segments[:10] for p, e in zip(seg.pos, seg.euler, strict=True)]

    fast_us = per_frame_us(spec, frames)

    # the same per-frame work through sklearn, one row per call
    filt = CausalFeatureFilter(spec.rate_hz, spec.window, spec.polyorder)
    n_slow = 150
    start = time.process_time()
    for t, (p, e) in enumerate(frames[:n_slow], start=1):
        x = ((filt.push(p, e) - model.scaler_.mean_) / model.scaler_.scale_)[None, :]
        score = 0.0
        for (_, _, est), acc, mu in zip(model.detectors_, model.acc_, model.mu_, strict=True):
            score += acc * est.predict(x)[0] * norm.pdf(t, mu, model.sigma_)
    slow_us = (time.process_time() - start) / n_slow * 1e6
    print(f"online detector: {fast_us:.1f} us/frame (goal <= 50 us) over {len(frames)} frames")
    print(f"sklearn per call: {slow_us:.0f} us/frame; ratio sklearn/fast = {slow_us / fast_us:.0f}x")
    for phase in ("flip", "pour"):
        packaged = default_model_path(phase)
        if packaged is None:
            continue
        default = load_detector(packaged)
        kinds = ", ".join(
            f"{k}@{'onset' if s == ONSET_STATE else s + 1}"
            for k, s in zip(default.kinds, default.states, strict=True)
        )
        extra = " + elapsed time" if default.elapsed_time else ""
        phase_frames = [
            (p, e)
            for seg in extract_segments(make_dataset(phase, 6, 4, n_styles=2, seed=1), phase)
            for p, e in zip(seg.pos, seg.euler, strict=True)
        ]
        default_us = per_frame_us(default, phase_frames)
        print(
            f"packaged default {phase} model ({kinds}; {default.mean.shape[0]} features{extra}): "
            f"{default_us:.1f} us/frame (goal <= 50 us) over {len(phase_frames)} synthetic {phase} frames; "
            f"ratio to the synthetic model = {default_us / fast_us:.2f}"
        )


def per_frame_us(spec, frames) -> float:
    """Best of 5 passes over ``frames`` of the online detector's cost per frame, in microseconds."""
    detector = spec.new_session()
    for p, e in frames[:200]:
        detector.push(p, e)
    best = float("inf")
    for _ in range(5):
        detector.reset()
        start = time.process_time()
        for p, e in frames:
            detector.push(p, e)
        best = min(best, (time.process_time() - start) / len(frames))
    return best * 1e6


if __name__ == "__main__":
    main()
