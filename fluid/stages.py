"""Substep stages shared by both solvers, as ``ti.func`` whose loops become the kernels' parallel loops.

A Taichi kernel runs its top-level loops one after another with a barrier between them, so each
stage that needs the previous one's results for *other* particles is its own loop; work that only
needs the particle's own data is fused into the same loop to keep the per-loop launch cost low.
"""

import taichi as ti

from . import grid
from .forces import colour_gradient, density_at
from .kernels import vec3
from .walls import box_face

NO_PARTICLE = 2147483647
RUNAWAY_SPEED = 1e15  # [m/s]; a speed beyond this overflows the next substeps: treated as non-finite


def static_share(dt: float, stable_dt: float) -> float:
    """Share [1] of the compression a substep of dt [s] starts with that its density solve removes:
    all of it, unless the substep is shorter than half the stable one, ``stable_dt`` [s] (its CFL
    limit; 0: unknown), and then ``2 dt / stable_dt``.

    Removed within dt, a compression e needs a velocity of about e h / dt, in the DFSPH and the
    PCISPH solves alike. A substep shorter than half the stable one is one the caller chose (the CFL
    rule splits a step into equal substeps of at least half the limit): a 10 us step of a fluid at
    rest, whose walls over-support a box's edges by a fraction of a per cent, set a tenth of a 10k
    dam break moving at over 1 m/s (DFSPH) and a 2k cube's at 9 m/s (PCISPH). Relaxed, the
    compression goes at the rate a stable substep removes it, whatever the step's length.
    """
    if stable_dt <= 0.0:
        return 1.0
    return min(1.0, 2.0 * dt / stable_dt)


@ti.func
def _rotate(w: vec3, tau: ti.f32, u: vec3) -> vec3:
    """Rotate u by the angle |w| tau about w (Rodrigues' formula)."""
    ang = w.norm() * tau
    res = u
    if ang > 1e-12:
        k = w.normalized()
        c = ti.cos(ang)
        s = ti.sin(ang)
        res = u * c + k.cross(u) * s + k * k.dot(u) * (1.0 - c)
    return res


@ti.func
def build_grids(st: ti.template(), n: ti.i32, nb: ti.i32, tau: ti.f32):
    """Place boundary particles at time tau into the step (rigid motion from the body's pose and
    velocity), then counting-sort fluid and boundary particles into their grids (3 loops)."""
    ti.loop_config(serialize=st.serial)
    for i in range(ti.max(n, nb)):
        if i < nb:
            body = st.bbody[i]
            c = st.body_pos[body] + st.body_lin[body] * tau
            xw = c + _rotate(st.body_ang[body], tau, st.body_rot[body] @ st.bx_body[i])
            st.bx[i] = xw
            st.bv[i] = st.body_lin[body] + st.body_ang[body].cross(xw - c)
            st.body_cur[body] = c
            grid.count(st, st.bgrid, i, xw)
        if i < n:
            grid.count(st, st.grid, i, st.x[i])
    ti.loop_config(serialize=True)  # one iteration: the prefix sums run serially
    for _ in range(1):
        grid.prefix(st.grid, 1)
        grid.prefix(st.bgrid, nb)
    ti.loop_config(serialize=st.serial)
    for i in range(ti.max(n, nb)):
        if i < nb:
            grid.scatter(st.bgrid, i, st.bx[i])
        if i < n:
            grid.scatter(st.grid, i, st.x[i])


@ti.func
def neighbour_lists(st: ti.template(), i: ti.i32, xi: vec3, nb: ti.i32):
    """Fluid and boundary neighbour lists of particle i at xi (counts capped at the list sizes; the
    largest uncapped count goes to the step's statistics)."""
    c = grid.query(st, st.grid, xi, i, True, st.nbl, st.max_nb)
    st.nbc[i] = ti.min(c, st.max_nb)
    cb = 0
    if nb > 0:
        cb = grid.query(st, st.bgrid, xi, i, False, st.bnbl, st.max_bnb)
    st.bnbc[i] = ti.min(cb, st.max_bnb)
    most = ti.max(c, cb)
    if most > st.bad[1]:  # read first: an atomic on one address from every particle serialises the threads
        ti.atomic_max(st.bad[1], most)


