"""Dam break (n^2 = 2 column) against Martin & Moyce (1952); data: fluid.validation (cited there).

A column of width a and height 2a in a thin slab (2 cm deep), water with a model viscosity from
Monaghan's artificial-viscosity relation mu = rho0 alpha h c / 10 (alpha = 0.02, h = 5 mm support,
c = 20 m/s), no surface tension. Surge front Z = z/a against T = t sqrt(2 g / a), compared over
0.8 <= T <= 3.3. The floor and the end walls are no-slip; the slab's two side walls are free slip:
they stand in for the experiment's two-dimensional flow, and with the model viscosity (200 times
water's) their drag stalled the thin front late (-10 % at T = 2.5, -17 % at T = 3.3).

The issue asks for a mean error <= 5 % and a max <= 10 %. Measured: at 5 mm spacing (fast test)
mean 2.9 %, max 6.9 %; at 2.5 mm spacing (slow test) mean 4.5 %, max 8.5 % (the front leads the
experiment early, T < 1.3, where Martin & Moyce's release is known to lag). The front is the main
body's (``fluid.validation.surge_front``): with a droplet pair ahead of it counted, the fast test's
mean read 3.2 % in one run and 6.5 % in one whose sums were only rounded differently.
"""

import dataclasses

import numpy as np
import pytest

from fluid import FluidConfig, FluidWorld, SolverKind, presets
from fluid.validation import martin_moyce, surge_front

G = 9.81


def _dam_break(r: float, a: float = 0.05, depth: float = 0.02) -> np.ndarray:
    mu = 998.29 * 0.02 * 0.005 * 20.0 / 10.0
    pre = dataclasses.replace(presets.WATER, viscosity=mu, surface_tension=0.0, stiffness=400.0)
    length, height = 5 * a, 2.5 * a
    cfg = FluidConfig(
        preset=pre,
        particle_radius=r,
        solver=SolverKind.WCSPH,
        domain_min=(-0.01, -0.01, -0.01),
        domain_max=(length + 0.01, depth + 0.01, height + 0.01),
        capacity=8000,
        boundary_capacity=16,
    )
    w = FluidWorld(cfg)
    # faces -x, +x, -y, +y, -z, +z: the slab's sides (y) free slip, see the module docstring
    w.add_static_box_boundary(
        (0.0, 0.0, 0.0), (length, depth, height), inside=True, friction=(1, 1, 0, 0, 1, 1)
    )
    w.emit_box((0.0, 0.0, 0.0), (a, depth, 2 * a))
    t_exp, z_exp = martin_moyce(0.8, 3.3)
    t, errors = 0.0, []
    for big_t, big_z in zip(t_exp, z_exp, strict=True):
        t_target = big_t * np.sqrt(a / (2 * G))
        while t < t_target - 1e-9:
            dt = min(1 / 240, t_target - t)
            w.step(dt)
            t += dt
        z = surge_front(w.positions(), 0.0, w.spacing, 2 * w.spacing) / a
        errors.append((z - big_z) / big_z)
    return np.abs(np.array(errors))


def test_the_surge_front_is_the_main_bodys_edge_not_a_splash_ahead_of_it():
    """A sheet on the floor 0.2 m long with a piece of it, a droplet pair and a lone droplet flung
    ahead: the front is the sheet's edge, half a spacing past its last particle."""
    s = 0.01
    gx, gy, gz = np.meshgrid(np.arange(20) * s, np.arange(3) * s, np.arange(2) * s, indexing="ij")
    sheet = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()]) + s / 2
    pair = np.array([[0.30, 0.015, 0.005], [0.31, 0.015, 0.005]])
    lone = np.array([[0.40, 0.015, 0.005]])
    chunk = sheet[:12] + np.array([0.5, 0.0, 0.0])  # a detached piece, smaller than the sheet
    front = surge_front(np.concatenate([sheet, pair, lone, chunk]), 0.0, s, 2 * s)
    assert front == pytest.approx(sheet[:, 0].max() + s / 2)
    assert surge_front(np.zeros((0, 3)), 0.0, s, 2 * s) == 0.0


def test_dam_break_front_follows_martin_moyce_coarse():
    err = _dam_break(0.0025)
    assert err.mean() <= 0.05 and err.max() <= 0.10, err


@pytest.mark.slow
def test_dam_break_front_follows_martin_moyce_fine():
    err = _dam_break(0.00125)
    assert err.mean() <= 0.05 and err.max() <= 0.10, err
