import dataclasses
import math

import pytest

from fluid import FluidConfig, FluidPreset, SolverKind, presets


def test_presets_carry_the_papers_water_and_are_frozen():
    assert presets.WATER.rest_density == pytest.approx(998.29)
    assert presets.WATER.surface_tension == pytest.approx(0.0728)
    assert presets.WATER.viscosity == pytest.approx(3.5)
    assert presets.VISCOUS.viscosity > presets.WATER.viscosity
    assert presets.JELLY.viscosity > presets.VISCOUS.viscosity
    assert presets.BATTER.rest_density > presets.WATER.rest_density
    with pytest.raises(dataclasses.FrozenInstanceError):
        presets.WATER.viscosity = 1.0  # type: ignore[misc]
    assert presets.WATER.sound_speed == pytest.approx(math.sqrt(presets.WATER.stiffness))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("rest_density", 0.0),
        ("rest_density", float("nan")),
        ("viscosity", -1.0),
        ("surface_tension", float("inf")),
        ("stiffness", 0.0),
    ],
)
def test_preset_rejects_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(presets.WATER, **{field: value})


def test_config_defaults_and_derived_sizes():
    cfg = FluidConfig()
    assert cfg.spacing == pytest.approx(2 * cfg.particle_radius)
    assert cfg.support_radius == pytest.approx(4 * cfg.particle_radius)
    assert cfg.solver is SolverKind.WCSPH
    assert FluidConfig(solver="pcisph").solver is SolverKind.PCISPH
    assert FluidConfig(solver="dfsph").solver is SolverKind.DFSPH
    assert all(d >= 1 for d in cfg.grid_dims)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("particle_radius", float("nan")),
        ("particle_radius", -0.001),
        ("cfl", 2.0),
        ("max_dt", 0.0),
        ("capacity", 0),
        ("capacity", 2.5),
        ("gravity", (0.0, 0.0, float("inf"))),
        ("gravity", (0.0, 0.0)),
        ("domain_max", (-0.6, 0.6, 0.8)),
        ("arch", "tpu"),
        ("solver", "sph"),
        ("preset", "water"),
        ("pcisph_max_iterations", 0),
        ("dfsph_tolerance", 0.0),
        ("dfsph_divergence_tolerance", float("nan")),
        ("dfsph_min_iterations", -1),
        ("dfsph_min_iterations", 101),
        ("dfsph_divergence_min_iterations", 1.5),
        ("dfsph_max_iterations", 0),
        ("dfsph_gradient", "cubic"),
        ("dfsph_max_correction_speed", -1.0),
        ("viscosity_solver", "sor"),
        ("viscosity_tolerance", 0.0),
        ("viscosity_max_iterations", 0),
    ],
)
def test_config_rejects_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        FluidConfig(**{field: value})


def test_preset_is_a_dataclass_value():
    p = FluidPreset(name="honey", rest_density=1420.0, viscosity=50.0, surface_tension=0.05, stiffness=400.0)
    assert FluidConfig(preset=p).preset.name == "honey"
