"""The batter: the adapter between the kitchen and the SPH solver (fluid/).

Only this module imports ``fluid`` (and so taichi); a flip-only kitchen never loads it. The fluid world
holds the griddle as a static solid box and the cup as a moving rigid body sampled
with boundary particles in the cup frame (origin at the inside bottom centre, +z the axis). Every
command step (60 Hz) the fluid's cup is given the velocity that takes it to where the pybullet cup
will be at the end of the step (it never jumps), the fluid steps the command's duration (DFSPH, CFL
substeps) and its force and torque on the cup come back; the kitchen applies them at the cup origin
over the next physics steps, so a full cup is heavier and sloshing batter pushes it.

Particles are counted (once per command step) as in the cup (inside its cylinder), on the griddle
(over the griddle, below ``ON_GRIDDLE_HEIGHT``), spilled (below the griddle top outside it: they are
removed from the fluid and counted) or in flight (the rest, where faster than ``SLEEP_SPEED``: slower
ones cling, to the cup's outside or the griddle's edge, and would otherwise hold off the settling
while the fluid sleeps).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.config import BatterConfig, KitchenConfig
from sim.cup import Cup
from sim.transforms import conjugate, from_axis_angle, matrix, multiply, normalize, to_rotvec

CUP_WALL_FRICTION = 0.1
"""Scale of the fluid's viscous drag on the cup wall (0 free slip, 1 no-slip)."""
SLEEP_SPEED = 0.03
"""m/s; the fluid sleeps while its fastest particle is slower than this and the cup rests (a resting
batter's solver jitter is 1-3 cm/s)."""
SLEEP_CUP_SPEED = 0.002
"""m/s, the cup's speed below which it counts as resting."""
SLEEP_CUP_SPIN = 0.02
"""rad/s, the cup's angular speed below which it counts as resting."""
ON_GRIDDLE_HEIGHT = 0.025
"""m above the griddle top below which batter over the griddle counts as on it."""

_IDLE_WORLDS: dict[tuple, list] = {}
"""Emptied fluid worlds by (fluid config, griddle, cup): a Taichi world compiles its kernels once
(seconds), so a kitchen reset reuses the last episode's instead of building a new one. At most as
many are kept as batters were alive at once."""


def batter_solver_settings(bc: BatterConfig) -> dict[str, Any]:
    """The ``fluid.FluidConfig`` solver fields the kitchen's batter runs with (solver, substep,
    tolerances, gradient, viscosity solve), for the kitchen and for benchmarks of the game's pour."""
    import fluid

    return {
        "solver": fluid.SolverKind(bc.solver),
        "max_dt": bc.max_dt,
        "dfsph_tolerance": bc.tolerance,
        "dfsph_divergence_tolerance": bc.tolerance,
        "pcisph_tolerance": bc.tolerance,
        # a jet from 35 cm lands at ~2.6 m/s; the default 5 m/s lets a squeezed particle's kick run away
        "dfsph_max_correction_speed": 1.0,
        # half the iterations of the spiky default, for real time (the pour's RTF 1.42 -> 0.94 with
        # spiky); close pairs barely repel, so the batter packs a little denser at the cup's floor
        "dfsph_gradient": "poly6",
        # three Jacobi sweeps of the implicit viscosity, for real time: the converged CG solve (8
        # iterations at 1/120 s) cut the pour's RTF from 1.43 to 0.95; unconverged, the batter
        # spreads further than its viscosity says (the viscous preset 25 %)
        "viscosity_solver": "jacobi",
        "viscosity_max_iterations": 3,
    }


