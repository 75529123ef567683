"""Predictive-corrective incompressible SPH (Solenthaler & Pajarola 2009), the paper's future work.

Per substep: the explicit non-pressure accelerations from the shared force pass; then iterate (S&P
2009, Alg. 1): predict positions with the current pressure acceleration, predict the density there,
correct ``p += delta (rho* - rho0)``, recompute the pressure acceleration, until the mean compression
is below the tolerance; then the implicit viscosity (shared with WCSPH) acts on the velocity the
pressure leaves, as in DFSPH (fluid.dfsph: before the pressure, the no-slip walls' drag on the
substep's gravity carries a share of a resting column's weight). The pressure starts from a share
of the previous substep's (a warm start, as in IISPH and DFSPH): S&P start from p = 0, which needs
as many iterations as a column has particle layers just to rebuild the hydrostatic pressure. A
substep much shorter than its CFL limit corrects only a share of the compression it starts with
(:func:`fluid.stages.static_share`): corrected within 10 us, it flung a resting cube at 24 m/s.
``delta`` (S&P 2009, eq. 8) is precomputed for a particle with a filled neighbourhood on the
emission lattice; here it is evaluated per particle (walls make the response of a particle to its
own pressure much stiffer), floored by the prototype's, and under-relaxed by OMEGA. One kernel launch to prepare, one per iteration, one to finish.
"""

import numpy as np
import taichi as ti

from . import stages
from .forces import add_body_reaction, density_at, pcisph_diagonal, pcisph_pressure_at, viscosity_reaction
from .kernels import lattice_offsets, poly6_grad, poly6_grad_np, vec3
from .state import FluidState
from .wcsph import WCSPHSolver


def delta_sum(spacing: float, h: float) -> float:
    """Denominator of eq. (8) without beta: sum grad W . sum grad W + sum (grad W . grad W).

    Evaluated on the prototype lattice neighbourhood, with the poly6 gradient (PCISPH's pressure
    force uses the density kernel's gradient, see fluid.forces.pcisph_pressure_at).
    """
    off = lattice_offsets(spacing, h)
    off = off[np.linalg.norm(off, axis=1) > 0]
    g6 = poly6_grad_np(off, h)
    return float(np.dot(g6.sum(axis=0), g6.sum(axis=0)) + np.sum(g6 * g6))


# Under-relaxation of the per-particle correction [1]. The correction is a Jacobi iteration on the
# pressure system; its off-diagonal couplings (second neighbours through the gradient of the
# gradient) reach several times the diagonal, and the column tests diverge above ~0.2.
OMEGA = 0.15
# Stop iterating once the mean error exceeds the best so far by this factor [1].
DIVERGENCE_FACTOR = 1.2
# Share of the previous substep's pressure each substep starts from [1]. The full value makes the
# warm start an integrator: a density error the correction cannot remove (the walls over-support
# a box's edges by a fraction of a per cent) then grows the pressure every substep without bound
# (90 kPa in the edge of a 1 m dam break after 3 ms, the particle flung off). A share < 1 bounds it
# at error * delta / (1 - share); the hydrostatic part is rebuilt in a few iterations.
WARM_START = 0.5


