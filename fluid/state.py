"""Device state of one fluid world: every Taichi field, allocated once at capacity.

Fields live in their own ``ti.FieldsBuilder`` tree, so each :class:`fluid.FluidWorld` owns its data
and frees it with :meth:`FluidState.destroy`; many worlds can be created in one process. Constants of
the world (kernel radius, particle mass, material) are plain attributes that the kernels of the
solver classes (``ti.data_oriented``) read at compile time.
"""

from __future__ import annotations

import math

import taichi as ti

from .config import FluidConfig
from .walls import MAX_BOXES


@ti.data_oriented
class GridFields:
    """Counting-sort hash grid over one particle set (see :mod:`fluid.grid`)."""

    def __init__(self, fb: ti.FieldsBuilder, capacity: int):
        bits = max(10, math.ceil(math.log2(2 * capacity)))
        self.num_buckets = 1 << bits
        self.shift = 32 - bits
        self.lin_of = ti.field(ti.i32)  # (capacity,) linear cell index per particle
        self.slot = ti.field(ti.i32)  # (capacity,) rank of the particle within its bucket
        self.order = ti.field(ti.i32)  # (capacity,) particle indices sorted by bucket
        self.counts = ti.field(ti.i32)  # (buckets,) particles per bucket (kept zero between uses)
        self.starts = ti.field(ti.i32)  # (buckets + 1,) first entry of each bucket in `order`
        self.sorted_lin = ti.field(ti.i32)  # (capacity,) lin_of in sorted order (contiguous scans)
        self.sorted_x = ti.Vector.field(3, ti.f32)  # (capacity,) positions in sorted order [m]
        fb.dense(ti.i, capacity).place(self.lin_of, self.slot, self.order, self.sorted_lin, self.sorted_x)
        fb.dense(ti.i, self.num_buckets).place(self.counts)
        fb.dense(ti.i, self.num_buckets + 1).place(self.starts)


@ti.data_oriented
class FluidState:
    """All fields of a world. Shapes: fluid (capacity,), boundary (boundary_capacity,), bodies (max_bodies,)."""

    def __init__(self, cfg: FluidConfig, mass: float, wall_scale: float):
        pre = cfg.preset
        # compile-time constants of this world
        self.h = float(cfg.support_radius)  # [m]
        self.mass = float(mass)  # [kg]
        self.wall_scale = float(wall_scale)  # lattice calibration of the analytic walls [1]
        self.rho0 = float(pre.rest_density)  # [kg/m^3]
        self.mu = float(pre.viscosity)  # [Pa s]
        self.sigma = float(pre.surface_tension)  # [N/m]
        self.stiffness = float(pre.stiffness)  # [m^2/s^2]
        self.threshold = float(cfg.surface_threshold / cfg.support_radius)  # [1/m]
        self.gravity = tuple(float(g) for g in cfg.gravity)  # [m/s^2]
        self.margin = float(cfg.wall_margin) * float(cfg.particle_radius)  # wall projection margin [m]
        self.dom_lo = tuple(float(v) for v in cfg.domain_min)
        self.dom_hi = tuple(float(v) for v in cfg.domain_max)
        self.inv_cell = 1.0 / self.h
        self.dims = tuple(int(d) for d in cfg.grid_dims)
        self.max_nb = int(cfg.max_neighbors)
        self.max_bnb = int(cfg.max_boundary_neighbors)
        cap, bcap, nbod = cfg.capacity, cfg.boundary_capacity, cfg.max_bodies

        fb = ti.FieldsBuilder()
        v3 = lambda: ti.Vector.field(3, ti.f32)  # noqa: E731
        # fluid particles
        self.x, self.v, self.acc, self.ap = v3(), v3(), v3(), v3()  # m, m/s, m/s^2, m/s^2
        self.rho, self.p = ti.field(ti.f32), ti.field(ti.f32)  # kg/m^3, Pa
        self.pbar = ti.field(ti.f32)  # boundary pressure extrapolated from the neighbours [Pa]
        self.pdelta = ti.field(ti.f32)  # PCISPH per-particle correction factor [Pa m^3/kg]
        self.nbc, self.bnbc = ti.field(ti.i32), ti.field(ti.i32)  # neighbour counts
        self.vstar, self.vbnd = v3(), v3()  # implicit viscosity: explicit velocity, boundary term [m/s]
        self.ncol = v3()  # colour-field gradient [1/m]
        self.vdiag = ti.field(ti.f32)  # implicit viscosity: diagonal coefficient [1]
        fb.dense(ti.i, cap).place(
            self.x, self.v, self.acc, self.ap, self.rho, self.p, self.pbar, self.pdelta, self.nbc, self.bnbc, self.vstar, self.vbnd, self.ncol,
            self.vdiag,
        )  # fmt: skip
        self.xp = v3()  # (2, capacity) predicted positions, double buffered (PCISPH) [m]
        self.vit = v3()  # (2, capacity) viscosity Jacobi iterates, double buffered [m/s]
        fb.dense(ti.ij, (2, cap)).place(self.xp, self.vit)
        self.nbl, self.bnbl = ti.field(ti.i32), ti.field(ti.i32)  # neighbour lists
        fb.dense(ti.ij, (cap, self.max_nb)).place(self.nbl)
        fb.dense(ti.ij, (cap, self.max_bnb)).place(self.bnbl)
        # boundary particles (Akinci et al. 2012)
        self.bx, self.bv, self.bx_body = v3(), v3(), v3()  # world m, world m/s, body-frame m
        self.bpsi, self.bbody = ti.field(ti.f32), ti.field(ti.i32)  # psi = rho0 V_b [kg], body id
        fb.dense(ti.i, bcap).place(self.bx, self.bv, self.bx_body, self.bpsi, self.bbody)
        # bodies: pose at the start of the step, velocity, wrench accumulators
        self.body_pos, self.body_lin, self.body_ang = v3(), v3(), v3()  # m, m/s, rad/s
        self.body_force, self.body_torque = v3(), v3()  # N, N m
        self.body_cur = v3()  # body origin at the current substep [m]
        self.body_rot = ti.Matrix.field(3, 3, ti.f32)
        self.body_friction = ti.field(ti.f32)
        fb.dense(ti.i, nbod).place(
            self.body_pos, self.body_lin, self.body_ang, self.body_force, self.body_torque, self.body_cur,
            self.body_rot, self.body_friction,
        )  # fmt: skip
        # static boxes
        self.box_lo, self.box_hi = v3(), v3()
        self.box_kind, self.box_friction = ti.field(ti.i32), ti.field(ti.f32)
        fb.dense(ti.i, MAX_BOXES).place(self.box_lo, self.box_hi, self.box_kind, self.box_friction)
        # scalars: [0] number of boxes
        self.meta = ti.field(ti.i32)
        fb.dense(ti.i, 2).place(self.meta)
        # reductions: see fluid.wcsph / fluid.pcisph
        self.red = ti.field(ti.f32)  # [0] vmax [1] sum err [2] max err [3] bad (as f32) ...
        self.bad = ti.field(ti.i32)  # [0] first non-finite particle [1] largest neighbour count
        self.step_stats = ti.field(ti.f32)  # [0] max err [1] max mean err over the substeps of a step
        fb.dense(ti.i, 8).place(self.red, self.bad, self.step_stats)
        self.grid = GridFields(fb, cap)
        self.bgrid = GridFields(fb, bcap)
        self._tree = fb.finalize()
        self.bad.fill(0)
        self.bad[0] = 2147483647

    def destroy(self) -> None:
        """Free the device memory of this world (the world is unusable afterwards)."""
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None
