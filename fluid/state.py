"""Device state of one fluid world: every Taichi field, allocated once at capacity.

Fields live in their own ``ti.FieldsBuilder`` tree, so each :class:`fluid.FluidWorld` owns its data
and frees it with :meth:`FluidState.destroy`; many worlds can be created in one process. Constants of
the world (kernel radius, particle mass, material) are plain attributes that the kernels of the
solver classes (``ti.data_oriented``) read at compile time.
"""

import math

import taichi as ti

from .backend import num_threads
from .config import FluidConfig
from .walls import MAX_BOXES


def _each(fb: ti.FieldsBuilder, axes, shape, *fields) -> None:
    """Place every field in its own dense array (structure of arrays): the neighbour loops read a few
    fields of many particles, so each cache line then holds only data that is used."""
    for f in fields:
        fb.dense(axes, shape).place(f)


@ti.data_oriented
class GridFields:
    """Counting-sort hash grid over one particle set (see :mod:`fluid.grid`)."""

    def __init__(self, fb: ti.FieldsBuilder, capacity: int):
        bits = max(10, math.ceil(math.log2(2 * capacity)))
        self.num_buckets = 1 << bits
        self.lin_of = ti.field(ti.i32)  # (capacity,) linear cell index per particle
        self.slot = ti.field(ti.i32)  # (capacity,) rank of the particle within its bucket
        self.order = ti.field(ti.i32)  # (capacity,) particle indices sorted by bucket
        self.counts = ti.field(ti.i32)  # (buckets,) particles per bucket (kept zero between uses)
        self.starts = ti.field(ti.i32)  # (buckets + 1,) first entry of each bucket in `order`
        self.sorted_lin = ti.field(ti.i32)  # (capacity,) lin_of in sorted order (contiguous scans)
        self.sorted_x = ti.Vector.field(3, ti.f32)  # (capacity,) positions in sorted order [m]
        for f in (self.lin_of, self.slot, self.order):
            fb.dense(ti.i, capacity).place(f)
        fb.dense(ti.i, capacity).place(self.sorted_lin, self.sorted_x)  # scanned together
        fb.dense(ti.i, self.num_buckets).place(self.counts)
        fb.dense(ti.i, self.num_buckets + 1).place(self.starts)


