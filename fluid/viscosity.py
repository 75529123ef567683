"""Implicit viscosity (paper eq. 6, backward Euler) solved by conjugate gradients (Weiler et al. 2018).

Backward Euler of eq. (6) over a substep dt is, per particle i and for each velocity component,

    (1 + D_i) u_i - sum_j c_ij u_j = u*_i + vbnd_i,    c_ij = dt mu m lap W_ij / (rho_i rho_j),

with u* the velocity after the explicit forces, ``D_i = vdiag_i`` the sum of all the viscous
coefficients of i (fluid neighbours, boundary particles, walls at rest) and ``vbnd_i`` the moving
boundary particles' part (both written by :func:`fluid.forces.forces_at`). The matrix is symmetric
(c_ij = c_ji) and, since D_i >= sum_j c_ij, positive definite: CG converges for any dt, while a
Jacobi sweep's error falls only by about D / (1 + D) — with the kitchen's 1/120 s substeps D is
~30 for the viscous preset, and three sweeps left most of the viscous coupling undone (the viscous
preset spread 25 % further than converged). The three components are solved as one system
(the matrix times the 3x3 identity), warm-started from u*, preconditioned by the diagonal 1 + D_i
(which removes the spread of D between the bulk and the walls and the free surface); the iterate is
``st.vvis``. It stops when the preconditioned residual r.M^-1 r has fallen by tolerance^2 from the
start's: relative to the viscous correction itself, which in a short substep is a tiny part of u*
(relative to |b|, a 50 us WCSPH substep met 1 % before any iteration and lost its viscosity).

A fixed number of Jacobi sweeps, ``u += M^-1 (b - A u)``, is the cheaper alternative
(``FluidConfig.viscosity_solver = "jacobi"``): one kernel launch for all sweeps, but unconverged at
large D. The kitchen's real-time pour uses it (see sim.batter).
"""

import taichi as ti

from .kernels import vec3, visc_lap
from .state import FluidState


@ti.func
def _apply(st: ti.template(), u: ti.template(), i: ti.i32, dt: ti.f32) -> vec3:
    """(A u)_i = (1 + D_i) u_i - sum_j c_ij u_j [m/s] for a velocity field u (n,) [m/s]."""
    h = st.h
    xi = st.x[i]
    k_visc = dt * st.mu / st.rho[i]
    acc = (1.0 + st.vdiag[i]) * u[i]
    for k in range(st.nbc[i]):
        j = st.nbl[i, k]
        r = xi - st.x[j]
        acc -= k_visc * st.mass / st.rho[j] * visc_lap(r.norm(), h) * u[j]
    return acc


@ti.data_oriented
class ViscositySolver:
    """The backward-Euler viscosity system of one world: matrix-free preconditioned CG (one launch
    per iteration) or a fixed number of Jacobi sweeps (one launch)."""

    def __init__(self, st: FluidState, method: str, tolerance: float, max_iterations: int):
        self.st = st
        self.jacobi = method == "jacobi"
        self.tolerance = tolerance  # CG: residual reduction to reach [1]
        self.max_iter = max_iterations if st.mu > 0 else 0  # CG iterations at most, or Jacobi sweeps
        self.last_iterations = 0

    @ti.kernel
    def _sweeps(self, n: ti.i32, dt: ti.f32):
        """``max_iter`` Jacobi sweeps u += M^-1 (b - A u), alternating between vvis and cg_p."""
        st = self.st
        for sweep in ti.static(range(self.max_iter)):  # a few sweeps, not a neighbour loop
            src, dst = ti.static((st.vvis, st.cg_p) if sweep % 2 == 0 else (st.cg_p, st.vvis))
            ti.loop_config(serialize=st.serial)
            for i in range(n):
                r = st.vstar[i] + st.vbnd[i] - _apply(st, src, i, dt)
                dst[i] = src[i] + r / (1.0 + st.vdiag[i])
        if ti.static(self.max_iter % 2 == 1):
            ti.loop_config(serialize=st.serial)
            for i in range(n):
                st.vvis[i] = st.cg_p[i]

    # The reductions below sum into kernel-local scalars, which Taichi keeps per thread and adds once
    # per thread at the loop's end; a sum into a field element took an atomic from every particle on
    # one cache line, and at two threads the CG iteration ran slower than at one.

    @ti.kernel
    def _start(self, n: ti.i32, dt: ti.f32) -> ti.f32:
        """r = b - A u*, p = M^-1 r; returns r.M^-1 r [m^2/s^2]."""
        st = self.st
        rz = 0.0
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            b = st.vstar[i] + st.vbnd[i]
            r = b - _apply(st, st.vvis, i, dt)
            m_inv = 1.0 / (1.0 + st.vdiag[i])
            st.cg_r[i] = r
            st.cg_p[i] = m_inv * r
            rz += m_inv * r.dot(r)
        return rz

    @ti.kernel
    def _iterate(self, n: ti.i32, dt: ti.f32, rz: ti.f32) -> ti.f32:
        """One CG iteration from r.M^-1 r = ``rz``: u += alpha p, r -= alpha A p, p = M^-1 r + beta p;
        returns the new r.M^-1 r."""
        st = self.st
        pap = 0.0
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            ap = _apply(st, st.cg_p, i, dt)
            st.cg_ap[i] = ap
            pap += st.cg_p[i].dot(ap)
        alpha = rz / ti.max(pap, 1e-30)
        rz_new = 0.0
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            st.vvis[i] += alpha * st.cg_p[i]
            r = st.cg_r[i] - alpha * st.cg_ap[i]
            st.cg_r[i] = r
            rz_new += r.dot(r) / (1.0 + st.vdiag[i])
        beta = rz_new / ti.max(rz, 1e-30)
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            st.cg_p[i] = st.cg_r[i] / (1.0 + st.vdiag[i]) + beta * st.cg_p[i]
        return rz_new

    def solve(self, n: int, dt: float) -> int:
        """Solve for ``st.vvis`` (which holds u* on entry) over n particles and a substep dt [s];
        returns the iterations taken (0 without viscosity)."""
        it = 0
        if self.jacobi and self.max_iter > 0:
            self._sweeps(n, dt)
            it = self.max_iter
        elif self.max_iter > 0 and n == 0:  # FluidWorld.warm_up: compile both kernels, change nothing
            self._start(0, dt)
            self._iterate(0, dt, 1.0)
        elif self.max_iter > 0:
            rz0 = self._start(n, dt)
            rz, goal = rz0, self.tolerance * self.tolerance * rz0
            while it < self.max_iter and rz > goal and rz > 0.0:
                rz = self._iterate(n, dt, rz)
                it += 1
        self.last_iterations = it
        return it
