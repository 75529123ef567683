"""Per-frame cost of the whole online detector (features, standardisation, all detectors, eq. 10)
against the same computation through sklearn's per-call ``predict`` on one row.

Run: ``python benchmarks/predictor_online.py`` (trains on a synthetic flip set first, ~10 s).
Goal: <= 50 microseconds per frame.
"""

from __future__ import annotations

import time

from scipy.stats import norm

from predictor import OutcomePredictor, extract_segments
from predictor.features import CausalFeatureFilter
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

    detector = spec.new_session()
    for p, e in frames[:200]:
        detector.push(p, e)
    best = float("inf")
    for _ in range(5):
        detector.reset()
        start = time.perf_counter()
        for p, e in frames:
            detector.push(p, e)
        best = min(best, (time.perf_counter() - start) / len(frames))
    fast_us = best * 1e6

    # the same per-frame work through sklearn, one row per call
    filt = CausalFeatureFilter(spec.rate_hz, spec.window, spec.polyorder)
    n_slow = 150
    start = time.perf_counter()
    for t, (p, e) in enumerate(frames[:n_slow], start=1):
        x = ((filt.push(p, e) - model.scaler_.mean_) / model.scaler_.scale_)[None, :]
        score = 0.0
        for (_, _, est), acc, mu in zip(model.detectors_, model.acc_, model.mu_, strict=True):
            score += acc * est.predict(x)[0] * norm.pdf(t, mu, model.sigma_)
    slow_us = (time.perf_counter() - start) / n_slow * 1e6
    print(f"online detector: {fast_us:.1f} us/frame (goal <= 50 us) over {len(frames)} frames")
    print(f"sklearn per call: {slow_us:.0f} us/frame; ratio sklearn/fast = {slow_us / fast_us:.0f}x")


if __name__ == "__main__":
    main()
