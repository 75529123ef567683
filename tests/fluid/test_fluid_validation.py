"""Physical validation on tiny scenes (fast) and fuller ones (``slow``).

Hydrostatic column, two-way coupling with a cup, surface tension, viscosity. The dam break against
Martin & Moyce (1952) is in test_fluid_dambreak.py.
"""

import numpy as np
import pytest
from fluid_helpers import small_config, water
from scipy.spatial import cKDTree

import fluid
from fluid import FluidConfig, FluidWorld, SolverKind, presets
from fluid.kernels import poly6_grad_np, spiky_grad_np
from fluid.validation import principal_axes_ratio

G = 9.81


def _column(solver: SolverKind, r: float, width: float, height: float, **kw):
    box_hi = (width, width, 1.6 * height)
    cfg = small_config(
        preset=water(surface_tension=0.0),
        particle_radius=r,
        solver=solver,
        domain_min=(-0.01, -0.01, -0.01),
        domain_max=(width + 0.01, width + 0.01, 1.6 * height + 0.01),
        capacity=20_000,
        **kw,
    )
    w = FluidWorld(cfg)
    w.add_static_box_boundary((0.0, 0.0, 0.0), box_hi, inside=True)
    w.emit_box((0.0, 0.0, 0.0), (width, width, height))
    return w, box_hi


def _hydrostatic(solver: SolverKind, r: float, width: float, height: float, t_end: float, t_avg: float, **kw):
    w, box_hi = _column(solver, r, width, height, **kw)
    n0, m0 = w.num_particles, w.num_particles * w.particle_mass
    rho0 = w.rest_density
    steps, avg_from = round(t_end * 240), round((t_end - t_avg) * 240)
    slabs = (0.35 * height, 0.5 * height, 0.65 * height, 0.8 * height)
    p_sum, rho_sum, frames = np.zeros(len(slabs)), 0.0, 0
    for k in range(steps):
        w.step(1 / 240)
        if k >= avg_from:
            x, p, rho = w.positions(), w.pressures(), w.densities()
            surface = x[:, 2].max() + 0.5 * w.spacing
            h = w.support_radius
            inner = np.all((x[:, :2] > h) & (x[:, :2] < width - h), axis=1)
            bulk = inner & (x[:, 2] > h) & (x[:, 2] < surface - 2 * h)
            rho_sum += rho[bulk].mean()
            for s, depth in enumerate(slabs):
                sel = inner & (np.abs(surface - x[:, 2] - depth) < w.spacing)
                p_sum[s] += p[sel].mean() / (rho0 * G * depth)
            frames += 1
    x = w.positions()
    return {
        "bulk_error": rho_sum / frames / rho0 - 1.0,
        "pressure_ratio": p_sum / frames,
        "outside": int(np.sum(np.any((x < 0) | (x > np.array(box_hi)), axis=1))),
        "mass_change": w.num_particles * w.particle_mass - m0,
        "n": (n0, w.num_particles),
    }


# Pressure at depth within 15 % of rho0 g depth (the bound). Measured at 35, 50, 65 and 80 %
# depth: fast column 1.10-1.18, 1.05-1.07, 1.04-1.06, 1.06-1.09 (run to run); fine column 0.92, 0.96,
# 0.99, 1.01. The shallowest probe reads high by a near-surface offset of about 0.7 spacings of depth
# (the pressure profile extrapolates to zero 3.5 mm above the surface), 12 % of its depth in the fast
# column's 5.6 spacings: asserted there within SHALLOW_TOLERANCE, within 15 % in the fine column.
PRESSURE_TOLERANCE = 0.15
SHALLOW_TOLERANCE = 0.2


def _assert_fast_column_pressure(res: dict) -> None:
    """The fast column's pressure at depth: the shallowest probe within SHALLOW_TOLERANCE (the
    near-surface offset above), the others within PRESSURE_TOLERANCE."""
    assert abs(res["pressure_ratio"][0] - 1.0) <= SHALLOW_TOLERANCE, res
    assert np.all(np.abs(res["pressure_ratio"][1:] - 1.0) <= PRESSURE_TOLERANCE), res


