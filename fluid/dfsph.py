"""Divergence-free SPH (Bender & Koschier 2015, 2017): the fast incompressible solver.

Per substep (B&K 2017, Alg. 2, with the step's loop rotated so the neighbour search comes first):
neighbour lists, density (eq. 4 of the paper) and the factor ``alpha_i``; the *divergence* solve
makes the velocity field divergence-free (``D rho / D t = 0``); the explicit non-pressure forces
(gravity, surface tension, shared with WCSPH) give ``v*``; the *constant-density* solve corrects
``v*`` so the density predicted at the end of the substep is ``rho0``; the implicit viscosity (shared
with WCSPH) acts on that velocity; then ``x += dt v``. B&K solve the viscosity with the other
non-pressure forces, before the density solve; it then acts on ``v*``, which holds the substep's
gravity before the pressure cancels it, and the no-slip walls' drag on that velocity carries weight
(in a resting 8 cm column, at DFSPH's 4 ms substeps, a diagnostic found the pressure forces across a
horizontal plane carrying 0.80 of the weight above it, the rest hanging on the side walls; after the
density solve they carry all of it, ``test_pressure_carries_a_resting_columns_weight``). The next
substep's divergence solve takes up the divergence the viscosity leaves. Both solves are Jacobi
iterations whose per-particle stiffness is ``kappa_i = alpha_i * error_i / dt^k`` with

    alpha_i = rho_i / (|sum_j m_j grad W_ij + sum_b psi_b grad W_ib + G_i|^2 + sum_j |m_j grad W_ij|^2)

(B&K 2015, eq. 11, with Akinci boundary particles and the analytic walls' density gradient ``G_i``;
written for one gradient, see below for the two a solve uses),
and the velocity update ``dv_i = -dt [sum_j m_j (kappa_i/rho_i + kappa_j/rho_j) grad W_ij +
kappa_i/rho_i (sum_b psi_b grad W_ib + G_i)]``. Each solve starts from a share of the previous
substep's total stiffness (a warm start, B&K 2017), so a settled fluid meets the tolerance after
about one iteration; the stiffness a solve's last residual computed but did not apply is carried
into that total. The density solve still iterates at least twice (B&K 2017, Alg. 2;
``FluidConfig.dfsph_min_iterations``): stopped at its warm start, its pressure lagged the flow. It
removes the compression a substep starts with within that substep, unless the caller's step is
shorter than half the CFL limit: then at the rate a stable substep would
(:func:`fluid.stages.static_share`).

Two gradients meet in a solve. The *rate* ``D rho_i / D t`` is always taken with the density
kernel's gradient (poly6, eq. 4), so it is the exact time derivative of the summed density: the
density a solve predicts for the end of the substep is the one the next summation measures, and the
error left follows the tolerance. The *kick* applies the gradient of ``FluidConfig.dfsph_gradient``:
poly6, the same (a symmetric system, the fewest iterations, but close pairs barely repel, so flows
clump: a resting 8 cm column packs 3-5 % dense at the floor and its pressure at depth reads
0.63-0.94 of hydrostatic), or spiky (the default), as for the paper's pressure force (eq. 5) and
calibrated to the lattice as WCSPH's (``fluid.forces.pressure_grad``, so that ``p = kappa rho`` is
the pressure of the same force): pairs repel at any distance and the column holds its height. The
factor then pairs the two,
``alpha_i = rho_i / (S_kick . S_rate + sum_j m_j^2 grad W^kick_ij . grad W^rate_ij)`` with S the
sums above; the system is not symmetric, but both gradients of a pair point along ``x_i - x_j``,
so every term of the diagonal is positive and the Jacobi iteration converges as before. (A rate
taken with the spiky gradient only approximates the summed density's, by a share that grows with
the substep: on the benchmark's dam break a free-running solve at 0.01 % left 0.14 % mean
compression and needed half again as many iterations.) The positions hold over the substep, so
each pair's kick weight (``m grad W_ij`` over ``x_i - x_j``, ``FluidState.nbw``) is computed once,
with the density, for every iteration of both solves, and each particle's ``kappa_i / rho_i`` once
per iteration: a kick then takes no square root or division per pair (on the benchmark's 10k dam
break at 0.03 %, an iteration took 2.5-2.6 ms against 3.4-3.5 ms on one thread, 1.7-1.8 against
2.1 ms on two). Stable for ``dt <= cfl * 2r / v_max`` (no sound speed): about 20 times the WCSPH
substep at the kitchen's speeds.
"""

