"""The FluidWorld API the kitchen uses: emission, removal, queries, stepping, errors."""

import numpy as np
import pytest
from fluid_helpers import small_config

import fluid
from fluid import FluidWorld, NonFiniteStateError, presets


def test_init_backend_is_idempotent_and_refuses_a_switch():
    assert fluid.init_backend() == "cpu"
    assert fluid.init_backend("cpu") == "cpu"
    with pytest.raises(RuntimeError, match="already initialised"):
        fluid.init_backend("cuda")


def test_emit_box_fills_a_lattice_at_the_spacing():
    w = FluidWorld(small_config())
    n = w.emit_box((0.0, 0.0, 0.0), (0.03, 0.02, 0.01), velocity=(0.1, 0.0, 0.0))
    assert n == 6 * 4 * 2 == w.num_particles
    x = w.positions()
    assert x.dtype == np.float64 and x.shape == (n, 3)
    assert x.min(axis=0) == pytest.approx([0.0025, 0.0025, 0.0025])
    assert x.max(axis=0) == pytest.approx([0.0275, 0.0175, 0.0075])
    assert np.allclose(w.velocities(), [0.1, 0.0, 0.0])
    d = np.linalg.norm(x[:, None] - x[None], axis=-1) + np.eye(n)
    assert d.min() == pytest.approx(w.spacing)
    assert w.particle_volume == pytest.approx(w.spacing**3, rel=0.02)


def test_emission_errors_capacity_and_overlap():
    w = FluidWorld(small_config(capacity=100))
    with pytest.raises(ValueError, match="capacity"):
        w.emit_box((0.0, 0.0, 0.0), (0.05, 0.05, 0.05))
    assert w.num_particles == 0
    w.add_static_box_boundary((-0.05, -0.05, -0.02), (0.05, 0.05, 0.0), inside=False)  # a plate
    with pytest.raises(ValueError, match="inside solid static box 0"):
        w.emit_box((0.0, 0.0, -0.01), (0.01, 0.01, 0.01))
    w.add_static_box_boundary((-0.08, -0.08, -0.04), (0.08, 0.08, 0.12), inside=True)  # container
    with pytest.raises(ValueError, match="outside container static box 1"):
        w.emit_points(np.array([[0.0, 0.0, 0.13]]))
    with pytest.raises(ValueError, match="outside the domain"):
        w.emit_points(np.array([[0.0, 0.0, 0.5]]))
    bid = w.add_rigid_body("paddle", fluid.sample_box_surface((0.01, 0.01, 0.01), w.spacing))
    w.set_body_state(bid, (0.03, 0.03, 0.03), (1, 0, 0, 0), (0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="paddle"):
        w.emit_points(np.array([[0.03, 0.03, 0.04]]))
    with pytest.raises(ValueError, match="finite"):
        w.emit_points(np.array([[0.0, np.nan, 0.05]]))
    assert w.emit_points(np.array([[0.0, 0.0, 0.05]])) == 1


def test_remove_compacts_and_region_queries():
    w = FluidWorld(small_config())
    w.emit_box((0.0, 0.0, 0.0), (0.04, 0.01, 0.01))
    x = w.positions()
    left = w.mask_in_box((-1, -1, -1), (0.02, 1, 1))
    assert w.count_in_box((-1, -1, -1), (0.02, 1, 1)) == left.sum() == 4 * 2 * 2
    assert w.remove(left) == 16
    assert w.num_particles == len(x) - 16
    assert np.allclose(w.positions(), x[~left])
    with pytest.raises(ValueError, match="mask"):
        w.remove(np.ones(3, dtype=bool))


def test_step_validates_dt_and_fixed_substeps_against_cfl():
    w = FluidWorld(small_config())
    w.emit_box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02))
    for bad in (0.0, -1e-3, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt"):
            w.step(bad)
    lim = w.cfl_limit()
    with pytest.raises(ValueError, match="CFL limit"):
        w.step(10 * lim, substeps=2)
    info = w.step(1 / 240)
    assert info.substeps == int(np.ceil((1 / 240) / lim - 1e-9))
    assert info.dt_max <= lim * (1 + 1e-9)
    assert info.max_neighbors <= w.config.max_neighbors
    lim = w.cfl_limit()  # the fluid moves now: a new limit
    info = w.step(4 * lim, substeps=4)
    assert info.substeps == 4 and info.dt_min == pytest.approx(lim)


def test_a_lone_particle_falls_ballistically():
    w = FluidWorld(small_config(preset=presets.WATER))
    w.emit_points(np.array([[0.0, 0.0, 0.1]]), np.array([[0.2, 0.0, 0.0]]))
    for _ in range(24):
        w.step(1 / 240)
    t = 0.1
    assert w.positions()[0] == pytest.approx([0.2 * t, 0.0, 0.1 - 0.5 * 9.81 * t * t], abs=2e-4)


def test_non_finite_step_names_step_and_particle():
    w = FluidWorld(small_config(gravity=(0.0, 0.0, -1e38)))
    w.emit_box((0.0, 0.0, 0.0), (0.01, 0.01, 0.01))
    with pytest.raises(NonFiniteStateError, match=r"step 0, substep 0 .*particle \d+") as exc:
        w.step(5e-5, substeps=1)
    assert exc.value.step == 0 and 0 <= exc.value.particle < 8
    with pytest.raises(NonFiniteStateError, match="step 0"):
        w.step(1e-3)  # the failed step did not count; the state stays flagged


def test_two_worlds_live_side_by_side():
    a = FluidWorld(small_config())
    b = FluidWorld(small_config(preset=presets.BATTER))
    a.emit_box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02))
    b.emit_box((0.0, 0.0, 0.05), (0.01, 0.01, 0.06))
    xa = a.positions()
    b.step(1 / 240)
    assert np.array_equal(a.positions(), xa)
    assert b.num_particles == 8 and a.num_particles == 64
    assert b.particle_mass == pytest.approx(
        a.particle_mass * presets.BATTER.rest_density / presets.WATER.rest_density
    )
    a.close()
    b.step(1 / 240)
    assert np.all(np.isfinite(b.positions()))


