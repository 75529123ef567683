"""FluidWorld: the SPH fluid the kitchen steps, moves boundaries in, and reads back.

Frames and units: world frame, z up, SI (m, s, kg); quaternions wxyz. All device arrays are
allocated once at their capacity when the world is created, so many worlds can live in one process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from . import bodies as _b
from .backend import init_backend
from .config import FluidConfig, SolverKind
from .dfsph import DFSPHSolver
from .errors import NonFiniteStateError
from .kernels import lattice_offsets, poly6_np, spiky_grad_np
from .pcisph import PCISPHSolver
from .state import FluidState
from .walls import INSIDE, MAX_BOXES, SOLID, box_distance_np
from .wcsph import WCSPHSolver


@dataclass(frozen=True)
class StepInfo:
    """What one :meth:`FluidWorld.step` did.

    Density errors are relative compressions ``max(rho - rho0, 0) / rho0`` [1]: for WCSPH of the
    summed density at the start of each substep, for PCISPH of the last predicted density.
    """

    substeps: int
    dt_min: float  # smallest substep [s]
    dt_max: float  # largest substep [s]
    max_density_error: float  # largest over particles and substeps [1]
    mean_density_error: float  # largest over substeps of the mean over particles [1]
    max_speed: float  # largest particle speed at the end [m/s]
    solver_iterations: int  # PCISPH correction iterations summed over substeps (0 for WCSPH)
    max_neighbors: int  # largest neighbour count seen (> config.max_neighbors means some were dropped)


def _as_vec3(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return a


def _face_frictions(friction, inside: bool) -> np.ndarray:
    """Per-face wall friction (6,) of a static box from one number or, for a container, six [1]."""
    f = np.asarray(friction, dtype=np.float64).reshape(-1)
    if f.shape not in ((1,), (6,)) or (f.shape == (6,) and not inside):
        raise ValueError(
            f"friction must be a number (or, for a container, 6 numbers: -x, +x, -y, +y, -z, +z), got {friction!r}"
        )
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError(f"friction must be finite numbers >= 0, got {friction!r}")
    return np.broadcast_to(f, (6,))


def _lattice_box(lo: np.ndarray, hi: np.ndarray, spacing: float) -> np.ndarray:
    counts = np.floor((hi - lo) / spacing + 1e-6).astype(int)
    if np.any(counts < 1):
        raise ValueError(
            f"box {lo.tolist()}..{hi.tolist()} is thinner than the particle spacing {spacing} m on some axis"
        )
    axes = [lo[a] + spacing * (0.5 + np.arange(counts[a])) for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _wall_scale(spacing: float, h: float, lattice_w: float) -> float:
    """Scale of the analytic wall support so the first lattice layer next to a face has rho0.

    The layer sits half a spacing from the face; the lattice sum over its half-space neighbourhood
    misses ``1 - sum/lattice_w`` of the bulk density, which the wall must supply (fluid.forces).
    """
    k = math.ceil(h / spacing) + 1
    g = np.arange(-k, k + 1) * spacing
    zs = (np.arange(0, k + 1) + 0.5) * spacing
    pts = np.stack(np.meshgrid(g, g, zs, indexing="ij"), axis=-1).reshape(-1, 3)
    r = np.linalg.norm(pts - np.array([0.0, 0.0, 0.5 * spacing]), axis=1)
    missing = 1.0 - poly6_np(r, h).sum() / lattice_w
    d, c = 0.5 * spacing, 315.0 / (256.0 * h**9)
    f = lambda z: h**8 * z - 4 / 3 * h**6 * z**3 + 6 / 5 * h**4 * z**5 - 4 / 7 * h**2 * z**7 + z**9 / 9  # noqa: E731
    return float(missing / (c * (f(h) - f(d))))


def _gradient_scale(spacing: float, h: float, lattice_w: float) -> float:
    """Scale of the spiky gradient in the pressure force so that the discrete gradient of a linear
    field is exact on the emission lattice [1].

    ``sum_j V_j (x_j - x_i) (grad W_ij)^T`` is the identity for the continuous kernel, but its lattice
    sum with a 2-spacing support is 0.947 I: a column then needs a 5 % steeper pressure, and the
    disordered packing a resting column settles into needed 15 %. As the particle mass makes the
    summed density exact on the lattice, this makes the summed pressure gradient exact there.
    """
    off = lattice_offsets(spacing, h)
    g = spiky_grad_np(off, h)  # off = x_i - x_j
    m_zz = -np.sum(off[:, 2] * g[:, 2]) / lattice_w  # V_j = 1 / lattice_w (mass / rho0)
    return float(1.0 / m_zz)


# Every world's device state and solver, kept alive for the process's lifetime: Taichi keys the
# kernels it compiled for a ``ti.data_oriented`` object by the object's id, so a new object that
# reused a freed one's id would run the old kernels on the old (destroyed) fields. The fields
# themselves are freed by close(); only these small Python shells stay.
_KEEP_ALIVE: list[object] = []

_REORDER_MIN = 4000  # particles above which each step sorts them by cell (below, all fits in cache)
_MAX_SUBSTEPS = 100_000  # per step; beyond this a CFL-adaptive step is a runaway


class FluidWorld:
    """An SPH fluid (WCSPH, PCISPH or DFSPH) with static analytic walls and moving rigid bodies.

    Typical use by the kitchen (240 Hz)::

        world = FluidWorld(FluidConfig(preset=presets.BATTER))
        world.add_static_box_boundary((-0.5, -0.5, -0.1), (0.5, 0.5, 0.6), inside=True)   # kitchen
        world.add_static_box_boundary((-0.2, -0.2, -0.02), (0.2, 0.2, 0.0), inside=False)  # griddle
        cup = world.add_rigid_body("cup", sample_cylinder_cup(0.04, 0.1, world.spacing))
        world.set_body_state(cup, pos, quat_wxyz, v, omega)
        world.emit_cylinder(base_centre, 0.04, 0.02)
        info = world.step(1 / 240)
        force, torque = world.body_wrench(cup)
    """

    def __init__(self, config: FluidConfig):
        if not isinstance(config, FluidConfig):
            raise ValueError(f"config must be a FluidConfig, got {type(config).__name__}")
        self.arch = init_backend(config.arch)
        self.config = cfg = config
        pre = cfg.preset
        self.rest_density = pre.rest_density
        self.spacing = cfg.spacing
        self.support_radius = h = cfg.support_radius
        # Mass such that a particle inside a full emission lattice has exactly rho0 (eq. 4).
        lattice_w = poly6_np(np.linalg.norm(lattice_offsets(cfg.spacing, h), axis=1), h).sum()
        self._mass = float(pre.rest_density / lattice_w)
        # the pressure force's spiky gradient is this times the kernel's (fluid.forces.pressure_grad) [1]
        self.pressure_gradient_scale = _gradient_scale(cfg.spacing, h, lattice_w)
        self._st = FluidState(
            cfg, self._mass, _wall_scale(cfg.spacing, h, lattice_w), self.pressure_gradient_scale, self.arch
        )
        visc = (cfg.viscosity_solver, cfg.viscosity_tolerance, cfg.viscosity_max_iterations)
        if cfg.solver is SolverKind.WCSPH:
            self._solver: WCSPHSolver = WCSPHSolver(self._st, visc)
        elif cfg.solver is SolverKind.DFSPH:
            self._solver = DFSPHSolver(
                self._st, visc, cfg.spacing, cfg.dfsph_tolerance, cfg.dfsph_divergence_tolerance,
                (cfg.dfsph_divergence_min_iterations, cfg.dfsph_min_iterations), cfg.dfsph_max_iterations,
            )  # fmt: skip
        else:
            self._solver = PCISPHSolver(
                self._st, visc, cfg.spacing, cfg.pcisph_tolerance, cfg.pcisph_min_iterations,
                cfg.pcisph_max_iterations,
            )  # fmt: skip
        _KEEP_ALIVE.extend((self._st, self._solver))
        bcap = cfg.boundary_capacity
        self._bx_body_host = np.zeros((bcap, 3), dtype=np.float32)
        self._bbody_host = np.zeros(bcap, dtype=np.int32)
        self._bpsi_host = np.zeros(bcap, dtype=np.float32)
        self._bodies: list[_b.BodyState] = []
        self._wrench = np.zeros((cfg.max_bodies, 2, 3))
        self._body_rows = np.zeros((cfg.max_bodies, 18), dtype=np.float32)  # see _place_bodies
        self._step_out = np.zeros(3 + 6 * cfg.max_bodies, dtype=np.float32)  # see FluidState.end_step
        self._boxes: list[tuple[np.ndarray, np.ndarray, int]] = []  # lo, hi, kind
        self._n = 0
        self._nb = 0
        self._xv: tuple[np.ndarray, np.ndarray] | None = None  # see _read_xv
        self._vmax = 0.0
        self._last_dt = 0.0
        self.time = 0.0  # simulated time [s]
        self.step_count = 0  # number of step() calls

    def clear(self) -> None:
        """Remove every particle and forget the motion (time, speeds, the solvers' warm starts);
        static boxes and bodies stay. Reusing a world this way skips compiling its kernels again."""
        self._n = 0
        self._xv = None
        self._vmax = self._last_dt = 0.0
        self.time = 0.0
        self.step_count = 0
        for f in (self._st.kstore, self._st.p, self._st.v):
            f.fill(0.0)

    def close(self) -> None:
        """Free this world's device memory now (otherwise when it is garbage collected)."""
        self._st.destroy()

    # ------------------------------------------------------------------ properties
    @property
    def num_particles(self) -> int:
        """Number of fluid particles."""
        return self._n

    @property
    def particle_mass(self) -> float:
        """Mass of one fluid particle [kg] (calibrated so a full lattice neighbourhood has rho0)."""
        return self._mass

    @property
    def particle_volume(self) -> float:
        """Rest volume of one particle, m / rho0 [m^3]."""
        return self._mass / self.rest_density

    @property
    def num_boundary_particles(self) -> int:
        return self._nb

    # ------------------------------------------------------------------ boundaries
    def add_static_box_boundary(self, lo, hi, inside: bool = True, friction=1.0) -> int:
        """Add an analytic static box boundary with density support; returns its index.

        Args:
            lo, hi: (3,) corners [m], world frame, axis aligned.
            inside: True keeps the fluid inside the box (the kitchen box); False keeps it outside a
                solid box (the griddle plate).
            friction: scale of the wall's viscous drag (0 free slip, 1 no-slip with the fluid's
                viscosity); a container also takes one per face, (6,) in the order -x, +x, -y, +y,
                -z, +z (e.g. free-slip side walls of a thin slab that stands in for a 2D flow).
        """
        lo_a, hi_a = _as_vec3("lo", lo), _as_vec3("hi", hi)
        if np.any(hi_a <= lo_a):
            raise ValueError(f"hi must exceed lo on every axis, got lo={lo_a.tolist()} hi={hi_a.tolist()}")
        faces = _face_frictions(friction, inside)
        if self._n:
            d = box_distance_np(self.positions(), lo_a, hi_a, INSIDE if inside else SOLID)
            if np.any(d < 0.5 * self.config.particle_radius):
                raise ValueError("the new static box overlaps existing fluid particles; add boundaries first")
        if len(self._boxes) >= MAX_BOXES:
            raise ValueError(f"at most {MAX_BOXES} static boxes are supported")
        k = len(self._boxes)
        kind = INSIDE if inside else SOLID
        st = self._st
        st.box_lo[k] = lo_a.tolist()
        st.box_hi[k] = hi_a.tolist()
        st.box_kind[k] = kind
        for f in range(6):
            st.box_friction[k, f] = float(faces[f])
        st.meta[0] = k + 1
        self._boxes.append((lo_a, hi_a, kind))
        return k

    def add_rigid_body(self, name: str, points_body: np.ndarray, friction: float = 1.0) -> int:
        """Register a moving body by its boundary points (N,3) [m] in the body frame; returns its id.

        The points are sampled once (see :func:`sample_box_surface`, :func:`sample_cylinder_cup`);
        spacing should be at most the fluid particle spacing so the fluid cannot leak through.
        The body starts at the identity pose at rest; move it with :meth:`set_body_state`.
        """
        pts = np.asarray(points_body, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.all(np.isfinite(pts)):
            raise ValueError(f"points_body must be a non-empty finite (N,3) array, got shape {pts.shape}")
        if len(self._bodies) >= self.config.max_bodies:
            raise ValueError(f"at most config.max_bodies={self.config.max_bodies} rigid bodies")
        if self._nb + len(pts) > self.config.boundary_capacity:
            raise ValueError(
                f"body {name!r} needs {len(pts)} boundary particles but only "
                f"{self.config.boundary_capacity - self._nb} of config.boundary_capacity remain"
            )
        if not math.isfinite(friction) or friction < 0:
            raise ValueError(f"friction must be a finite number >= 0, got {friction!r}")
        bid = len(self._bodies)
        s, e = self._nb, self._nb + len(pts)
        self._bx_body_host[s:e] = pts
        self._bbody_host[s:e] = bid
        self._bpsi_host[s:e] = self.rest_density * _b.akinci_volumes(pts, self.support_radius)
        self._st.bx_body.from_numpy(self._bx_body_host)
        self._st.bbody.from_numpy(self._bbody_host)
        self._st.bpsi.from_numpy(self._bpsi_host)
        reach = float(np.linalg.norm(pts, axis=1).max())
        self._bodies.append(
            _b.BodyState(name=str(name), start=s, count=len(pts), friction=float(friction), reach=reach)
        )
        self._nb = e
        fr = np.zeros(self.config.max_bodies, dtype=np.float32)
        fr[: len(self._bodies)] = [b.friction for b in self._bodies]
        self._st.body_friction.from_numpy(fr)
        self._place_bodies(0.0)
        return bid

    def set_body_state(self, bid: int, position, quat_wxyz, linear_velocity, angular_velocity) -> None:
        """Set a body's pose and velocity (world frame: m, unit quaternion wxyz, m/s, rad/s)."""
        body = self._body(bid)
        q = np.asarray(quat_wxyz, dtype=np.float64).reshape(-1)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
            raise ValueError(f"quat_wxyz must be 4 finite numbers (w, x, y, z), got {quat_wxyz!r}")
        body.position = _as_vec3("position", position)
        body.quat_wxyz = q / np.linalg.norm(q)
        body.linear_velocity = _as_vec3("linear_velocity", linear_velocity)
        body.angular_velocity = _as_vec3("angular_velocity", angular_velocity)
        self._place_bodies(0.0)

    def body_pose(self, bid: int) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,) [m], unit quaternion wxyz (4,)): where the fluid's copy of the body is now
        (its last set pose moved on by its velocity over the steps since)."""
        body = self._body(bid)
        return body.position.copy(), body.quat_wxyz.copy()

    def _body(self, bid: int) -> _b.BodyState:
        if not isinstance(bid, int | np.integer) or not 0 <= bid < len(self._bodies):
            raise ValueError(f"unknown body id {bid!r} (have {len(self._bodies)} bodies)")
        return self._bodies[int(bid)]

    def body_wrench(self, bid: int) -> tuple[np.ndarray, np.ndarray]:
        """(force (3,) [N], torque (3,) [N m] about the body origin): the fluid's action on the body.

        World frame, averaged over the substeps of the last :meth:`step` (weighted by their length).
        """
        self._body(bid)
        return self._wrench[bid, 0].copy(), self._wrench[bid, 1].copy()

    def boundary_positions(self) -> np.ndarray:
        """Current world positions (nb,3) [m] of all rigid-body boundary particles."""
        pts = np.zeros((self._nb, 3))
        for body in self._bodies:
            pos, rot = body.pose_at(0.0)
            pts[body.start : body.start + body.count] = (
                self._bx_body_host[body.start : body.start + body.count] @ rot.T + pos
            )
        return pts

    def _place_bodies(self, tau: float) -> None:
        """Pack the bodies' poses (tau s into their motion) and velocities for
        :meth:`fluid.state.FluidState.begin_step`, which uploads them at the start of the next step
        (the solver moves the boundary particles from them every substep)."""
        for k, body in enumerate(self._bodies):
            pos, rot = body.pose_at(tau)
            row = self._body_rows[k]
            row[0:3], row[3:12] = pos, rot.reshape(-1)
            row[12:15], row[15:18] = body.linear_velocity, body.angular_velocity

    def _body_speed(self) -> float:
        best = 0.0
        for body in self._bodies:
            speed = np.linalg.norm(body.linear_velocity) + np.linalg.norm(body.angular_velocity) * body.reach
            best = max(best, float(speed))
        return best

    # ------------------------------------------------------------------ emission / removal
    def emit_box(self, lo, hi, velocity=(0.0, 0.0, 0.0)) -> int:
        """Fill the box [lo, hi] (m, world frame) with particles on a cubic lattice at the spacing.

        Particle centres sit half a spacing inside the box faces. Returns the number emitted.
        Raises ValueError if the box overlaps a boundary or the capacity would be exceeded.
        """
        lo_a, hi_a = _as_vec3("lo", lo), _as_vec3("hi", hi)
        if np.any(hi_a <= lo_a):
            raise ValueError(f"hi must exceed lo on every axis, got lo={lo_a.tolist()} hi={hi_a.tolist()}")
        pts = _lattice_box(lo_a, hi_a, self.spacing)
        vel = np.broadcast_to(_as_vec3("velocity", velocity), pts.shape)
        return self.emit_points(pts, vel)

    def emit_cylinder(self, base_center, radius: float, height: float, velocity=(0.0, 0.0, 0.0)) -> int:
        """Fill an upright (z-axis) cylinder with particles on the lattice; e.g. the inside of a cup.

        Args:
            base_center: (3,) centre of the bottom face [m], world frame.
            radius: radius [m]; particle centres stay half a spacing inside it.
            height: height [m].
        """
        c = _as_vec3("base_center", base_center)
        if not math.isfinite(radius) or radius <= 0 or not math.isfinite(height) or height <= 0:
            raise ValueError(f"radius and height must be finite numbers > 0, got {radius!r}, {height!r}")
        lo = c - np.array([radius, radius, 0.0])
        hi = c + np.array([radius, radius, height])
        pts = _lattice_box(lo, hi, self.spacing)
        rr = np.linalg.norm(pts[:, :2] - c[:2], axis=1)
        pts = pts[rr <= radius - 0.5 * self.spacing + 1e-9]
        if len(pts) == 0:
            raise ValueError(f"cylinder of radius {radius} m holds no particle at spacing {self.spacing} m")
        vel = np.broadcast_to(_as_vec3("velocity", velocity), pts.shape)
        return self.emit_points(pts, vel)

    def emit_points(self, points: np.ndarray, velocities: np.ndarray | None = None) -> int:
        """Add particles at points (N,3) [m] with velocities (N,3) [m/s] (None: at rest)."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
            raise ValueError(f"points must be a finite (N,3) array, got shape {pts.shape}")
        if velocities is None:
            vel = np.zeros_like(pts)
        else:
            vel = np.asarray(velocities, dtype=np.float64)
            if vel.shape != pts.shape or not np.all(np.isfinite(vel)):
                raise ValueError(f"velocities must be a finite array of shape {pts.shape}, got {vel.shape}")
        k = len(pts)
        if k == 0:
            return 0
        if self._n + k > self.config.capacity:
            raise ValueError(
                f"emitting {k} particles would exceed config.capacity={self.config.capacity} "
                f"({self._n} in use); raise the capacity"
            )
        self._check_overlap(pts)
        x, v = self._st.x.to_numpy(), self._st.v.to_numpy()
        x[self._n : self._n + k] = pts
        v[self._n : self._n + k] = vel
        self._st.x.from_numpy(x)
        self._st.v.from_numpy(v)
        self._n += k
        self._xv = None
        return k

    def _check_overlap(self, pts: np.ndarray) -> None:
        cfg = self.config
        lo, hi = np.array(cfg.domain_min), np.array(cfg.domain_max)
        out = np.flatnonzero(np.any((pts < lo) | (pts > hi), axis=1))
        if len(out):
            raise ValueError(f"point {out[0]} at {pts[out[0]].tolist()} lies outside the domain {lo}..{hi}")
        tol = 0.5 * cfg.particle_radius
        for w, (blo, bhi, kind) in enumerate(self._boxes):
            d = box_distance_np(pts, blo, bhi, kind)
            bad = np.flatnonzero(d < tol)
            if len(bad):
                what = "outside container" if kind == INSIDE else "inside solid"
                raise ValueError(
                    f"point {bad[0]} at {pts[bad[0]].tolist()} is {what} static box {w} "
                    f"({blo.tolist()}..{bhi.tolist()}), distance {d[bad[0]]:.4g} m < {tol:.4g} m"
                )
        if self._nb:
            dist, idx = cKDTree(self.boundary_positions()).query(pts)
            bad = np.flatnonzero(dist < 0.999 * cfg.particle_radius)
            if len(bad):
                body = int(self._bbody_host[idx[bad[0]]])
                raise ValueError(
                    f"point {bad[0]} at {pts[bad[0]].tolist()} is {dist[bad[0]]:.4g} m from a boundary "
                    f"particle of body {self._bodies[body].name!r} (< particle radius)"
                )

    def remove(self, mask: np.ndarray) -> int:
        """Remove the particles where mask (n,) bool is True; compacts the rest. Returns how many."""
        m = np.asarray(mask)
        if m.dtype != bool or m.shape != (self._n,):
            raise ValueError(f"mask must be a bool array of shape ({self._n},), got {m.dtype} {m.shape}")
        k = int(m.sum())
        if k == 0:
            return 0
        self._rearrange(np.flatnonzero(~m))
        self._n -= k
        self._xv = None
        return k

    def _rearrange(self, order: np.ndarray) -> None:
        """Move the state a particle carries from step to step (position, velocity, pressure, the
        DFSPH solves' warm starts) so that slot k holds particle ``order[k]``; the slots after
        ``len(order)`` are cleared, so that a particle emitted there starts without another's
        pressure or warm start."""
        st, k = self._st, len(order)
        for field in (st.x, st.v, st.p):
            a = field.to_numpy()
            a[:k] = a[order]
            a[k:] = 0.0
            field.from_numpy(a)
        ks = st.kstore.to_numpy()  # (2, capacity)
        ks[:, :k] = ks[:, order]
        ks[:, k:] = 0.0
        st.kstore.from_numpy(ks)

    # ------------------------------------------------------------------ read back
    def positions(self) -> np.ndarray:
        """Particle positions (n,3) float64 [m], world frame."""
        return self._read_xv()[0].astype(np.float64)

    def velocities(self) -> np.ndarray:
        """Particle velocities (n,3) float64 [m/s], world frame."""
        return self._read_xv()[1].astype(np.float64)

    def _read_xv(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities (n,3) float32, read in one launch and kept until the state changes
        (the kitchen reads both once per command)."""
        if self._xv is None:
            x = np.empty((self._n, 3), dtype=np.float32)
            v = np.empty((self._n, 3), dtype=np.float32)
            if self._n:
                self._st.read_xv(x, v, self._n)
            self._xv = (x, v)
        return self._xv

    def densities(self) -> np.ndarray:
        """Densities (n,) [kg/m^3] of the last substep (eq. 4; PCISPH: the last predicted density)."""
        return self._st.rho.to_numpy()[: self._n].astype(np.float64)

    def pressures(self) -> np.ndarray:
        """Pressures (n,) [Pa] of the last substep (WCSPH: k (rho - rho0)+; PCISPH: converged; DFSPH:
        kappa rho, both solves' stiffness)."""
        return self._st.p.to_numpy()[: self._n].astype(np.float64)

    def neighbor_lists(self) -> tuple[np.ndarray, np.ndarray]:
        """Fluid neighbour lists of the last substep (diagnostics): counts (n,) and indices (n, K).

        Row i lists, in its first ``counts[i]`` entries, the particles within the support radius of
        particle i at the start of that substep (i itself excluded).
        """
        c = self._st.nbc.to_numpy()[: self._n]
        return c, self._st.nbl.to_numpy()[: self._n]

    def mask_in_box(self, lo, hi) -> np.ndarray:
        """(n,) bool: particles with lo <= x <= hi (m, world frame)."""
        lo_a, hi_a = _as_vec3("lo", lo), _as_vec3("hi", hi)
        x = self.positions()
        return np.all((x >= lo_a) & (x <= hi_a), axis=1)

    def count_in_box(self, lo, hi) -> int:
        """Number of particles with lo <= x <= hi (m, world frame)."""
        return int(self.mask_in_box(lo, hi).sum())

    # ------------------------------------------------------------------ stepping
    def cfl_limit(self) -> float:
        """Largest stable substep [s] for the current state.

        min of: ``max_dt``; ``cfl * 2r / (v + c)`` (Courant, with v the fastest particle or body and c
        the WCSPH sound speed, 0 for PCISPH); the capillary limit ``sqrt(rho0 (2r)^3 / (2 pi sigma))``
        (Brackbill et al. 1992); for PCISPH ``pcisph_max_dt``. Viscosity is implicit and sets no limit.
        """
        cfg, pre = self.config, self.config.preset
        c = pre.sound_speed if cfg.solver is SolverKind.WCSPH else 0.0
        g = float(np.linalg.norm(cfg.gravity))
        v = max(self._vmax + g * self._last_dt, self._body_speed())
        lim = cfg.max_dt
        if cfg.solver is SolverKind.PCISPH:
            lim = min(lim, cfg.pcisph_max_dt)
        if v + c > 0:
            lim = min(lim, cfg.cfl * self.spacing / (v + c))
        if pre.surface_tension > 0:
            lim = min(
                lim, math.sqrt(pre.rest_density * self.spacing**3 / (2 * math.pi * pre.surface_tension))
            )
        return lim

    def step(self, dt: float, substeps: int | None = None) -> StepInfo:
        """Advance by dt [s]: CFL-adaptive substeps (``substeps=None``) or ``substeps`` equal ones.

        Moving bodies follow their last set pose and velocity during the step. Raises ValueError for
        a bad dt or fixed substeps longer than :meth:`cfl_limit`; NonFiniteStateError if the state
        becomes non-finite (naming the step, substep and particle).
        """
        if not isinstance(dt, int | float) or not math.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        if substeps is not None:
            if not isinstance(substeps, int) or isinstance(substeps, bool) or substeps < 1:
                raise ValueError(f"substeps must be an integer >= 1 or None, got {substeps!r}")
            lim = self.cfl_limit()  # equal substeps: the step's limit holds for all of them
            if dt / substeps > lim * (1 + 1e-6):
                need = math.ceil(dt / lim)
                raise ValueError(
                    f"substep dt/substeps = {dt / substeps:.4g} s exceeds the CFL limit {lim:.4g} s; "
                    f"use substeps >= {need} or substeps=None"
                )
        st = self._st
        if self._n > _REORDER_MIN:
            self._reorder()
        nbod = len(self._bodies)
        st.begin_step(self._body_rows, nbod)
        self._xv = None
        elapsed, k = 0.0, 0
        dts: list[float] = []
        self._solver.begin_step()
        while elapsed < dt * (1 - 1e-9):
            rem = dt - elapsed
            if substeps is not None:
                h_ = min(dt / substeps, rem)
            else:
                lim = self.cfl_limit()
                if rem / lim > _MAX_SUBSTEPS:
                    raise NonFiniteStateError(
                        f"step {self.step_count}: the CFL limit {lim:.3g} s needs more than {_MAX_SUBSTEPS} "
                        f"substeps (max speed {self._vmax:.3g} m/s); the simulation is diverging",
                        step=self.step_count, substep=k, particle=-1,
                    )  # fmt: skip
                h_ = rem / math.ceil(rem / lim - 1e-9)
            if self._n:
                self._solver.stable_dt = lim
                self._substep(h_, elapsed, h_ / dt, k)
            elapsed += h_
            dts.append(h_)
            k += 1
        iters = self._solver.last_iterations
        self._advance_bodies(dt)
        st.end_step(self._step_out, nbod)
        out = self._step_out
        w = out[3 : 3 + 6 * nbod].reshape(nbod, 2, 3)
        self._wrench[:nbod] = w
        stats = out[:3] if self._n else np.zeros(3)
        max_err, mean_err, max_nb = float(stats[0]), float(stats[1]), int(stats[2])
        self.time += dt
        self.step_count += 1
        return StepInfo(
            substeps=k, dt_min=min(dts), dt_max=max(dts), max_density_error=max_err,
            mean_density_error=mean_err, max_speed=self._vmax, solver_iterations=iters, max_neighbors=max_nb,
        )  # fmt: skip

    def warm_up(self) -> None:
        """Compile the step's kernels now, so the first :meth:`step` runs at full speed.

        Taichi compiles a kernel on its first launch (seconds per world; the offline cache saves
        only the back end's part). This launches them over no particle: the state does not change.
        """
        st, nbod = self._st, len(self._bodies)
        st.begin_step(self._body_rows, nbod)
        self._solver.substep(0, 0, self.config.max_dt, 0.0, 0.0)
        self._solver.begin_step()
        st.end_step(self._step_out, nbod)
        # the step's reordering copies the fields to and from numpy, kernels of their own (80 ms
        # of a 10k dam break's first step); the identity order moves nothing
        self._rearrange(np.arange(self._n))
        self.positions()
        self.velocities()

    def _reorder(self) -> None:
        """Sort the particles by grid cell so that neighbours are close in memory (cache locality);
        the order of positions() may change between steps (the kitchen never tracks indices)."""
        x = self._st.x.to_numpy()[: self._n]
        cell = np.floor((x - np.array(self.config.domain_min)) / self.support_radius).astype(np.int64)
        d = np.array(self.config.grid_dims, dtype=np.int64)
        key = (cell[:, 2] * d[1] + cell[:, 1]) * d[0] + cell[:, 0]
        self._rearrange(np.argsort(key, kind="stable"))

    def _advance_bodies(self, dt: float) -> None:
        for body in self._bodies:
            body.position = body.position + body.linear_velocity * dt
            body.quat_wxyz = _b.advance_quat(body.quat_wxyz, body.angular_velocity, dt)
        self._place_bodies(0.0)

    def _substep(self, dt: float, tau: float, weight: float, k: int) -> None:
        res = self._solver.substep(self._n, self._nb, dt, tau, weight)
        if res < 0:
            bad = round(-1.0 - res)
            xb, vb = self._st.x.to_numpy()[bad], self._st.v.to_numpy()[bad]
            raise NonFiniteStateError(
                f"non-finite state in step {self.step_count}, substep {k} (dt={dt:.3g} s): particle {bad} "
                f"(last finite x={xb.tolist()} v={vb.tolist()}); reduce dt/cfl or check the parameters",
                step=self.step_count, substep=k, particle=bad,
            )  # fmt: skip
        self._vmax = float(res)
        self._last_dt = dt