@ti.data_oriented
class PCISPHSolver(WCSPHSolver):
    """PCISPH behind the same substep interface as :class:`fluid.wcsph.WCSPHSolver` (shares its
    grids, density, explicit forces and implicit viscosity; replaces the equation of state by the
    predictive-corrective pressure loop)."""

    wcsph = False

    def __init__(
        self,
        st: FluidState,
        viscosity: tuple[str, float, int],
        spacing: float,
        tolerance: float,
        min_iter: int,
        max_iter: int,
    ):
        super().__init__(st, viscosity)
        self.dsum = delta_sum(spacing, st.h)
        self.diverged = False
        self.bulk_diagonal = (
            st.mass**2 * self.dsum
        )  # the prototype's diagonal, a floor for the per-particle one
        self.tolerance = tolerance
        self.min_iter = min_iter
        self.max_iter = max_iter
        self.last_dt = 0.0  # length of the previous substep [s] (0: none yet)

    def warm_share(self, dt: float) -> float:
        """Share of the previous substep's pressure to start from [1]: WARM_START, less after a
        shorter substep, whose corrections (p ~ delta * error ~ error / dt^2) would overshoot a
        longer one by (dt / dt_prev)^2 (a 10 us compile step before 1 ms steps flung a dam break)."""
        ratio = min(1.0, self.last_dt / dt) if self.last_dt > 0 else 0.0
        return WARM_START * ratio * ratio

    @ti.kernel
    def _start(self, n: ti.i32, dt: ti.f32, warm: ti.f32):
        st = self.st
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            vi = st.vvis[i]  # velocity with the explicit non-pressure forces
            st.acc[i] = (vi - st.v[i]) / dt
            st.xp[0, i], _ = stages.project(st, st.x[i] + dt * vi, vi)
            diag = ti.max(pcisph_diagonal(st, i), self.bulk_diagonal)
            st.pdelta[i] = OMEGA * st.rho0 * st.rho0 / (dt * dt * diag)
            st.p[i] *= warm
            st.rho_start[i] = st.rho[i]
        ti.loop_config(serialize=st.serial)
        for i in range(n):  # warm start: pressure of the previous substep (hydrostatic part persists)
            ap = pcisph_pressure_at(st, i, 0, 0.0, False)
            st.ap[i] = ap
            vp = st.v[i] + dt * (st.acc[i] + ap)
            st.xp[1, i], _ = stages.project(st, st.x[i] + dt * vp, vp)

    @ti.kernel
    def _iterate(self, n: ti.i32, par: ti.i32, dt: ti.f32, relax: ti.f32) -> ti.f32:
        """One correction; ``relax`` is the share of the compression the substep started with that
        it removes (fluid.stages.static_share), the rest is left for the next substeps."""
        st = self.st
        total = 0.0  # kernel-local: Taichi sums it per thread, then once per thread (no atomic per particle)
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            r = density_at(st, i, st.xp[par, i], True, par)  # predicted density
            st.rho[i] = r
            e = r - st.rho0 - (1.0 - relax) * ti.max(st.rho_start[i] - st.rho0, 0.0)
            st.p[i] = ti.max(st.p[i] + st.pdelta[i] * e, 0.0)  # pressure correction (S&P 2009, eq. 8)
            total += ti.max(e, 0.0) / st.rho0
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            ap = pcisph_pressure_at(st, i, par, 0.0, False)
            st.ap[i] = ap
            vp = st.v[i] + dt * (st.acc[i] + ap)
            st.xp[1 - par, i], _ = stages.project(st, st.x[i] + dt * vp, vp)
        return total / ti.max(n, 1)

    @ti.kernel
    def _viscous_start(self, n: ti.i32, dt: ti.f32):
        """The velocity with the pressure: the viscosity solve's start."""
        st = self.st
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            vs = st.v[i] + dt * (st.acc[i] + st.ap[i])
            st.vstar[i] = vs
            st.vvis[i] = vs

    @ti.func
    def _body_reactions(self, i: ti.i32, vi: vec3, par: ti.i32, weight: ti.f32):
        """The viscous drag and the reaction of the last iteration's boundary pressure force."""
        viscosity_reaction(self.st, i, vi, weight)
        self._boundary_reaction(i, par, weight)

    @ti.func
    def _boundary_reaction(self, i: ti.i32, par: ti.i32, weight: ti.f32):
        """Reaction of the boundary pressure force on the bodies (Akinci et al. 2012, eq. 11)."""
        st = self.st
        inv = 1.0 / (st.rho0 * st.rho0)
        xi = st.xp[par, i]
        for k in range(st.bnbc[i]):
            b = st.bnbl[i, k]
            r = xi - st.bx[b]
            ab = -st.bpsi[b] * (st.p[i] + st.pbar[i]) * inv * poly6_grad(r, r.dot(r), st.h)
            add_body_reaction(st, b, -weight * st.mass * ab)

    def substep(self, n: int, nb: int, dt: float, tau: float, weight: float) -> float:
        """Advance n particles by dt [s]; returns the max speed [m/s] or -1 - index of a bad particle.

        The loop stops at the tolerance or at the iteration limit (as in S&P 2009).
        """
        self._prepare(n, nb, dt, tau, weight)
        self._start(n, dt, self.warm_share(dt))
        self.last_dt = dt
        par, it, best = 1, 0, float("inf")
        relax = stages.static_share(dt, self.stable_dt)
        while True:
            err = self._iterate(n, par, dt, relax)
            it += 1
            if it >= self.max_iter or (it >= self.min_iter and err <= self.tolerance):
                break
            if it >= self.min_iter and err > DIVERGENCE_FACTOR * best:
                self.diverged = True  # the correction started to amplify a mode: stop before it runs away
                break
            best = min(best, err)
            par = 1 - par
        self.last_iterations += it
        self._viscous_start(n, dt)
        self.viscosity.solve(n, dt)
        res = self._finish(n, par, dt, weight)
        if self.diverged:  # do not warm-start the next substep from a pressure that was amplifying
            self._reset_pressure(n)
            self.diverged = False
        return res

    @ti.kernel
    def _reset_pressure(self, n: ti.i32):
        for i in range(n):
            self.st.p[i] = 0.0
