"""Tiny scenes for the fluid tests."""

import dataclasses

import fluid
from fluid import FluidConfig, SolverKind, presets


def small_config(**kw) -> FluidConfig:
    """A 5 mm lattice (r = 2.5 mm) in a 20 cm domain: a few hundred to ~2k particles."""
    base = dict(
        preset=presets.WATER,
        particle_radius=0.0025,
        solver=SolverKind.WCSPH,
        domain_min=(-0.1, -0.1, -0.05),
        domain_max=(0.1, 0.1, 0.15),
        capacity=3000,
        boundary_capacity=6000,
    )
    base.update(kw)
    return FluidConfig(**base)


def water(**kw) -> fluid.FluidPreset:
    return dataclasses.replace(presets.WATER, **kw)