import numpy as np
import taichi as ti

from . import stages
from .forces import add_body_reaction, colour_gradient, forces_at, wall_fraction
from .kernels import (
    lattice_offsets,
    poly6,
    poly6_grad,
    poly6_grad_np,
    poly6_grad_weight,
    spiky_grad_np,
    spiky_grad_weight,
    vec3,
    wall_slice_poly6,
    wall_slice_spiky,
)
from .state import FluidState
from .walls import box_face
from .wcsph import WCSPHSolver

# Share of the previous substep's total stiffness each solve starts from [1]. The full value
# overshoots (a resting column diverged); 0.8 halves the iterations but doubles the density error
# at rest; half converges in a few iterations.
WARM_START = 0.5
# Fewer neighbours than this (fluid + boundary + the walls' equivalent) and a particle is at a free
# surface, where the divergence estimate is one-sided: it is left out of the divergence solve
# (as SPlisHSPlasH does with 20 for a 2-spacing support in 3D) [1].
MIN_DIVERGENCE_NEIGHBOURS = 20.0
# Neighbours of a particle in a full lattice neighbourhood (2-spacing support) [1].
LATTICE_NEIGHBOURS = 32.0
# Floor of alpha's denominator, as a share of a full lattice neighbourhood's [1]. A particle with a
# few neighbours near the support's edge has a tiny denominator, and its correction would fling it.
DEN_FLOOR = 0.5
# Floor of alpha's denominator as a share of what it would be with the kick's gradient in both
# places [1]. In a clump the density kernel's gradient vanishes (poly6's is zero at r = 0) while the
# spiky kick's does not, so the paired denominator collapses, alpha grows, and iteration after
# iteration kicks the clump without its density seeming to change, until the correction cap flings
# it (a 2k dam break threw particles at 23 m/s). On a full lattice the paired value is 0.86 of the
# kick's, so the floor leaves it alone; with the poly6 kick both are the same.
KICK_SHARE = 0.7


@ti.func
def _grad_weight(st: ti.template(), r2: ti.f32, h: ti.f32) -> ti.f32:
    """w with the kick's kernel gradient (FluidConfig.dfsph_gradient) = w (x_i - x_j), taking r^2 [1/m^5]."""
    w = 0.0
    if ti.static(st.dfsph_spiky):
        w = st.grad_scale * spiky_grad_weight(ti.sqrt(r2), h)
    else:
        w = poly6_grad_weight(r2, h)
    return w


@ti.func
def _grad(st: ti.template(), r: vec3, h: ti.f32) -> vec3:
    """The kick's kernel gradient (FluidConfig.dfsph_gradient) [1/m^4]."""
    return _grad_weight(st, r.dot(r), h) * r


@ti.func
def _wall_gradients(st: ti.template(), xi: vec3):
    """The static walls' density-support gradient at xi [kg/m^4], as the rate sees it (poly6, the
    gradient of ``rho0 * wall_fraction``) and as the kick applies it (the solves' kernel)."""
    g_rate = ti.Vector([0.0, 0.0, 0.0])
    g_kick = ti.Vector([0.0, 0.0, 0.0])
    for w in range(st.meta[0]):
        for f in range(6):
            d, nrm, act = box_face(xi, st.box_lo[w], st.box_hi[w], st.box_kind[w], f)
            if act == 1 and d < st.h:
                a = wall_slice_poly6(d, st.h)
                g_rate -= st.rho0 * st.wall_scale * a * nrm
                if ti.static(st.dfsph_spiky):
                    a = wall_slice_spiky(d, st.h)
                g_kick -= st.rho0 * st.wall_scale * a * nrm
    return g_rate, g_kick


