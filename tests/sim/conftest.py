"""Shared fixtures of the kitchen tests: one flip-phase kitchen per test module (pybullet DIRECT)."""

from __future__ import annotations

import pytest

from sim.config import KitchenConfig, PhaseSelect
from sim.kitchen import Kitchen


@pytest.fixture(scope="module")
def flip_kitchen():
    """A flip-only kitchen (no fluid); tests reset it with their own seed."""
    kitchen = Kitchen(KitchenConfig(phase=PhaseSelect.FLIP))
    yield kitchen
    kitchen.close()
