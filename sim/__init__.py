"""The PyBullet kitchen: scene, hand, controller, tools, events, outcome, recorder.

``Kitchen(config).reset(seed)`` then ``step(Command(...))``; :class:`Recorder` wraps a kitchen and
writes its episode to an ``EpisodeSink``. The fluid (taichi) is only loaded by kitchens that pour.

The public names are imported lazily, so ``import sim.episode`` (the predictor, the server's store)
never loads pybullet.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "PHYSICS_DT": "sim.config",
    "GripPolicy": "sim.config",
    "KitchenConfig": "sim.config",
    "PhaseSelect": "sim.config",
    "default_config": "sim.config",
    "Command": "sim.kitchen",
    "Kitchen": "sim.kitchen",
    "KitchenState": "sim.kitchen",
    "StepResult": "sim.kitchen",
    "Recorder": "sim.recorder",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'sim' has no attribute {name!r}")
