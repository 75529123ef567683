"""The one error type of the bridges: a problem the player can fix, reported without a traceback."""

from __future__ import annotations


class BridgeError(Exception):
    """A device, file or server problem with a message that says what to do about it."""
