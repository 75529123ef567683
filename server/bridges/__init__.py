"""Device bridges: programs on the player's machine that drive a game session over its WebSocket.

``hydra`` reads a Razer Hydra (hidraw), ``generic`` takes JSON poses from any tracker, ``replay``
plays a recorded episode; all share one client (:mod:`server.bridges.client`).
"""

from server.bridges.calibration import Calibration
from server.bridges.client import (
    BridgeClient,
    ClientConfig,
    ClientStats,
    InputSlot,
    PoseSample,
    SessionGone,
    run_bridge,
)
from server.bridges.errors import BridgeError
from server.bridges.filters import OneEuroConfig, OneEuroFilter, OneEuroQuaternionFilter
from server.bridges.hydra import HydraOptions, HydraReader, HydraTracker
from server.bridges.hydra_report import HydraReport, decode_report

__all__ = [
    "BridgeClient",
    "BridgeError",
    "Calibration",
    "ClientConfig",
    "ClientStats",
    "HydraOptions",
    "HydraReader",
    "HydraReport",
    "HydraTracker",
    "InputSlot",
    "OneEuroConfig",
    "OneEuroFilter",
    "OneEuroQuaternionFilter",
    "PoseSample",
    "SessionGone",
    "decode_report",
    "run_bridge",
]