def test_hydrostatic_column_wcsph():
    res = _hydrostatic(SolverKind.WCSPH, 0.0025, 0.04, 0.08, t_end=0.35, t_avg=0.1)
    assert abs(res["bulk_error"]) <= 0.01, res
    _assert_fast_column_pressure(res)
    assert res["outside"] == 0 and res["mass_change"] == 0.0 and res["n"][0] == res["n"][1]


def test_hydrostatic_column_pcisph_density():
    """The issue's 0.1 % bulk density error for PCISPH. The solve stops at a mean compression over
    all particles, which the bulk exceeds: measured +0.11 % at the default tolerance (0.1 %), +0.03 %
    at the 0.05 % used here."""
    res = _hydrostatic(SolverKind.PCISPH, 0.0025, 0.04, 0.08, t_end=0.35, t_avg=0.1, pcisph_tolerance=0.0005)
    assert abs(res["bulk_error"]) <= 0.001, res
    assert res["outside"] == 0 and res["mass_change"] == 0.0


def test_pcisph_collapse_stays_below_the_free_fall_speed():
    """Energy bound: a 4 cm column collapsing in a box is never faster than sqrt(2 g H), even after
    a 10 us step (a short step's pressure, carried whole into 4 ms steps, flung particles at 1.4 m/s)."""
    cfg = small_config(
        preset=water(surface_tension=0.0),
        solver=SolverKind.PCISPH,
        domain_min=(-0.01, -0.01, -0.01),
        domain_max=(0.09, 0.05, 0.09),
    )
    w = FluidWorld(cfg)
    w.add_static_box_boundary((0.0, 0.0, 0.0), (0.08, 0.04, 0.08), inside=True, friction=0.0)
    w.emit_box((0.0, 0.0, 0.0), (0.04, 0.04, 0.04))
    w.step(1e-5, substeps=1)
    speeds = [w.step(1 / 240).max_speed for _ in range(12)]
    assert max(speeds) < np.sqrt(2 * G * 0.04), speeds


def test_dfsph_brings_a_disturbed_lattice_to_rest_below_its_tolerance():
    """A 1,000-particle lattice cube in a box that fits it, without gravity, one particle pressed 0.3
    spacings towards its neighbour, with no minimum of iterations. Once the mean compression is below
    the tolerance, each solve meets it at its warm start and does no iteration; the stiffness that
    warm start's residual computed still reaches the next substep's, so the fluid comes to rest at
    rest density. Warm started from the applied stiffness alone, 0.5-2.5 % compression stayed (the
    mean just under the 0.1 % tolerance), sloshing at 2-4 cm/s."""
    r, edge = 0.0025, 10
    s = 2 * r
    cfg = small_config(
        preset=water(surface_tension=0.0),
        gravity=(0.0, 0.0, 0.0),
        solver=SolverKind.DFSPH,
        dfsph_tolerance=1e-3,
        dfsph_divergence_tolerance=1e-3,
        dfsph_min_iterations=0,
    )
    w = FluidWorld(cfg)
    w.add_static_box_boundary((0.0, 0.0, 0.0), (edge * s,) * 3, inside=True, friction=0.0)
    g = (np.arange(edge) + 0.5) * s
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    pts[np.argmin(np.linalg.norm(pts - pts.mean(axis=0), axis=1)), 0] += 0.3 * s
    w.emit_points(pts)
    assert w.step(0.002, substeps=1).max_density_error > 0.03  # the pressed pair
    for _ in range(50):
        info = w.step(0.002, substeps=1)
    assert info.max_density_error < 1e-3 and info.max_speed < 1e-3, info