@ti.func
def _density_and_factor(st: ti.template(), i: ti.i32, nb: ti.i32, floor: ti.f32):
    """Neighbour lists, density (eq. 4, with boundary support as :func:`fluid.forces.density_at`),
    colour field, and in the same pass over the neighbours alpha_i (B&K 2015, eq. 11, with the kick's
    and the rate's gradients paired) [m^5/kg], the walls' two gradients G_i and whether particle i
    takes part in the divergence solve."""
    h = st.h
    xi = st.x[i]
    stages.neighbour_lists(st, i, xi, nb)
    rho = st.mass * poly6(0.0, h)
    s = ti.Vector([0.0, 0.0, 0.0])
    s_rate = ti.Vector([0.0, 0.0, 0.0])
    s2 = 0.0
    s2_kick = 0.0
    for k in range(st.nbc[i]):
        r = xi - st.x[st.nbl[i, k]]
        r2 = r.dot(r)
        rho += st.mass * poly6(r2, h)
        w = st.mass * _grad_weight(st, r2, h)
        st.nbw[i, k] = w  # the kicks of both solves reuse it (the positions hold over the substep)
        g = w * r
        gr = st.mass * poly6_grad(r, r2, h)
        s += g
        s_rate += gr
        s2 += g.dot(gr)
        s2_kick += g.dot(g)
    for k in range(st.bnbc[i]):
        b = st.bnbl[i, k]
        r = xi - st.bx[b]
        r2 = r.dot(r)
        rho += st.bpsi[b] * poly6(r2, h)
        s += st.bpsi[b] * _grad(st, r, h)
        s_rate += st.bpsi[b] * poly6_grad(r, r2, h)
    wf = wall_fraction(st, xi)
    rho += st.rho0 * wf
    st.rho[i] = rho
    if ti.static(st.sigma > 0.0):
        st.ncol[i] = colour_gradient(st, i, xi)
    gw_rate, gw = _wall_gradients(st, xi)
    st.gwall_rate[i] = gw_rate
    st.gwall[i] = gw
    s += gw
    s_rate += gw_rate
    den = ti.max(s.dot(s_rate) + s2, KICK_SHARE * (s.dot(s) + s2_kick))  # see KICK_SHARE
    alpha = 0.0
    if den > 1e-6:
        alpha = rho / ti.max(den, floor)
    st.alpha[i] = alpha
    neighbours = ti.cast(st.nbc[i] + st.bnbc[i], ti.f32) + LATTICE_NEIGHBOURS * wf
    st.div_on[i] = ti.cast(neighbours >= MIN_DIVERGENCE_NEIGHBOURS, ti.i32)


@ti.func
def _density_rate(st: ti.template(), i: ti.i32) -> ti.f32:
    """D rho_i / D t = sum_j m_j (v_i - v_j) . grad W_ij + sum_b psi_b (v_i - v_b) . grad W_ib
    + G_i . v_i  [kg/m^3/s] with the density kernel's (poly6) gradient: the exact rate of the summed
    density (the walls are at rest)."""
    h = st.h
    xi = st.x[i]
    vi = st.v[i]
    d = st.gwall_rate[i].dot(vi)
    for k in range(st.nbc[i]):
        j = st.nbl[i, k]
        r = xi - st.x[j]
        d += st.mass * (vi - st.v[j]).dot(poly6_grad(r, r.dot(r), h))
    for k in range(st.bnbc[i]):
        b = st.bnbl[i, k]
        r = xi - st.bx[b]
        d += st.bpsi[b] * (vi - st.bv[b]).dot(poly6_grad(r, r.dot(r), h))
    return d


@ti.func
def _kick(st: ti.template(), i: ti.i32, dt: ti.f32, wscale: ti.f32):
    """Apply the stiffnesses ``kap`` to particle i's velocity; the boundary part's reaction, times
    ``wscale`` = (substep weight) / dt, goes to the bodies' wrench (Akinci et al. 2012, eq. 11)."""
    h = st.h
    xi = st.x[i]
    ki = st.kr[i]
    st.ksum[i] += st.kap[i]
    dv = ti.Vector([0.0, 0.0, 0.0])
    for k in range(st.nbc[i]):
        j = st.nbl[i, k]
        dv -= (ki + st.kr[j]) * st.nbw[i, k] * (xi - st.x[j])
    if ki != 0.0:
        for k in range(st.bnbc[i]):
            b = st.bnbl[i, k]
            r = xi - st.bx[b]
            a = -st.bpsi[b] * ki * _grad(st, r, h)
            dv += a
            add_body_reaction(st, b, -wscale * st.mass * dt * a)
        dv -= ki * st.gwall[i]
    v = st.v[i] + dt * dv
    if st.gwall_rate[i].norm_sqr() > 0.0:
        # Land where the integrator's safety net (stages.project) will put the particle, so that the
        # rate the solve measures is that of the motion that happens (as PCISPH's predictor does).
        # A resting column's floor layer sits on the net (fluid.walls): a solve that expected it to
        # sink on left the layer above it 10 % dense.
        x_next, _v = stages.project(st, xi + dt * v, v)
        v = (x_next - xi) / dt
    st.v[i] = v


