"""Fixtures of the viewer tests: a flip kitchen (pybullet DIRECT), a real SessionViewer around it, and
the viewer router on a real uvicorn."""

from __future__ import annotations

import pytest
from proxy_app import serve, viewer_app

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


@pytest.fixture(scope="module")
def app_server():
    """(``host:port``, sessions) of an app with the viewer router on uvicorn at a free loopback port."""
    app = viewer_app()
    with serve(app) as base:
        yield base, app.state.sessions


@pytest.fixture
def session(app_server, viewer):
    """(``host:port``, session id) of a session whose viewer is ``viewer``."""
    base, sessions = app_server
    sessions.ports["s1"] = viewer.port
    yield base, "s1"
    del sessions.ports["s1"]