def _released_cube(solver: SolverKind, first_step: float | None) -> np.ndarray:
    """Speeds [m/s] of a 1 m cube (2k particles, solved to 0.01 %) released in a box corner, 1/120 s
    after an optional first step of ``first_step`` seconds."""
    cfg = FluidConfig(
        preset=water(surface_tension=0.0, viscosity=0.5),
        particle_radius=1 / 26,
        solver=solver,
        pcisph_tolerance=1e-4,
        dfsph_tolerance=1e-4,
        dfsph_divergence_tolerance=1e-4,
        domain_min=(-0.05, -0.05, -0.05),
        domain_max=(2.05, 2.05, 1.55),
        capacity=2500,
        boundary_capacity=16,
    )
    w = FluidWorld(cfg)
    w.add_static_box_boundary((0.0, 0.0, 0.0), (2.0, 2.0, 1.5), inside=True, friction=0.0)
    w.emit_box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    if first_step is not None:
        w.step(first_step, substeps=1)
    w.step(1 / 120)
    return np.linalg.norm(w.velocities(), axis=1)


@pytest.mark.parametrize("solver", [SolverKind.DFSPH, SolverKind.PCISPH])
def test_a_short_first_step_leaves_a_released_cube_as_a_run_from_rest(solver):
    """A 10 us step before the 1/120 s one must not set the cube moving. A solve that undid the
    walls' static error (a fraction of a per cent in the box's edges) within 10 us, at ~error * h /
    dt, set the 90th-percentile speed at 1.79 m/s against 0.15 m/s from rest (DFSPH; bounded per
    iteration, not per solve, it had flung the cube's faces at 20 m/s) and at 9.2 m/s against
    0.21 m/s (PCISPH, the fastest particle at 24.5 m/s). The energy bound sqrt(2 g H) holds."""
    from_rest, after_short = _released_cube(solver, None), _released_cube(solver, 1e-5)
    p90_rest, p90_short = np.percentile(from_rest, 90), np.percentile(after_short, 90)
    assert p90_short < 1.2 * p90_rest + 0.01, (p90_short, p90_rest)
    assert after_short.max() < np.sqrt(2 * G * 1.0)


def test_hydrostatic_column_dfsph():
    """DFSPH holds the column at rest density with the pressure at depth of hydrostatics (the
    stiffness kappa is its pressure divided by rho, after Bender & Koschier 2015). Measured at 35,
    50, 65 and 80 % depth: 1.05, 1.06, 1.03, 1.11 at one thread; 1.19, 1.09, 1.10, 1.11 in a run at
    two threads, whose sums round otherwise (with the poly6 gradient the column clumps at the floor
    and sinks: 0.63-0.94). The shallowest probe carries the near-surface offset, as WCSPH's."""
    res = _hydrostatic(SolverKind.DFSPH, 0.0025, 0.04, 0.08, t_end=0.35, t_avg=0.1)
    assert abs(res["bulk_error"]) <= 0.01, res
    _assert_fast_column_pressure(res)
    assert res["outside"] == 0 and res["mass_change"] == 0.0 and res["n"][0] == res["n"][1]


@pytest.mark.xfail(
    strict=True,
    reason="known fault: a resting column's floor layer sinks onto the wall safety net "
    "(FluidConfig.wall_margin) instead of resting on the walls' density support",
)
@pytest.mark.parametrize("solver", [SolverKind.WCSPH, SolverKind.DFSPH])
def test_walls_hold_a_resting_column_off_the_safety_net(solver):
    """The walls' density support, not the projection under it, should carry the column: after
    0.35 s no particle should sit on the margin. Measured: 60 (DFSPH) and 64 (WCSPH) of the 1,024,
    nearly the whole 8 x 8 floor layer. Strict: a fix makes this pass, and the mark must then go."""
    w, _ = _column(solver, 0.0025, 0.04, 0.08)
    for _ in range(84):
        w.step(1 / 240)
    margin = w.config.wall_margin * w.config.particle_radius
    on_net = int(np.sum(w.positions()[:, 2] < 1.01 * margin))
    assert on_net == 0, f"{on_net} of {w.num_particles} particles rest on the safety net"