@ti.func
def _residual(st: ti.template(), i: ti.i32, dt: ti.f32, relax: ti.f32, density: ti.template()) -> ti.f32:
    """Error of particle i after the last kick and its next stiffness ``kap``; returns the error as a
    relative density change over the substep [1] (compression only: an expanding particle is free).
    The density solve removes the share ``relax`` of the compression the substep starts with
    (:func:`fluid.stages.static_share`) and all of what the flow adds during it."""
    rate = _density_rate(st, i)
    e = 0.0
    if ti.static(density):
        # predicted compression at the end [kg/m^3]
        e = ti.max(relax * (st.rho[i] - st.rho0) + dt * rate, 0.0)
    elif st.div_on[i] != 0:
        e = ti.max(rate, 0.0) * dt  # compression the divergence would cause [kg/m^3]
    # Correct at most what the largest correction speed undoes in one solve, its iterations summed
    # (bounded per iteration, the iterations of a 10 us step against the walls' small static error
    # near a box's faces flung a resting cube at 20 m/s); the rest later.
    cap = st.rho0 * st.max_correction_speed * dt / st.h * st.alpha[i] / (dt * dt)
    st.kap[i] = ti.min(e * st.alpha[i] / (dt * dt), ti.max(cap - st.ksum[i], 0.0))
    st.kr[i] = st.kap[i] / st.rho[i]
    return e / st.rho0


