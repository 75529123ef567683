"""fluid: a Taichi SPH solver for pancake batter (WCSPH as in the paper, eq. 1-6, and PCISPH).

CPU by default, CUDA with ``PANCAKE_FLUID_ARCH=cuda`` or ``FluidConfig(arch="cuda")``. SI units, world
frame z up, quaternions wxyz. Does not import sim/, server/ or pybullet.
"""

from . import presets
from .backend import current_arch, init_backend
from .bodies import sample_box_surface, sample_cylinder_cup
from .config import FluidConfig, SolverKind
from .errors import NonFiniteStateError
from .presets import FluidPreset
from .world import FluidWorld, StepInfo

__all__ = [
    "FluidConfig",
    "FluidPreset",
    "FluidWorld",
    "NonFiniteStateError",
    "SolverKind",
    "StepInfo",
    "current_arch",
    "init_backend",
    "presets",
    "sample_box_surface",
    "sample_cylinder_cup",
]