@pytest.mark.parametrize("solver", [SolverKind.WCSPH, SolverKind.PCISPH, SolverKind.DFSPH])
def test_resting_column_is_at_rest_density_next_to_the_floor(solver):
    """The bulk check above leaves out a support radius next to the walls; this one looks there.
    Away from the side walls, the particles within a support radius of the floor should be within
    1 % of rest density after 0.35 s. Measured: WCSPH +0.20 %, PCISPH +0.02 %, DFSPH +0.24 % (+6.96 %
    while its solve expected the floor layer, which rests on the safety net, to sink on: the layer
    above was left 10 % dense)."""
    w, _ = _column(solver, 0.0025, 0.04, 0.08)
    for _ in range(84):
        w.step(1 / 240)
    x, h = w.positions(), w.support_radius
    inner = np.all((x[:, :2] > h) & (x[:, :2] < 0.04 - h), axis=1)
    near_floor = inner & (x[:, 2] < h)
    error = w.densities()[near_floor].mean() / w.rest_density - 1.0
    assert near_floor.sum() >= 16 and abs(error) <= 0.01, f"{100 * error:+.2f} % over {near_floor.sum()}"


def _pressure_force_across(w: FluidWorld, z0: float) -> float:
    """Upward force [N] the fluid below the plane z = z0 exerts on the fluid above it through the
    solver's pressure force, summed over the pairs the plane separates: eq. (5)'s
    ``m^2 (p_i/rho_i^2 + p_j/rho_j^2) s grad W_spiky`` for WCSPH and DFSPH (whose kick has that form,
    with p = kappa rho), ``m^2 (p_i + p_j)/rho0^2 grad W_poly6`` for PCISPH (fluid.forces)."""
    x, p, rho, m, h = w.positions(), w.pressures(), w.densities(), w.particle_mass, w.support_radius
    pairs = np.array(sorted(cKDTree(x).query_pairs(h)))
    i, j = np.where((x[pairs[:, 0], 2] > x[pairs[:, 1], 2])[:, None], pairs, pairs[:, ::-1]).T  # i above j
    cross = (x[i, 2] > z0) & (x[j, 2] <= z0)
    i, j = i[cross], j[cross]
    if w.config.solver is SolverKind.PCISPH:
        push = (p[i] + p[j]) / w.rest_density**2 * poly6_grad_np(x[i] - x[j], h)[:, 2]
    else:
        q = p / rho**2
        push = (q[i] + q[j]) * w.pressure_gradient_scale * spiky_grad_np(x[i] - x[j], h)[:, 2]
    return float(-m * m * np.sum(push))  # the gradients point from i to j, down


PCISPH_STILL_SETTLES = pytest.mark.xfail(
    strict=True,
    reason="known fault: PCISPH's resting column still sinks after 0.3 s (its top 5 % lower from "
    "0.2 to 1.0 s, at mm/s) and its pressure force swings between 0.8 and 1.1 of the weight",
)


@pytest.mark.parametrize(
    "solver",
    [SolverKind.WCSPH, pytest.param(SolverKind.PCISPH, marks=PCISPH_STILL_SETTLES), SolverKind.DFSPH],
)
def test_pressure_carries_a_resting_columns_weight(solver):
    """At rest the pressure forces across a horizontal plane carry the weight of the fluid above it,
    within 5 %, at six heights through the column, at each of 12 instants from 0.33 to 0.52 s; the
    no-slip side walls carry none of it. Measured: WCSPH 0.99-1.01 and DFSPH 0.98-1.02 over those
    instants. While the viscosity of DFSPH acted on the velocity gravity gave before the pressure
    solve, it read 0.80. PCISPH's ratio swings with its column's settling (see the mark): one instant
    read 0.95-0.99 before and 0.95 after a change that moved only the rounding of a sum. Its lattice
    re-packs while the mean density stays within 0.2 % (a diagnostic count of the inner 4 x 4's
    particles per spacing band up the column at 0.2 s: 16, 23, 20, 0, 31, 20); its pressure force
    takes the poly6 gradient, under which close pairs barely repel (fluid.forces.pcisph_pressure_at),
    the likely cause, not confirmed."""
    w, _ = _column(solver, 0.0025, 0.04, 0.08)
    for _ in range(76):
        w.step(1 / 240)
    for _ in range(12):
        for _ in range(4):
            w.step(1 / 240)
        z = w.positions()[:, 2]
        for level in (2, 4, 6, 8, 10, 12):
            z0 = (level + 0.5) * w.spacing
            weight = w.particle_mass * G * np.sum(z > z0)
            ratio = _pressure_force_across(w, z0) / weight
            assert abs(ratio - 1.0) <= 0.05, (
                f"{w.time:.3f} s, plane {level + 0.5} spacings up: pressure force / weight {ratio:.3f}"
            )


