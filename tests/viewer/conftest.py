"""Fixtures of the viewer tests: a flip kitchen (pybullet DIRECT) and a real SessionViewer around it."""

from __future__ import annotations

import pytest

from server.viewer import SessionViewer
from sim.config import default_config
from sim.kitchen import Kitchen


@pytest.fixture
def kitchen():
    """A flip-phase kitchen reset with seed 0."""
    k = Kitchen(default_config("flip"))
    k.reset(0)
    yield k
    k.close()


@pytest.fixture
def viewer(kitchen):
    """A SessionViewer of ``kitchen`` on a free loopback port."""
    v = SessionViewer(kitchen, chunk_segments=4)
    yield v
    v.close()
