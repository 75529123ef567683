"""Fluid tests run on the real Taichi CPU backend, initialised once per process."""

import pytest

import fluid


@pytest.fixture(scope="session", autouse=True)
def _backend():
    fluid.init_backend("cpu")