class Batter:
    """SPH batter filling ``cup`` (at rest, upright) to ``cfg.batter.fill_height``."""

    def __init__(self, cfg: KitchenConfig, cup: Cup):
        import fluid  # taichi is only imported when a kitchen pours

        bc, sc, cc = cfg.batter, cfg.scene, cfg.cup
        spacing = bc.spacing if bc.spacing > 0 else fluid.FluidConfig().spacing
        cup_points = fluid.sample_cylinder_cup(cc.radius, cc.height, spacing)
        # Allocated for what the cup holds (the grid's hash table and every array scale with it).
        capacity = math.ceil(math.pi * cc.radius**2 * bc.fill_height / spacing**3) + 64
        fcfg = fluid.FluidConfig(
            preset=fluid.presets.BATTER,
            particle_radius=0.5 * spacing,
            **batter_solver_settings(bc),
            domain_min=bc.domain_lo,
            domain_max=bc.domain_hi,
            capacity=capacity,
            boundary_capacity=len(cup_points),
            max_bodies=1,
        )
        gx, gy = sc.griddle_size
        self._key = (fcfg, gx, gy, sc.counter_top_z, cc.radius, cc.height)
        self.cup = cup
        self.cfg = cfg
        pooled = _IDLE_WORLDS.get(self._key)
        if pooled:  # a kitchen reset: the last episode's world, emptied, with its kernels compiled
            self.world = w = pooled.pop()
            self.cup_id = 0
        else:
            self.world = w = fluid.FluidWorld(fcfg)
            w.add_static_box_boundary(
                (-0.5 * gx, -0.5 * gy, sc.counter_top_z), (0.5 * gx, 0.5 * gy, 0.0), inside=False
            )
            # No counter boundary: batter that falls past the griddle is counted as spilled and
            # removed before it reaches the counter, and a counter wall under the cup would double
            # the boundary density at the cup's bottom.
            # A glazed cup: batter slips along its wall (the boundary's drag scale; 1 is no-slip).
            self.cup_id = w.add_rigid_body("cup", cup_points, friction=CUP_WALL_FRICTION)
            w.warm_up()  # compile now, at the kitchen's reset, not in the middle of the first pour
        self.spacing = float(w.spacing)
        self.particle_volume = float(w.particle_volume)
        self._sync_cup()
        origin, _ = cup.pose()
        # A full spacing clear of the cup's boundary particles (emit_cylinder keeps centres half a
        # spacing inside the radius): closer, the first step's pressure erupts out of the cup.
        self.initial_particles = w.emit_cylinder(
            origin + np.array([0.0, 0.0, self.spacing]), cc.radius - 0.5 * self.spacing, bc.fill_height
        )
        self.spilled = 0
        self.cooked = 0
        self.sleeping_steps = 0
        self._max_speed = np.inf
        self._wrench: tuple[np.ndarray, np.ndarray] | None = None

    def _cup_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The cup's origin (3,) m, quaternion wxyz, origin velocity (3,) m/s and spin (3,) rad/s."""
        origin, q = self.cup.pose()
        v_com, w = self.cup.velocity()
        com = np.array(self.cup.client.getBasePositionAndOrientation(self.cup.body)[0])
        return (
            origin,
            np.asarray(q, dtype=float),
            v_com + np.cross(w, origin - com),
            np.asarray(w, dtype=float),
        )

    def _sync_cup(self) -> None:
        """Place the fluid's cup at the cup's pose (a jump: only at rest, before the first step)."""
        self.world.set_body_state(self.cup_id, *self._cup_state())

    def _drive_cup(self, dt: float) -> None:
        """Give the fluid's cup the velocity that takes it from where it is to where the cup will be
        after dt s (pose moved on by its velocity), so its boundary never jumps.

        Placing it at the cup's pose instead would teleport it by the error of the last step's
        extrapolation (a grasp jolts the cup by ~1 rad/s within a command: ~2 mm, half a particle
        spacing, into the batter); the pressure solve would fling the overlapped particles out.
        """
        origin, q, v, w = self._cup_state()
        pos, quat = self.world.body_pose(self.cup_id)
        spin = float(np.linalg.norm(w))
        target = normalize(q)
        if spin * dt > 1e-12:
            target = multiply(from_axis_angle(w, spin * dt), target)
        rotvec = to_rotvec(normalize(multiply(target, conjugate(quat))))
        self.world.set_body_state(self.cup_id, pos, quat, v + (origin - pos) / dt, rotvec / dt)

    def step(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Move the cup boundary to the cup's pose, step the fluid ``dt`` s; returns the fluid's force (3,)
        N and torque (3,) N m on the cup about its origin, world frame.

        The fluid sleeps (is not stepped, its last wrench stands) while the cup is at rest and every
        particle moves slower than ``SLEEP_SPEED``: nothing would change, as pybullet's resting bodies.
        """
        v, w = self.cup.velocity()
        resting = float(np.linalg.norm(v)) < SLEEP_CUP_SPEED and float(np.linalg.norm(w)) < SLEEP_CUP_SPIN
        if resting and self._max_speed < SLEEP_SPEED and self._wrench is not None:
            self.sleeping_steps += 1
            return self._wrench
        self._drive_cup(dt)
        info = self.world.step(dt)
        self._max_speed = float(info.max_speed)
        self._wrench = self.world.body_wrench(self.cup_id)
        return self._wrench

    def _classify(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        p = self.world.positions()
        origin, q = self.cup.pose()
        local = (p - origin) @ matrix(q)  # rows: R^T (p - origin), the cup frame
        cc = self.cfg.cup
        r = np.hypot(local[:, 0], local[:, 1])
        in_cup = (
            (r < cc.radius + cc.wall + self.spacing)
            & (local[:, 2] > -2.0 * self.spacing)
            & (local[:, 2] < cc.height + self.spacing)
        )
        gx, gy = self.cfg.scene.griddle_size
        over = (np.abs(p[:, 0]) <= 0.5 * gx) & (np.abs(p[:, 1]) <= 0.5 * gy)
        on_griddle = over & (p[:, 2] < ON_GRIDDLE_HEIGHT) & ~in_cup
        spilled = ~over & (p[:, 2] < -0.004) & ~in_cup
        return p, in_cup, on_griddle, spilled

    def counts(self) -> tuple[int, int, int, int, float]:
        """(in cup, on griddle, spilled so far, in flight, mean speed on the griddle m/s); removes the
        newly spilled particles from the fluid."""
        _, in_cup, on_griddle, spilled = self._classify()
        if np.any(spilled):
            self.spilled += self.world.remove(spilled)
            _, in_cup, on_griddle, _ = self._classify()
        speeds = np.linalg.norm(self.world.velocities(), axis=1)
        speed = float(speeds[on_griddle].mean()) if np.any(on_griddle) else 0.0
        in_flight = int(np.sum(~in_cup & ~on_griddle & (speeds >= SLEEP_SPEED)))
        return int(in_cup.sum()), int(on_griddle.sum()), self.spilled, in_flight, speed

    def positions(self) -> np.ndarray:
        """All particle positions (n, 3) m, world frame (for a viewer)."""
        return self.world.positions()

    def griddle_positions(self) -> np.ndarray:
        """Positions (n, 3) m of the particles on the griddle."""
        p, _, on_griddle, _ = self._classify()
        return p[on_griddle]

    def remove_griddle(self) -> int:
        """Remove the particles on the griddle (they became the pancake); returns how many."""
        _, _, on_griddle, _ = self._classify()
        n = self.world.remove(on_griddle)
        self.cooked += n
        return n

    def close(self) -> None:
        """Empty the fluid and keep its world for the next batter of the same configuration."""
        if self.world is not None:
            self.world.clear()
            _IDLE_WORLDS.setdefault(self._key, []).append(self.world)
            self.world = None
