"""The analytic walls: the gradients the solvers apply are the derivative of the density support."""

import numpy as np
import pytest
import taichi as ti
from fluid_helpers import small_config

from fluid import FluidWorld, SolverKind
from fluid.dfsph import _wall_gradients
from fluid.forces import wall_fraction


@ti.kernel
def _support(
    st: ti.template(),
    x: ti.types.ndarray(dtype=ti.f32, ndim=2),
    frac: ti.types.ndarray(dtype=ti.f32, ndim=1),
    grad: ti.types.ndarray(dtype=ti.f32, ndim=2),
):
    for i in range(x.shape[0]):
        xi = ti.Vector([x[i, 0], x[i, 1], x[i, 2]])
        frac[i] = wall_fraction(st, xi)
        g_rate, _g_kick = _wall_gradients(st, xi)
        for a in ti.static(range(3)):
            grad[i, a] = g_rate[a]


def _evaluate(world: FluidWorld, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pts = np.ascontiguousarray(pts, dtype=np.float32)
    frac = np.zeros(len(pts), dtype=np.float32)
    grad = np.zeros((len(pts), 3), dtype=np.float32)
    _support(world._st, pts, frac, grad)
    return frac.astype(np.float64), grad.astype(np.float64)


@pytest.mark.parametrize("where", ["face", "edge", "corner"])
def test_wall_rate_gradient_is_the_derivative_of_the_wall_density(where):
    """In an edge or a corner of a container the faces' supports overlap; the rate the DFSPH solve
    predicts with must still be the gradient of the density it will measure (central differences)."""
    world = FluidWorld(small_config(solver=SolverKind.DFSPH))
    lo, r = np.array([-0.05, -0.05, 0.0]), world.spacing / 2
    world.add_static_box_boundary(tuple(lo), (0.05, 0.05, 0.1), inside=True)
    radii = {"face": [8.0, 8.0, 1.5], "edge": [1.0, 8.0, 1.5], "corner": [1.0, 1.5, 2.0]}[where]
    base = lo + r * np.array(radii)  # from the -x, -y, -z faces; 8 radii = 2 supports: out of reach
    eps = 1e-4
    steps = np.vstack([base + eps * e for e in np.eye(3)] + [base - eps * e for e in np.eye(3)])
    frac, _ = _evaluate(world, steps)
    _, grad = _evaluate(world, base[None])
    rho0 = world.config.preset.rest_density
    numeric = rho0 * (frac[:3] - frac[3:]) / (2 * eps)  # [kg/m^4]
    assert np.abs(numeric).max() > 0.1 * rho0 / world.config.support_radius  # the walls are in reach
    assert grad[0] == pytest.approx(numeric, rel=0.02, abs=0.01 * np.abs(numeric).max())