@ti.data_oriented
class DFSPHSolver(WCSPHSolver):
    """DFSPH behind the substep interface of :class:`fluid.wcsph.WCSPHSolver` (shares its grids,
    density, explicit forces and implicit viscosity; replaces the equation of state by the
    divergence and constant-density solves)."""

    wcsph = False

    def __init__(
        self,
        st: FluidState,
        viscosity: tuple[str, float, int],
        spacing: float,
        tolerance: float,
        divergence_tolerance: float,
        min_iter: tuple[int, int],
        max_iter: int,
    ):
        super().__init__(st, viscosity)
        off = lattice_offsets(spacing, st.h)
        g = st.mass * (
            st.grad_scale * spiky_grad_np(off, st.h) if st.dfsph_spiky else poly6_grad_np(off, st.h)
        )
        self.den_floor = DEN_FLOOR * float(np.sum(g * st.mass * poly6_grad_np(off, st.h)))  # [kg^2/m^8]
        self.tolerance = tolerance
        self.divergence_tolerance = divergence_tolerance
        self.min_iter = min_iter  # (divergence, density) solve
        self.max_iter = max_iter

    @ti.func
    def _store(self, i: ti.i32, slot: ti.i32, dt: ti.f32):
        """Keep particle i's stiffness of a finished solve for the next substep's warm start, as kappa
        dt^2: the total it applied plus the one its last residual computed but no kick applied. A
        solve whose warm start already meets the tolerance, and whose minimum allows it, does no
        iteration; without that share, a particle compressed where the mean hides it (a few in a
        thin sheet) was never kicked, and over the substeps its compression grew (on the benchmark's
        10k dam break at 2 ms substeps without a minimum, to 24 %; 3 % with it)."""
        st = self.st
        st.kstore[slot, i] = (st.ksum[i] + st.kap[i]) * dt * dt

    @ti.func
    def _warm(
        self, n: ti.i32, dt: ti.f32, wscale: ti.f32, relax: ti.f32, slot: ti.i32, density: ti.template()
    ) -> ti.f32:
        """Warm start from the stored total stiffness of the same solve (``kstore[slot]``, kept as
        kappa dt^2 so it carries over substeps of another length), then the first residual."""
        st = self.st
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            st.kap[i] = WARM_START * st.kstore[slot, i] / (dt * dt)
            st.kr[i] = st.kap[i] / st.rho[i]
            st.ksum[i] = 0.0
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            _kick(st, i, dt, wscale)
        return self._residuals(n, dt, relax, density)

    @ti.func
    def _residuals(self, n: ti.i32, dt: ti.f32, relax: ti.f32, density: ti.template()) -> ti.f32:
        st = self.st
        total = 0.0  # kernel-local: Taichi sums it per thread, then once per thread (no atomic per particle)
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            total += _residual(st, i, dt, relax, density)
        return total / ti.max(n, 1)

    @ti.kernel
    def _lists(self, n: ti.i32, nb: ti.i32, dt: ti.f32, tau: ti.f32, wscale: ti.f32) -> ti.f32:
        """Grids, neighbour lists, density, factor; the divergence solve's warm start and residual."""
        st = self.st
        stages.build_grids(st, n, nb, tau)
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            _density_and_factor(st, i, nb, self.den_floor)
        return self._warm(n, dt, wscale, 1.0, 0, False)

    @ti.kernel
    def _iterate(
        self, n: ti.i32, dt: ti.f32, wscale: ti.f32, relax: ti.f32, density: ti.template()
    ) -> ti.f32:
        st = self.st
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            _kick(st, i, dt, wscale)
        return self._residuals(n, dt, relax, density)

    @ti.kernel
    def _forces(self, n: ti.i32, dt: ti.f32, weight: ti.f32, wscale: ti.f32, relax: ti.f32) -> ti.f32:
        """Store the divergence solve's stiffness (see :meth:`_store`); the explicit non-pressure
        forces give v*; the density solve's warm start and residual."""
        st = self.st
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            self._store(i, 0, dt)
            st.p[i] = st.ksum[i]  # the applied stiffness, until _viscous_start makes it a pressure
            st.v[i] += dt * forces_at(st, i, False, weight, dt)
        return self._warm(n, dt, wscale, relax, 1, True)

    @ti.kernel
    def _viscous_start(self, n: ti.i32, dt: ti.f32):
        """Store the density solve's stiffness; record the pressure both solves applied, p = kappa
        rho (their update is eq. 5's symmetric form); the velocity is the viscosity solve's start."""
        st = self.st
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            self._store(i, 1, dt)
            st.p[i] = (st.p[i] + st.ksum[i]) * st.rho[i]
            st.vstar[i] = st.v[i]
            st.vvis[i] = st.v[i]

    @ti.func
    def _final_acceleration(self, i: ti.i32, vi: vec3, dt: ti.f32) -> vec3:
        """Take the viscosity solve's velocity exactly (both solves' corrections are velocity
        updates); nothing is left to accelerate."""
        self.st.v[i] = vi
        return ti.Vector([0.0, 0.0, 0.0])

    def _solve(
        self, err: float, n: int, dt: float, wscale: float, relax: float, tol: float, density: bool
    ) -> int:
        if n == 0:  # FluidWorld.warm_up: compile the iteration too (nothing to iterate on)
            self._iterate(0, dt, wscale, relax, density)
            return 0
        it = 0
        least = self.min_iter[int(density)]
        while it < self.max_iter and (it < least or err > tol):
            err = self._iterate(n, dt, wscale, relax, density)
            it += 1
        return it

    def substep(self, n: int, nb: int, dt: float, tau: float, weight: float) -> float:
        """Advance n particles by dt [s]; returns the max speed [m/s] or -1 - index of a bad particle.

        Each solve iterates at least its minimum (FluidConfig.dfsph_min_iterations and
        dfsph_divergence_min_iterations), then to its tolerance (mean relative density error), at most to the
        iteration limit.
        """
        wscale = weight / dt
        relax = stages.static_share(dt, self.stable_dt)
        err = self._lists(n, nb, dt, tau, wscale)
        it = self._solve(err, n, dt, wscale, 1.0, self.divergence_tolerance, False)
        err = self._forces(n, dt, weight, wscale, relax)
        it += self._solve(err, n, dt, wscale, relax, self.tolerance, True)
        self._viscous_start(n, dt)
        self.viscosity.solve(n, dt)
        self.last_iterations += it
        return self._finish(n, 0, dt, weight)