@ti.func
def lists_and_density(st: ti.template(), n: ti.i32, nb: ti.i32, wcsph: ti.template()):
    """Neighbour lists (fluid and boundary) and the density of eq. (4) in one loop; WCSPH also the
    Desbrun pressure p = k (rho - rho0), clamped at 0 against the tensile instability."""
    ti.loop_config(serialize=st.serial)
    for i in range(n):
        xi = st.x[i]
        neighbour_lists(st, i, xi, nb)
        r = density_at(st, i, xi, False, 0)
        st.rho[i] = r
        if ti.static(st.sigma > 0.0):
            st.ncol[i] = colour_gradient(st, i, xi)
        if ti.static(wcsph):
            st.p[i] = st.stiffness * ti.max(r - st.rho0, 0.0)


@ti.func
def _not_finite(s: ti.f32) -> ti.i32:
    # exponent bits all set: inf or nan (robust under fast-math, unlike s != s)
    return ti.cast((ti.bit_cast(s, ti.i32) & 0x7F800000) == 0x7F800000, ti.i32)


@ti.func
def project(st: ti.template(), x: vec3, v: vec3):
    """Wall safety net: a position closer than the margin to a static wall goes back onto the
    margin and the velocity into the wall is removed; the domain box is a hard wall the same way.
    Returns (x, v). PCISPH applies it to its predicted positions too, so that the predictor sees the
    same motion as the integrator."""
    xi = x
    vi = v
    for w in range(st.meta[0]):
        for f in range(6):
            d, nrm, act = box_face(xi, st.box_lo[w], st.box_hi[w], st.box_kind[w], f)
            if act == 1 and d < st.margin:
                xi += (st.margin - d) * nrm
                vn = vi.dot(nrm)
                if vn < 0.0:
                    vi -= vn * nrm
    for ax in ti.static(range(3)):  # the three axes of a vector, not a neighbour loop
        if xi[ax] < st.dom_lo[ax]:
            xi[ax] = st.dom_lo[ax]
            vi[ax] = ti.max(vi[ax], 0.0)
        if xi[ax] > st.dom_hi[ax]:
            xi[ax] = st.dom_hi[ax]
            vi[ax] = ti.min(vi[ax], 0.0)
    return xi, vi


@ti.func
def integrate(st: ti.template(), i: ti.i32, dt: ti.f32, a: vec3, rho_for_stats: ti.f32) -> ti.f32:
    """Symplectic Euler, v += dt a; x += dt v (eq. 1 in time), then the wall safety net and stats.

    Then :func:`project`. Stats: red[0] max speed, red[2] max of the relative compression, bad[0]
    first non-finite particle. Returns the particle's relative compression ``max(rho/rho0 - 1, 0)``
    (0 if non-finite), for the caller to sum into a kernel-local scalar: Taichi keeps that sum per
    thread, where a sum into ``st.red`` would take an atomic from every compressed particle.
    """
    v_new = st.v[i] + dt * a
    runaway = ti.cast(v_new.norm_sqr() > RUNAWAY_SPEED**2, ti.i32)  # checked before the walls stop it
    xi, vi = project(st, st.x[i] + dt * v_new, v_new)
    nf = _not_finite(rho_for_stats) | runaway
    for ax in ti.static(range(3)):
        nf |= _not_finite(xi[ax]) | _not_finite(vi[ax])
    e = 0.0
    if nf != 0:
        ti.atomic_min(st.bad[0], i)
    else:
        st.v[i] = vi
        st.x[i] = xi
        # the statistics: read before each atomic and skip the zeros, so that not every particle
        # takes the same cache line (with two threads this loop ran 6 times slower than with one)
        speed = vi.norm()
        if speed > st.red[0]:
            ti.atomic_max(st.red[0], speed)
        e = ti.max(rho_for_stats - st.rho0, 0.0) / st.rho0
        if e > st.red[2]:
            ti.atomic_max(st.red[2], e)
    return e


@ti.func
def finish_substep(st: ti.template(), n: ti.i32, compression_sum: ti.f32) -> ti.f32:
    """Serial epilogue: fold the substep's stats (with the sum of :func:`integrate`'s returns) into
    the step's and return the max speed [m/s], or ``-1 - index`` of the first non-finite particle."""
    res = st.red[0]
    if st.bad[0] != NO_PARTICLE:
        res = -1.0 - ti.cast(st.bad[0], ti.f32)
    st.step_stats[0] = ti.max(st.step_stats[0], st.red[2])
    st.step_stats[1] = ti.max(st.step_stats[1], compression_sum / ti.max(n, 1))
    st.step_stats[2] = ti.max(st.step_stats[2], ti.cast(st.bad[1], ti.f32))
    st.red[0] = 0.0
    st.red[2] = 0.0
    st.bad[1] = 0
    return res
