"""Fluid material presets (frozen): the parameters of the paper's fluids (Fig. 3) and pancake batter.

Units: ``rest_density`` rho0 [kg/m^3]; ``viscosity`` mu [Pa s], the coefficient of eq. (6);
``surface_tension`` sigma [N/m], the coefficient of the colour-field surface force; ``stiffness`` k
[m^2/s^2 = Pa m^3/kg], the gas constant of the Desbrun equation of state ``p = k (rho - rho0)`` used by
WCSPH (``sqrt(k)`` is the numerical speed of sound; PCISPH ignores it).

What "viscosity 3.5" means: the paper (after Kelager 2006, Table 5.1) gives water "a viscosity of
3.5 Pa s". Real water has 0.001 Pa s. In the model, mu is the coefficient of the SPH viscosity
term (eq. 6) evaluated with Mueller's viscosity kernel at a coarse resolution, so it is a model
(numerical) viscosity about 3500 times the physical one; it damps particle noise and sets how fast
poured fluid spreads. It is *not* comparable to a rheometer reading. For flows that must follow
experiment (the dam break), use a small value instead (see tests/fluid/test_validation.py).

The stiffness is ours (the paper does not give one): chosen so that the speed of sound
``sqrt(k) = 20 m/s`` is about ten times the fastest flow of a pour in the kitchen (~2 m/s), which keeps
WCSPH compression around 1 % (Monaghan 1994: the Mach number squared sets the density error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class FluidPreset:
    """Material parameters of one fluid; validated on creation (``ValueError`` names the field)."""

    name: str
    rest_density: float  # rho0 [kg/m^3]
    viscosity: float  # mu in eq. (6) [Pa s] (model viscosity, see module docstring)
    surface_tension: float  # sigma [N/m]
    stiffness: float  # k in p = k (rho - rho0) [m^2/s^2] (WCSPH only)

    def __post_init__(self) -> None:
        for field, lo, strict in (
            ("rest_density", 0.0, True),
            ("viscosity", 0.0, False),
            ("surface_tension", 0.0, False),
            ("stiffness", 0.0, True),
        ):
            value = getattr(self, field)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"FluidPreset.{field} must be a finite number, got {value!r}")
            if value < lo or (strict and value <= lo):
                bound = ">" if strict else ">="
                raise ValueError(f"FluidPreset.{field} must be {bound} {lo}, got {value!r}")
        if not self.name:
            raise ValueError("FluidPreset.name must be a non-empty string")

    @property
    def sound_speed(self) -> float:
        """Numerical speed of sound of the WCSPH equation of state, sqrt(k) [m/s]."""
        return math.sqrt(self.stiffness)


# The paper's fluid 2 (blue): water as in Kelager 2006 (rest density and surface tension of real water,
# model viscosity 3.5 Pa s).
WATER = FluidPreset(name="water", rest_density=998.29, viscosity=3.5, surface_tension=0.0728, stiffness=400.0)
# The paper's fluid 1 (red): water with the viscosity raised (here 5x).
VISCOUS = FluidPreset(
    name="viscous", rest_density=1000.0, viscosity=17.5, surface_tension=0.0728, stiffness=400.0
)
# The paper's fluid 3 (green), jelly-like: Kelager's "mucus" (viscosity 36 Pa s, surface tension 6 N/m).
JELLY = FluidPreset(name="jelly", rest_density=1000.0, viscosity=36.0, surface_tension=6.0, stiffness=400.0)
# Pancake batter: denser than water (flour, egg, milk ~1100 kg/m^3), spreads slower than the paper's water,
# surface tension of a milk/egg mixture (~0.05 N/m).
BATTER = FluidPreset(name="batter", rest_density=1100.0, viscosity=8.0, surface_tension=0.05, stiffness=400.0)

ALL: dict[str, FluidPreset] = {p.name: p for p in (WATER, VISCOUS, JELLY, BATTER)}
