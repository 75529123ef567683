"""Synthetic datasets and a fitted predictor shared by the predictor tests (seeded)."""

from __future__ import annotations

import pytest

from predictor.segmentation import extract_segments
from predictor.synthetic import make_dataset
from predictor.training import OutcomePredictor

DATA_SEED = 11
SMALL_PARAMS = {
    "cv_splits": 3,
    "detector_kinds": ("tree", "nb", "forest"),
    "forest_n_estimators": 5,
    "forest_max_depth": 6,
    "sigma_factors": (0.5, 1.0),
    "random_state": 0,
}


@pytest.fixture(scope="session")
def flip_episodes():
    print(f"flip dataset seed {DATA_SEED}")
    return make_dataset("flip", n_ok=18, n_failed=12, n_styles=3, seed=DATA_SEED)


@pytest.fixture(scope="session")
def flip_segments(flip_episodes):
    return extract_segments(flip_episodes, "flip")


@pytest.fixture(scope="session")
def fitted(flip_segments):
    return OutcomePredictor(**SMALL_PARAMS).fit(flip_segments)
