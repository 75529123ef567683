"""Weakly compressible SPH as in the paper (eq. 1-6).

A substep is three kinds of kernel launch: prepare (grids, neighbour lists, density, explicit
forces), the implicit viscosity solve (fluid.viscosity), finish (integration and statistics).
"""

import taichi as ti

from . import stages
from .forces import forces_at, viscosity_reaction
from .kernels import vec3
from .state import FluidState
from .viscosity import ViscositySolver


@ti.data_oriented
class WCSPHSolver:
    """Explicit WCSPH: density by summation (eq. 4), Desbrun pressure p = k (rho - rho0), pressure
    force (eq. 5), surface tension and gravity explicit, viscosity (eq. 6) backward Euler,
    symplectic Euler. Stable for dt <= cfl * 2r / (c + v), c = sqrt(k) (FluidWorld.cfl_limit)."""

    wcsph = True

    def __init__(self, st: FluidState, viscosity: tuple[str, float, int]):
        """viscosity: (method, tolerance, max iterations) of :class:`fluid.viscosity.ViscositySolver`."""
        self.st = st
        self.viscosity = ViscositySolver(st, *viscosity)
        self.last_iterations = 0
        # CFL limit of the next substep [s] (0: unknown), set by FluidWorld.step; the DFSPH and PCISPH
        # solves relax the compression a substep much shorter than it starts with (stages.static_share)
        self.stable_dt = 0.0

    @ti.kernel
    def _prepare(self, n: ti.i32, nb: ti.i32, dt: ti.f32, tau: ti.f32, weight: ti.f32):
        st = self.st
        stages.build_grids(st, n, nb, tau)
        stages.lists_and_density(st, n, nb, ti.static(self.wcsph))
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            a = forces_at(st, i, ti.static(self.wcsph), weight, dt)
            vs = st.v[i] + dt * a
            st.vstar[i] = vs
            st.vvis[i] = vs

    @ti.kernel
    def _finish(self, n: ti.i32, par: ti.i32, dt: ti.f32, weight: ti.f32) -> ti.f32:
        """Take the viscosity solve's velocity, apply the reactions of the substep's fluid forces to
        the bodies, integrate. par: the pressure buffer the last PCISPH iteration wrote (unused here)."""
        st = self.st
        compression = 0.0  # summed per thread (stages.integrate)
        ti.loop_config(serialize=st.serial)
        for i in range(n):
            vi = st.vvis[i]
            if st.bnbc[i] > 0:
                self._body_reactions(i, vi, par, weight)
            compression += stages.integrate(st, i, dt, self._final_acceleration(i, vi, dt), st.rho[i])
        return stages.finish_substep(st, n, compression)

    @ti.func
    def _body_reactions(self, i: ti.i32, vi: vec3, par: ti.i32, weight: ti.f32):
        """Forces of particle i on the bodies it touches, applied after the viscosity solve: the
        viscous drag (the pressure's reaction is applied where the pressure acts: with the explicit
        forces in WCSPH, in the solves' kicks in DFSPH)."""
        viscosity_reaction(self.st, i, vi, weight)

    @ti.func
    def _final_acceleration(self, i: ti.i32, vi: vec3, dt: ti.f32) -> vec3:
        """The acceleration [m/s^2] :func:`fluid.stages.integrate` applies to ``st.v[i]`` so that particle
        i ends the substep at the viscosity solve's velocity vi."""
        return (vi - self.st.v[i]) / dt

    def substep(self, n: int, nb: int, dt: float, tau: float, weight: float) -> float:
        """Advance n particles by dt [s] with bodies at time tau into the step (wrench weight dt/DT).
        Returns the max speed [m/s], or -1 - index of a non-finite particle."""
        self._prepare(n, nb, dt, tau, weight)
        self.viscosity.solve(n, dt)
        return self._finish(n, 0, dt, weight)

    def begin_step(self) -> None:
        """Reset the per-step iteration counter."""
        self.last_iterations = 0
