"""Solver configuration: one frozen dataclass, validated on creation."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from . import presets
from .presets import FluidPreset

Vec3 = tuple[float, float, float]

# Cells of the neighbour-search grid are addressed by a 32-bit linear index.
_MAX_CELLS = 2**31 - 1


class SolverKind(enum.Enum):
    """Pressure solver: weakly compressible (paper eq. 1-6), predictive-corrective (PCISPH) or
    divergence-free (DFSPH, Bender & Koschier 2015)."""

    WCSPH = "wcsph"
    PCISPH = "pcisph"
    DFSPH = "dfsph"


def _vec3(name: str, value: object) -> Vec3:
    try:
        out = tuple(float(v) for v in value)  # type: ignore[union-attr]
    except TypeError as exc:
        raise ValueError(f"FluidConfig.{name} must be 3 numbers, got {value!r}") from exc
    if len(out) != 3 or not all(math.isfinite(v) for v in out):
        raise ValueError(f"FluidConfig.{name} must be 3 finite numbers, got {value!r}")
    return out  # type: ignore[return-value]


@dataclass(frozen=True)
class FluidConfig:
    """Everything a :class:`fluid.FluidWorld` needs; defaults suit the kitchen's batter pour.

    The particle spacing of emitted lattices is ``2 * particle_radius`` and the kernel support radius
    ``h = 4 * particle_radius`` (about 30 neighbours), as in SPlisHSPlasH.
    """

    preset: FluidPreset = presets.BATTER
    particle_radius: float = 0.002  # [m]; spacing 4 mm -> ~1560 particles in 100 mL
    solver: SolverKind = SolverKind.WCSPH
    cfl: float = 0.4  # Courant number [1]: dt <= cfl * 2r / (v_max + c), c the WCSPH sound speed
    max_dt: float = 1.0 / 240.0  # largest substep [s]
    domain_min: Vec3 = (-0.6, -0.6, -0.2)  # neighbour-search domain, world frame [m]; a hard wall
    domain_max: Vec3 = (0.6, 0.6, 0.8)  # [m]
    capacity: int = 20_000  # fluid particles allocated once
    boundary_capacity: int = 20_000  # rigid-body boundary particles allocated once
    gravity: Vec3 = (0.0, 0.0, -9.81)  # [m/s^2], world z up
    arch: str | None = None  # "cpu" | "cuda" | None (None: $PANCAKE_FLUID_ARCH, default cpu)
    pcisph_tolerance: float = 0.001  # PCISPH: mean relative compression to reach per substep [1]
    pcisph_min_iterations: int = 2  # [1]
    pcisph_max_iterations: int = 60  # [1]
    pcisph_max_dt: float = 0.001  # PCISPH substep cap [s]; its correction diverges near walls at ~2 ms
    dfsph_tolerance: float = 0.001  # DFSPH: mean relative compression predicted per substep [1]
    dfsph_divergence_tolerance: float = 0.001  # DFSPH: mean relative density change per substep [1]
    # DFSPH: iterations after the warm start, at least, of the density solve (B&K 2017, Alg. 2: two)
    # and of the divergence solve (theirs: one). A density solve whose warm start met the mean
    # tolerance did none, and its pressure lagged the flow: on the benchmark's 10k dam break at
    # 0.1 % the max density error read 2.8 %, with two 1.5 % (the same front, 1.74-1.77 m at 0.3 s,
    # and the same substeps).
    dfsph_min_iterations: int = 2
    dfsph_divergence_min_iterations: int = 0
    dfsph_max_iterations: int = 100  # per solve [1]
    # DFSPH: largest approach speed one solve's correction may undo [m/s]. A particle squeezed more
    # than its neighbours is kicked at ~error * h / dt, and a faster flow takes a shorter CFL step, so
    # the kick grows as the step shrinks (a jet poured from 35 cm ran away to 40 km/s in a few
    # substeps unbounded). Bounded, a large compression is undone over a few substeps.
    # It must exceed the flow's impact speeds (a 1 m dam break's surge: 4.4 m/s).
    dfsph_max_correction_speed: float = 5.0  # [m/s]
    # DFSPH: kernel gradient of the solves' kick, "spiky" (pairs repel at any distance) or "poly6"
    # (fewer iterations, but close pairs barely repel: a resting column clumps at the floor and
    # sinks, a dam break peaks at 27 % compression); the density rate always takes poly6's, the
    # density kernel's, see fluid.dfsph
    dfsph_gradient: str = "spiky"
    # implicit viscosity (fluid.viscosity): "cg" (converged until the residual has fallen by
    # viscosity_tolerance) or "jacobi" (viscosity_max_iterations sweeps, cheaper, unconverged at large dt mu)
    viscosity_solver: str = "cg"
    viscosity_tolerance: float = 0.01  # [1]
    viscosity_max_iterations: int = 50  # CG iterations per substep at most, or Jacobi sweeps [1]
    wall_margin: float = 0.9  # closest approach of a particle centre to a static wall, in radii [1]
    surface_threshold: float = 0.32  # colour-gradient threshold |n| * h above which sigma acts [1]
    max_neighbors: int = 96  # neighbour list slots per particle (fluid) [1]
    max_boundary_neighbors: int = 64  # neighbour list slots per particle (boundary particles) [1]
    max_bodies: int = 16  # rigid bodies [1]

    def __post_init__(self) -> None:
        if not isinstance(self.preset, FluidPreset):
            raise ValueError(f"FluidConfig.preset must be a FluidPreset, got {self.preset!r}")
        if not isinstance(self.solver, SolverKind):
            try:
                object.__setattr__(self, "solver", SolverKind(self.solver))
            except ValueError as exc:
                raise ValueError(f"FluidConfig.solver must be a SolverKind, got {self.solver!r}") from exc
        for name in (
            "particle_radius",
            "cfl",
            "max_dt",
            "pcisph_tolerance",
            "dfsph_tolerance",
            "dfsph_divergence_tolerance",
            "dfsph_max_correction_speed",
            "surface_threshold",
            "wall_margin",
            "viscosity_tolerance",
        ):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"FluidConfig.{name} must be a finite number > 0, got {value!r}")
        if self.cfl > 1.0:
            raise ValueError(f"FluidConfig.cfl must be <= 1 for a stable explicit step, got {self.cfl!r}")
        for name in (
            "capacity",
            "boundary_capacity",
            "pcisph_min_iterations",
            "pcisph_max_iterations",
            "dfsph_max_iterations",
            "viscosity_max_iterations",
            "max_neighbors",
            "max_boundary_neighbors",
            "max_bodies",
        ):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"FluidConfig.{name} must be an integer >= 1, got {value!r}")
        if self.pcisph_max_iterations < self.pcisph_min_iterations:
            raise ValueError("FluidConfig.pcisph_max_iterations must be >= pcisph_min_iterations")
        for name in ("dfsph_min_iterations", "dfsph_divergence_min_iterations"):
            m = getattr(self, name)
            if not isinstance(m, int) or isinstance(m, bool) or not 0 <= m <= self.dfsph_max_iterations:
                raise ValueError(
                    f"FluidConfig.{name} must be an integer in 0..dfsph_max_iterations, got {m!r}"
                )
        object.__setattr__(self, "domain_min", _vec3("domain_min", self.domain_min))
        object.__setattr__(self, "domain_max", _vec3("domain_max", self.domain_max))
        object.__setattr__(self, "gravity", _vec3("gravity", self.gravity))
        h = self.support_radius
        for axis in range(3):
            if self.domain_max[axis] - self.domain_min[axis] < 2 * h:
                raise ValueError(
                    f"FluidConfig.domain_max must exceed domain_min by at least 2 support radii "
                    f"({2 * h:.4g} m) on every axis, got {self.domain_min} .. {self.domain_max}"
                )
        if math.prod(self.grid_dims) > _MAX_CELLS:
            raise ValueError(
                f"FluidConfig.domain_min/domain_max: {self.grid_dims} grid cells exceed 2^31; "
                "shrink the domain or enlarge particle_radius"
            )
        if self.dfsph_gradient not in ("poly6", "spiky"):
            raise ValueError(
                f"FluidConfig.dfsph_gradient must be 'poly6' or 'spiky', got {self.dfsph_gradient!r}"
            )
        if self.viscosity_solver not in ("cg", "jacobi"):
            raise ValueError(
                f"FluidConfig.viscosity_solver must be 'cg' or 'jacobi', got {self.viscosity_solver!r}"
            )
        if self.arch not in (None, "cpu", "cuda"):
            raise ValueError(f"FluidConfig.arch must be 'cpu', 'cuda' or None, got {self.arch!r}")

    @property
    def spacing(self) -> float:
        """Lattice spacing of emitted particles, 2 r [m]."""
        return 2.0 * self.particle_radius

    @property
    def support_radius(self) -> float:
        """Kernel support radius h = 4 r [m] (also the grid cell size)."""
        return 4.0 * self.particle_radius

    @property
    def grid_dims(self) -> tuple[int, int, int]:
        """Number of neighbour-search cells per axis."""
        h = self.support_radius
        return tuple(  # type: ignore[return-value]
            max(1, math.ceil((self.domain_max[a] - self.domain_min[a]) / h)) for a in range(3)
        )