@pytest.mark.slow
def test_hydrostatic_column_wcsph_fine():
    res = _hydrostatic(SolverKind.WCSPH, 0.002, 0.05, 0.12, t_end=0.6, t_avg=0.15)
    assert abs(res["bulk_error"]) <= 0.01, res
    assert np.all(np.abs(res["pressure_ratio"] - 1.0) <= PRESSURE_TOLERANCE), res
    assert res["outside"] == 0 and res["mass_change"] == 0.0


# DFSPH takes the whole 1/240 s as one substep; the no-slip wall's implicit viscosity is solved to
# its tolerance by CG (three Jacobi sweeps left the fluid's viscous forces unbalanced: 10 % high).
@pytest.mark.parametrize("solver", [SolverKind.WCSPH, SolverKind.DFSPH])
def test_cup_carries_the_weight_of_its_fluid(solver):
    """Two-way coupling: a resting cup feels the fluid's weight (Akinci boundary, eq. 11)."""
    cfg = small_config(
        particle_radius=0.002,
        solver=solver,
        domain_min=(-0.05, -0.05, -0.02),
        domain_max=(0.05, 0.05, 0.08),
    )
    w = FluidWorld(cfg)
    cup = w.add_rigid_body("cup", fluid.sample_cylinder_cup(0.02, 0.04, 0.8 * w.spacing))
    w.set_body_state(cup, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    n = w.emit_cylinder((0.0, 0.0, w.spacing), 0.02 - 0.5 * w.spacing, 0.024)
    for _ in range(48):
        w.step(1 / 240)
    force, torque = w.body_wrench(cup)
    weight = n * w.particle_mass * G
    assert force[2] == pytest.approx(-weight, rel=0.1)
    assert np.hypot(force[0], force[1]) < 0.05 * weight
    assert np.linalg.norm(torque) < 0.05 * weight * 0.02  # symmetric load about the bottom centre
    x = w.positions()
    assert np.all(np.hypot(x[:, 0], x[:, 1]) < 0.02) and np.all(x[:, 2] > 0.0)


def test_moving_paddle_is_dragged_back_and_pushes_the_fluid():
    cfg = small_config(preset=presets.WATER, domain_min=(-0.06, -0.03, -0.01), domain_max=(0.06, 0.03, 0.06))
    w = FluidWorld(cfg)
    w.add_static_box_boundary((-0.05, -0.02, 0.0), (0.05, 0.02, 0.05), inside=True)
    paddle = w.add_rigid_body("paddle", fluid.sample_box_surface((0.004, 0.012, 0.012), 0.8 * w.spacing))
    w.set_body_state(paddle, (-0.03, 0.0, 0.02), (1, 0, 0, 0), (0.3, 0.0, 0.0), (0.0, 0.0, 0.0))
    w.emit_box((-0.02, -0.02, 0.0), (0.05, 0.02, 0.03))
    fx = []
    for _ in range(12):
        w.step(1 / 240)
        fx.append(w.body_wrench(paddle)[0][0])
    assert np.mean(fx[-6:]) < 0.0  # the fluid resists the paddle's +x motion
    assert w.velocities()[:, 0].mean() > 0.0  # and is pushed along


def _drop(sigma: float, shape: str, t_end: float):
    cfg = small_config(
        preset=water(surface_tension=sigma, viscosity=0.5), gravity=(0.0, 0.0, 0.0), particle_radius=0.002
    )
    w = FluidWorld(cfg)
    s = w.spacing
    g = (np.arange(-6, 6) + 0.5) * s
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    if shape == "sphere":
        pts = pts[np.linalg.norm(pts, axis=1) < 6 * s]
    else:  # an elongated block 2:1:1
        g2 = (np.arange(-8, 8) + 0.5) * s
        g1 = (np.arange(-4, 4) + 0.5) * s
        pts = np.stack(np.meshgrid(g2, g1, g1, indexing="ij"), axis=-1).reshape(-1, 3)
    pts[:, 2] += 0.05
    w.emit_points(pts)
    for _ in range(round(t_end * 240)):
        w.step(1 / 240)
    return pts, w.positions()


def test_drop_without_gravity_stays_round():
    x0, x = _drop(presets.WATER.surface_tension * 10, "sphere", 0.2)
    # round within 10 % (a lattice-sampled sphere starts at 1.0; the multi-threaded solver's
    # summation order moves the result by a few per cent from run to run)
    assert principal_axes_ratio(x) < 1.10
    rg0 = np.sqrt(((x0 - x0.mean(0)) ** 2).sum(1).mean())
    rg = np.sqrt(((x - x.mean(0)) ** 2).sum(1).mean())
    assert rg == pytest.approx(rg0, rel=0.05)
    assert np.linalg.norm(x - x.mean(0), axis=1).max() < 1.3 * np.linalg.norm(x0 - x0.mean(0), axis=1).max()


def test_surface_tension_rounds_an_elongated_drop():
    _, with_sigma = _drop(1.0, "block", 0.25)
    x0, without = _drop(0.0, "block", 0.25)
    r0, r_sigma, r_none = (principal_axes_ratio(p) for p in (x0, with_sigma, without))
    assert r_sigma < r_none - 0.1 and r_sigma < r0 - 0.2, (r0, r_sigma, r_none)


def _spread(preset, t_end: float, **kw) -> float:
    cfg = small_config(preset=preset, domain_min=(-0.1, -0.1, -0.02), domain_max=(0.1, 0.1, 0.06), **kw)
    w = FluidWorld(cfg)
    w.add_static_box_boundary((-0.09, -0.09, -0.01), (0.09, 0.09, 0.0), inside=False)  # the plate
    w.emit_box((-0.015, -0.015, 0.0), (0.015, 0.015, 0.03))
    for _ in range(round(t_end * 240)):
        w.step(1 / 240)
    x = w.positions()
    return float(np.percentile(np.hypot(x[:, 0], x[:, 1]), 95))


def test_more_viscous_fluid_spreads_more_slowly():
    r_start = _spread(presets.WATER, 0.0)
    r_water = _spread(presets.WATER, 0.15)
    r_viscous = _spread(presets.VISCOUS, 0.15)
    assert r_water > 1.3 * r_start, (r_start, r_water)  # the water column did collapse and spread
    assert r_viscous < 0.9 * r_water, (r_water, r_viscous)


def test_viscous_spread_converges_at_dfsph_substeps():
    """The implicit viscosity converges at the kitchen's 1/120 s DFSPH substeps: the viscous preset
    spreads as with 1/960 s substeps (measured 21.4 and 21.0 mm; three Jacobi sweeps: 26.7 and
    22.4), and more slowly than water."""
    coarse = _spread(presets.VISCOUS, 0.15, solver=SolverKind.DFSPH, max_dt=1 / 120)
    fine = _spread(presets.VISCOUS, 0.15, solver=SolverKind.DFSPH, max_dt=1 / 960)
    water = _spread(presets.WATER, 0.15, solver=SolverKind.DFSPH, max_dt=1 / 120)
    assert coarse == pytest.approx(fine, rel=0.05), (coarse, fine)
    assert coarse < 0.9 * water, (coarse, water)