@ti.data_oriented
class FluidState:
    """All fields of a world. Shapes: fluid (capacity,), boundary (boundary_capacity,), bodies (max_bodies,)."""

    def __init__(self, cfg: FluidConfig, mass: float, wall_scale: float, grad_scale: float, arch: str):
        pre = cfg.preset
        # compile-time constants of this world
        self.h = float(cfg.support_radius)  # [m]
        self.mass = float(mass)  # [kg]
        self.wall_scale = float(wall_scale)  # lattice calibration of the analytic walls [1]
        self.grad_scale = float(grad_scale)  # lattice calibration of the pressure gradient [1]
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
        self.max_correction_speed = float(cfg.dfsph_max_correction_speed)  # [m/s]
        self.dfsph_spiky = cfg.dfsph_gradient == "spiky"
        # One CPU thread: run every loop serially on the calling thread. A parallel loop hands its
        # work to the thread pool even for one thread, a wake-up per loop (several per substep) that
        # costs more than a thousand particles' work on a loaded machine.
        self.serial = arch == "cpu" and num_threads() == 1
        cap, bcap, nbod = cfg.capacity, cfg.boundary_capacity, cfg.max_bodies

        fb = ti.FieldsBuilder()
        v3 = lambda: ti.Vector.field(3, ti.f32)  # noqa: E731
        # fluid particles
        self.x, self.v, self.acc, self.ap = v3(), v3(), v3(), v3()  # m, m/s, m/s^2, m/s^2
        self.rho, self.p = ti.field(ti.f32), ti.field(ti.f32)  # kg/m^3, Pa
        self.pbar = ti.field(ti.f32)  # boundary pressure extrapolated from the neighbours [Pa]
        self.pdelta = ti.field(ti.f32)  # PCISPH per-particle correction factor [Pa m^3/kg]
        self.rho_start = ti.field(ti.f32)  # PCISPH: density at the substep's start [kg/m^3]
        self.nbc, self.bnbc = ti.field(ti.i32), ti.field(ti.i32)  # neighbour counts
        self.vstar, self.vbnd = v3(), v3()  # implicit viscosity: explicit velocity, boundary term [m/s]
        self.vvis = v3()  # implicit viscosity: the solve's iterate, the velocity after it [m/s]
        self.cg_r, self.cg_p, self.cg_ap = v3(), v3(), v3()  # its CG residual, direction, A p [m/s]
        self.ncol = v3()  # colour-field gradient [1/m]
        self.vdiag = ti.field(ti.f32)  # implicit viscosity: diagonal coefficient [1]
        # DFSPH: factor alpha [m^5/kg], walls' density gradient as the kick applies it and as the rate
        # sees it [kg/m^4], in the divergence solve (0/1), stiffness of the current iteration and its
        # sum over the solve [m^2/s^2]
        self.alpha, self.gwall, self.gwall_rate = ti.field(ti.f32), v3(), v3()
        self.div_on = ti.field(ti.i32)
        self.kap, self.ksum = ti.field(ti.f32), ti.field(ti.f32)
        self.kr = ti.field(ti.f32)  # DFSPH: kap / rho of the current iteration, what a kick applies
        _each(fb, ti.i, cap,
            self.x, self.v, self.acc, self.ap, self.rho, self.p, self.pbar, self.pdelta, self.rho_start, self.nbc, self.bnbc, self.vstar, self.vbnd, self.ncol,
            self.vdiag, self.alpha, self.gwall, self.gwall_rate, self.div_on, self.kap, self.ksum, self.kr, self.vvis, self.cg_r,
            self.cg_p, self.cg_ap,
        )  # fmt: skip
        self.xp = v3()  # (2, capacity) predicted positions, double buffered (PCISPH) [m]
        self.kstore = ti.field(ti.f32)  # (2, capacity) DFSPH warm start: [0] divergence, [1] density solve
        _each(fb, ti.ij, (2, cap), self.xp, self.kstore)  # (kappa dt^2) [kg/m^3 m^5/kg]
        self.nbl, self.bnbl = ti.field(ti.i32), ti.field(ti.i32)  # neighbour lists
        # one slot more than a list holds: the neighbour search writes every candidate there first
        fb.dense(ti.ij, (cap, self.max_nb + 1)).place(self.nbl)
        fb.dense(ti.ij, (cap, self.max_bnb + 1)).place(self.bnbl)
        # DFSPH: per fluid pair (i, nbl[i, k]), the kick's m grad W_ij / (x_i - x_j), fixed over a substep [kg/m^5]
        self.nbw = ti.field(ti.f32)
        fb.dense(ti.ij, (cap, self.max_nb)).place(self.nbw)
        # boundary particles (Akinci et al. 2012)
        self.bx, self.bv, self.bx_body = v3(), v3(), v3()  # world m, world m/s, body-frame m
        self.bpsi, self.bbody = ti.field(ti.f32), ti.field(ti.i32)  # psi = rho0 V_b [kg], body id
        _each(fb, ti.i, bcap, self.bx, self.bv, self.bx_body, self.bpsi, self.bbody)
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
        self.box_kind, self.box_friction = ti.field(ti.i32), ti.field(ti.f32)  # friction per face (6)
        fb.dense(ti.i, MAX_BOXES).place(self.box_lo, self.box_hi, self.box_kind)
        fb.dense(ti.ij, (MAX_BOXES, 6)).place(self.box_friction)
        # scalars: [0] number of boxes
        self.meta = ti.field(ti.i32)
        fb.dense(ti.i, 2).place(self.meta)
        # the substep's statistics (fluid.stages.integrate)
        self.red = ti.field(ti.f32)  # [0] max speed [2] max relative compression of a substep
        self.bad = ti.field(ti.i32)  # [0] first non-finite particle [1] largest neighbour count
        self.step_stats = ti.field(ti.f32)  # [0] max err [1] max mean err over the substeps of a step
        fb.dense(ti.i, 8).place(self.red, self.bad, self.step_stats)
        self.grid = GridFields(fb, cap)
        self.bgrid = GridFields(fb, bcap)
        self._tree = fb.finalize()
        self.bad.fill(0)
        self.bad[0] = 2147483647

    @ti.kernel
    def begin_step(self, bodies: ti.types.ndarray(dtype=ti.f32, ndim=2), nbodies: ti.i32):
        """Upload the bodies' poses and velocities (rows: position 3, rotation matrix 9 row-major,
        linear 3, angular velocity 3) and zero the step's wrench and statistics: one launch."""
        ti.loop_config(serialize=True)  # a few bodies: not worth waking the thread pool
        for k in range(nbodies):
            self.body_pos[k] = ti.Vector([bodies[k, 0], bodies[k, 1], bodies[k, 2]])
            for a, b in ti.static(ti.ndrange(3, 3)):  # the 3x3 entries of a matrix, not a neighbour loop
                self.body_rot[k][a, b] = bodies[k, 3 + 3 * a + b]
            self.body_lin[k] = ti.Vector([bodies[k, 12], bodies[k, 13], bodies[k, 14]])
            self.body_ang[k] = ti.Vector([bodies[k, 15], bodies[k, 16], bodies[k, 17]])
            self.body_force[k] = ti.Vector([0.0, 0.0, 0.0])
            self.body_torque[k] = ti.Vector([0.0, 0.0, 0.0])
        ti.loop_config(serialize=True)
        for k in range(3):
            self.step_stats[k] = 0.0

    @ti.kernel
    def end_step(self, out: ti.types.ndarray(dtype=ti.f32, ndim=1), nbodies: ti.i32):
        """Download the step's statistics (out[0:3]) and the bodies' wrench (out[3 + 6k : 9 + 6k]:
        force, torque): one launch."""
        ti.loop_config(serialize=True)
        for k in range(3):
            out[k] = self.step_stats[k]
        ti.loop_config(serialize=True)
        for k in range(nbodies):
            for a in ti.static(range(3)):
                out[3 + 6 * k + a] = self.body_force[k][a]
                out[6 + 6 * k + a] = self.body_torque[k][a]

    @ti.kernel
    def read_xv(
        self, x: ti.types.ndarray(dtype=ti.f32, ndim=2), v: ti.types.ndarray(dtype=ti.f32, ndim=2), n: ti.i32
    ):
        """Copy the first n positions and velocities into (n, 3) host arrays: one launch."""
        ti.loop_config(serialize=self.serial)
        for i in range(n):
            for a in ti.static(range(3)):
                x[i, a] = self.x[i][a]
                v[i, a] = self.v[i][a]

    def destroy(self) -> None:
        """Free the device memory of this world (the world is unusable afterwards)."""
        if self._tree is not None:
            self._tree.destroy()
            self._tree = None