def test_warm_up_compiles_without_changing_the_state():
    w = FluidWorld(small_config(solver=fluid.SolverKind.DFSPH))
    w.emit_box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02), velocity=(0.0, 0.0, -0.1))
    x, v = w.positions(), w.velocities()
    w.warm_up()
    assert np.array_equal(w.positions(), x) and np.array_equal(w.velocities(), v)
    assert w.time == 0.0 and w.step_count == 0
    info = w.step(1 / 240)
    assert info.substeps >= 1 and not np.array_equal(w.positions(), x)


def test_warm_up_launches_the_dfsph_iterations_of_both_solves():
    """A world with no error to remove iterates neither solve, so warm_up must launch the iteration
    kernel (one per solve) itself; otherwise the first pour compiles it mid-step."""
    w = FluidWorld(small_config(solver=fluid.SolverKind.DFSPH))
    solver, launched = w._solver, []
    iterate = solver._iterate

    def spy(n, dt, wscale, relax, density):
        launched.append(density)
        return iterate(n, dt, wscale, relax, density)

    solver._iterate = spy
    w.warm_up()
    assert sorted(launched) == [False, True]


def test_body_pose_moves_on_with_the_body_velocity():
    w = FluidWorld(small_config())
    bid = w.add_rigid_body("paddle", fluid.sample_box_surface((0.01, 0.01, 0.01), w.spacing))
    w.set_body_state(bid, (0.0, 0.0, 0.05), (1, 0, 0, 0), (0.24, 0.0, 0.0), (0.0, 0.0, 2.4))
    w.step(1 / 240)
    pos, quat = w.body_pose(bid)
    assert pos == pytest.approx([0.001, 0.0, 0.05])
    assert quat == pytest.approx([np.cos(0.005), 0.0, 0.0, np.sin(0.005)])
    with pytest.raises(ValueError, match="unknown body"):
        w.body_pose(3)


def test_clear_empties_the_world_for_reuse():
    w = FluidWorld(small_config(solver=fluid.SolverKind.DFSPH))
    w.add_static_box_boundary((-0.05, -0.05, -0.02), (0.05, 0.05, 0.0), inside=False)
    w.emit_box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02))
    for _ in range(4):
        w.step(1 / 240)
    w.clear()
    assert w.num_particles == 0 and w.time == 0.0 and w.step_count == 0 and len(w.positions()) == 0
    n = w.emit_box((0.0, 0.0, 0.0), (0.02, 0.02, 0.02))
    assert np.allclose(w.velocities(), 0.0)
    info = w.step(1 / 240)
    assert w.num_particles == n and info.max_speed < 0.1


def test_static_box_friction_is_one_number_or_one_per_face_of_a_container():
    w = FluidWorld(small_config())
    lo, hi = (-0.05, -0.05, -0.02), (0.05, 0.05, 0.1)
    for bad, inside in (
        ((1.0, 0.0), True),
        ((1.0,) * 6, False),
        (-1.0, True),
        ((1, 1, 0, 0, 1, float("nan")), True),
    ):
        with pytest.raises(ValueError, match="friction"):
            w.add_static_box_boundary(lo, hi, inside=inside, friction=bad)
    assert w.add_static_box_boundary(lo, hi, inside=True, friction=(1, 1, 0, 0, 1, 1)) == 0


def test_sorting_and_removing_particles_carries_their_warm_starts_along():
    """The cell sort (every step above a few thousand particles) and remove() move each particle's
    pressure and DFSPH warm starts with it, and a particle emitted into a freed slot starts from
    none: a warm start left behind would kick another particle with this one's pressure."""
    w = FluidWorld(small_config(solver=fluid.SolverKind.DFSPH, preset=presets.WATER))
    w.add_static_box_boundary((-0.05, -0.05, 0.0), (0.05, 0.05, 0.1), inside=True)
    n = w.emit_box((-0.02, -0.02, 0.0), (0.02, 0.02, 0.03))
    for _ in range(5):
        w.step(1 / 240)
    st = w._st

    def carried():
        """Each particle's (pressure, both warm starts), keyed by its exact position."""
        x, p, ks = st.x.to_numpy()[:n], st.p.to_numpy()[:n], st.kstore.to_numpy()[:, :n]
        return {tuple(x[k]): (p[k], ks[0, k], ks[1, k]) for k in range(len(x))}

    before = carried()
    warm = sum(ks > 0 for _, _, ks in before.values())
    assert len(before) == n and warm > n // 4  # the compressed part of the column has warm starts
    w._reorder()
    assert carried() == before
    gone = np.zeros(n, dtype=bool)
    gone[::3] = True
    n -= w.remove(gone)
    after = carried()
    assert len(after) == n and all(after[key] == before[key] for key in after)
    w.emit_points(np.array([[0.04, 0.04, 0.08]]))
    assert st.p.to_numpy()[n] == 0.0 and np.all(st.kstore.to_numpy()[:, n] == 0.0)
