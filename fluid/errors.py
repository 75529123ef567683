"""Typed errors of the fluid solver."""

from __future__ import annotations


class NonFiniteStateError(FloatingPointError):
    """A step produced a non-finite position, velocity or density.

    Attributes:
        step: index of the ``FluidWorld.step`` call (0-based) that failed.
        substep: index of the substep within that call.
        particle: index of the first particle found non-finite.
    """

    def __init__(self, message: str, step: int, substep: int, particle: int):
        super().__init__(message)
        self.step = step
        self.substep = substep
        self.particle = particle
