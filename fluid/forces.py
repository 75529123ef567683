"""Per-particle SPH terms shared by both solvers (``ti.func``, called from the solvers' kernels).

Density (paper eq. 4), the forces of eq. (1): pressure (eq. 5, symmetric form), viscosity (eq. 6),
surface tension from the colour field, gravity; boundary support from Akinci particles and analytic
walls; and the reaction of the fluid on the rigid bodies (two-way coupling).
"""

import taichi as ti

from .kernels import (
    poly6,
    poly6_grad,
    spiky_grad,
    vec3,
    visc_lap,
    wall_phi_poly6,
    wall_slice_poly6,
    wall_slice_spiky,
    wall_visc_lap,
)
from .walls import box_face


@ti.func
def fluid_pos(st: ti.template(), predicted: ti.template(), par: ti.i32, j: ti.i32) -> vec3:
    """Position of fluid particle j: current, or predicted (PCISPH buffer ``par``)."""
    res = ti.Vector([0.0, 0.0, 0.0])
    res = st.xp[par, j] if ti.static(predicted) else st.x[j]
    return res


@ti.func
def density_at(st: ti.template(), i: ti.i32, xi: vec3, predicted: ti.template(), par: ti.i32) -> ti.f32:
    """rho_i = sum_j m_j W_poly6(x_i - x_j)  (paper eq. 4), self term included, plus boundary support.

    Boundary particles add ``psi_b W_ib`` (Akinci et al. 2012, eq. 6); static walls ``rho0 Phi(d)``
    (the closed-form half-space integral of the same kernel, see fluid.kernels).
    """
    h = st.h
    r_i = st.mass * poly6(0.0, h)
    for k in range(st.nbc[i]):
        r = xi - fluid_pos(st, predicted, par, st.nbl[i, k])
        r_i += st.mass * poly6(r.dot(r), h)
    for k in range(st.bnbc[i]):
        b = st.bnbl[i, k]
        r = xi - st.bx[b]
        r_i += st.bpsi[b] * poly6(r.dot(r), h)
    r_i += st.rho0 * wall_fraction(st, xi)
    return r_i


@ti.func
def wall_fraction(st: ti.template(), xi: vec3) -> ti.f32:
    """Fraction of the kernel support of xi inside static walls, ``int_solid W dV`` [1].

    One plane: ``s Phi(d)``. A container combines its faces as ``1 - prod_f (1 - s Phi(d_f))``, exact
    for a separable kernel and within 1.5 % of the lattice sum in edges and corners (a plain sum
    over-supports corners by 9 %). ``s = st.wall_scale`` calibrates the continuum to the emission
    lattice, so a lattice particle next to a face has exactly rho0 (as the particle mass is
    calibrated to the lattice in the bulk).
    """
    h = st.h
    total = 0.0
    for w in range(st.meta[0]):
        keep = 1.0
        for f in range(6):
            d, _nrm, act = box_face(xi, st.box_lo[w], st.box_hi[w], st.box_kind[w], f)
            if act == 1 and d < h:
                keep *= 1.0 - st.wall_scale * wall_phi_poly6(d, h)
        total += 1.0 - keep
    return total


@ti.func
def colour_gradient(st: ti.template(), i: ti.i32, xi: vec3) -> vec3:
    """n_i = grad c at particle i [1/m], c the colour field with V_j ~ m/rho0 (fluid, boundary
    particles, and walls, which count as fluid: the wall wets)."""
    h = st.h
    vol = st.mass / st.rho0
    n = ti.Vector([0.0, 0.0, 0.0])
    for k in range(st.nbc[i]):
        r = xi - st.x[st.nbl[i, k]]
        n += vol * poly6_grad(r, r.dot(r), h)
    for k in range(st.bnbc[i]):
        b = st.bnbl[i, k]
        r = xi - st.bx[b]
        n += st.bpsi[b] / st.rho0 * poly6_grad(r, r.dot(r), h)
    for w in range(st.meta[0]):
        for f in range(6):
            d, nrm, act = box_face(xi, st.box_lo[w], st.box_hi[w], st.box_kind[w], f)
            if act == 1 and d < h:
                n -= wall_slice_poly6(d, h) * nrm
    return n


@ti.func
def wall_hydrostatic(st: ti.template(), d: ti.f32, nrm: vec3) -> ti.f32:
    """Hydrostatic part of the wall pressure (Adami et al. 2012, eq. 27): rho0 (-g . n) 2d for the
    mirror point 2d behind the particle, when gravity presses the fluid onto the wall [Pa]."""
    return st.rho0 * ti.max(-ti.Vector(st.gravity).dot(nrm), 0.0) * 2.0 * ti.max(d, 0.0)


@ti.func
def pressure_grad(st: ti.template(), r: vec3, rl: ti.f32) -> vec3:
    """The pressure force's kernel gradient: spiky (eq. 5), calibrated to the lattice (see
    fluid.world._gradient_scale) [1/m^4]; r = x_i - x_j [m], rl = |r|."""
    return st.grad_scale * spiky_grad(r, rl, st.h)


@ti.func
def forces_at(st: ti.template(), i: ti.i32, with_pressure: ti.template(), weight: ti.f32, dt: ti.f32) -> vec3:
    """Explicit part of eq. (1) for particle i: (-grad p + f_surface) / rho_i + g  [m/s^2].

    - pressure (``with_pressure``, WCSPH): the symmetric, momentum-conserving form of eq. (5),
      ``-sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W_spiky`` (Monaghan 1992; the gradient
      calibrated to the lattice, :func:`pressure_grad`). Boundary particles
      and walls push with the particle's own pressure only, ``-psi_b p_i/rho_i^2 grad W_ib``
      (Akinci et al. 2012, eq. 10; the walls' psi is the continuum ``rho0 s`` of their density
      support): a force that depends on the particle's own state only, so a resting fluid has an
      equilibrium. A wall pressure taken from the neighbours (a Shepard extrapolation, a
      hydrostatic head) does work on a resting column: it drove a convection cell (the middle
      rising at 1 cm/s, viscous shear carrying 7 % of the weight, the pressure at depth 14 % high)
      and at 0.5 Pa s boiled the column to 2.7 m/s.
    - surface tension from the colour field c = sum_j m_j/rho_j W_poly6 (Mueller et al. 2003,
      eq. 15-19; Kelager 2006, sec. 4.6): the surface force ``f = sigma kappa n`` on particles whose
      normal n = grad c exceeds the threshold (Brackbill et al. 1992, CSF). The curvature is the
      divergence of the unit normal, ``kappa = -sum_j V_j (n_j/|n_j| - n_i/|n_i|) . grad W_ij``
      (Morris 2000), not Mueller's ``-lap(c)/|n|``: on a 2-spacing support the discrete lap(c) of a
      flat face is as large as a corner's, which squeezes thin drops instead of rounding them.

    Also prepares the implicit viscosity step (eq. 6, see :mod:`fluid.viscosity`): writes the
    diagonal ``vdiag_i = dt mu/rho_i (sum_j V_j lap W_ij + boundary terms)`` and the boundary
    velocity term ``vbnd_i``. Adds ``weight`` times the reaction of every boundary pressure contact
    to its body's force and torque (Akinci et al. 2012, eq. 11).
    """
    h = st.h
    m = st.mass
    xi = st.x[i]
    ri = st.rho[i]
    dpi = 0.0
    if ti.static(with_pressure):
        dpi = st.p[i] / (ri * ri)
    diag = 0.0
    vb_sum = ti.Vector([0.0, 0.0, 0.0])
    a_pres = ti.Vector([0.0, 0.0, 0.0])
    ni = st.ncol[i]
    nni = ni.norm()
    surface_i = nni > st.threshold
    nhat_i = ni / nni if surface_i else ti.Vector([0.0, 0.0, 0.0])
    kappa = 0.0
    for k in range(st.nbc[i]):
        j = st.nbl[i, k]
        r = xi - st.x[j]
        r2 = r.dot(r)
        rl = ti.sqrt(r2)
        rj = st.rho[j]
        vol_j = m / rj
        diag += vol_j * visc_lap(rl, h)
        if ti.static(st.sigma > 0.0):
            nj = st.ncol[j]
            nnj = nj.norm()
            if surface_i and nnj > st.threshold:
                kappa -= vol_j * (nj / nnj - nhat_i).dot(poly6_grad(r, r2, h))
        if ti.static(with_pressure):
            a_pres -= m * (dpi + st.p[j] / (rj * rj)) * pressure_grad(st, r, rl)
    for k in range(st.bnbc[i]):
        b = st.bnbl[i, k]
        r = xi - st.bx[b]
        r2 = r.dot(r)
        rl = ti.sqrt(r2)
        vol_b = st.bpsi[b] / st.rho0
        body = st.bbody[b]
        cb = st.body_friction[body] * vol_b * visc_lap(rl, h)
        diag += cb
        vb_sum += cb * st.bv[b]
        if ti.static(with_pressure):
            ap = -st.bpsi[b] * dpi * pressure_grad(st, r, rl)
            a_pres += ap
            add_body_reaction(st, b, -weight * m * ap)
    for w in range(st.meta[0]):
        for f in range(6):
            d, nrm, act = box_face(xi, st.box_lo[w], st.box_hi[w], st.box_kind[w], f)
            if act == 1 and d < h:
                diag += st.box_friction[w, f] * wall_visc_lap(d, h)
                if ti.static(with_pressure):
                    a_pres += st.rho0 * st.wall_scale * dpi * wall_slice_spiky(d, h) * nrm
    k_visc = dt * st.mu / ri
    st.vdiag[i] = k_visc * diag
    st.vbnd[i] = k_visc * vb_sum
    a = ti.Vector(st.gravity) + a_pres
    if ti.static(st.sigma > 0.0) and surface_i:
        a += st.sigma * kappa * ni / ri  # CSF: f = sigma kappa n (Brackbill et al. 1992)
    return a


@ti.func
def add_body_reaction(st: ti.template(), b: ti.i32, f_body: vec3):
    """Add the force f_body [N] the fluid exerts at boundary particle b to its body's force and to its
    torque about the body's origin (``body_cur``), the sums :class:`fluid.state.FluidState` hands back."""
    body = st.bbody[b]
    st.body_force[body] += f_body
    st.body_torque[body] += (st.bx[b] - st.body_cur[body]).cross(f_body)


@ti.func
def viscosity_reaction(st: ti.template(), i: ti.i32, vi: vec3, weight: ti.f32):
    """Viscous force of particle i (velocity vi after the implicit step) on the bodies it touches:
    the opposite of ``m_i mu/rho_i V_b lap W_ib (u_b - u_i)`` (eq. 6; Akinci et al. 2012, eq. 11)."""
    h = st.h
    xi = st.x[i]
    c = st.mass * st.mu / st.rho[i]
    for k in range(st.bnbc[i]):
        b = st.bnbl[i, k]
        r = xi - st.bx[b]
        vol_b = st.bpsi[b] / st.rho0
        friction = st.body_friction[st.bbody[b]]
        add_body_reaction(st, b, -weight * c * friction * vol_b * visc_lap(r.norm(), h) * (st.bv[b] - vi))


@ti.func
def pcisph_pressure_at(
    st: ti.template(), i: ti.i32, par: ti.i32, weight: ti.f32, react: ti.template()
) -> vec3:
    """PCISPH pressure acceleration at predicted positions (Solenthaler & Pajarola 2009, eq. 5, rho ~ rho0):
    ``-sum_j m (p_i + p_j)/rho0^2 grad W_poly6(x*_i - x*_j)``. The gradient is that of the density
    kernel: the correction loop is then a Jacobi iteration on a symmetric positive semi-definite
    system (the mixed poly6-density/spiky-pressure operator is not symmetric and its iteration
    diverges on checkerboard modes); boundaries as in :func:`forces_at`
    (Akinci et al. 2012, eq. 10, with the extrapolated boundary pressure, stored in ``pbar``).

    With ``react`` the boundary part's reaction is added (times weight) to the bodies' wrench.
    """
    h = st.h
    inv = 1.0 / (st.rho0 * st.rho0)
    xi = st.xp[par, i]
    pi_ = st.p[i]
    a = ti.Vector([0.0, 0.0, 0.0])
    sh_w = poly6(0.0, h)
    sh_p = sh_w * pi_
    for k in range(st.nbc[i]):
        j = st.nbl[i, k]
        r = xi - st.xp[par, j]
        r2 = r.dot(r)
        a -= st.mass * (pi_ + st.p[j]) * inv * poly6_grad(r, r2, h)
        wj = poly6(r2, h)
        sh_w += wj
        sh_p += wj * st.p[j]
    pb = ti.max(pi_, sh_p / sh_w)
    st.pbar[i] = pb
    for k in range(st.bnbc[i]):
        b = st.bnbl[i, k]
        r = xi - st.bx[b]
        ab = -st.bpsi[b] * (pi_ + pb) * inv * poly6_grad(r, r.dot(r), h)
        a += ab
        if ti.static(react):
            add_body_reaction(st, b, -weight * st.mass * ab)
    for w in range(st.meta[0]):
        for f in range(6):
            d, nrm, act = box_face(xi, st.box_lo[w], st.box_hi[w], st.box_kind[w], f)
            if act == 1 and d < h:
                pw = pb + wall_hydrostatic(st, d, nrm)
                a += st.rho0 * (pi_ + pw) * inv * wall_slice_poly6(d, h) * nrm
    return a


@ti.func
def pcisph_diagonal(st: ti.template(), i: ti.i32) -> ti.f32:
    """dt^2-free diagonal of the PCISPH correction, -d rho*_i / d p_i * rho0^2 / dt^2 [m^2/kg... 1/m^6 kg^2].

    The S&P 2009 prototype (eq. 8) assumes a full fluid neighbourhood. Next to a wall the particle's own
    pressure also moves the particle itself against the wall support, a much stiffer response, so the
    diagonal is evaluated per particle from its actual neighbourhood (as IISPH does with a_ii):
    ``m^2 sum_j |grad W_ij|^2 + (D + B - s G) . (D + 2 B - 2 G)`` with D = sum_j m grad W_ij,
    B = sum_b psi_b grad W_ib (boundary particles), G = rho0 sum_faces A(d) n (walls), s the wall scale.
    """
    h = st.h
    m = st.mass
    xi = st.x[i]
    s2 = 0.0
    dsum = ti.Vector([0.0, 0.0, 0.0])
    bsum = ti.Vector([0.0, 0.0, 0.0])
    gsum = ti.Vector([0.0, 0.0, 0.0])
    for k in range(st.nbc[i]):
        r = xi - st.x[st.nbl[i, k]]
        g = poly6_grad(r, r.dot(r), h)
        s2 += g.dot(g)
        dsum += m * g
    for k in range(st.bnbc[i]):
        b = st.bnbl[i, k]
        r = xi - st.bx[b]
        bsum += st.bpsi[b] * poly6_grad(r, r.dot(r), h)
    for w in range(st.meta[0]):
        for f in range(6):
            d, nrm, act = box_face(xi, st.box_lo[w], st.box_hi[w], st.box_kind[w], f)
            if act == 1 and d < h:
                gsum += st.rho0 * wall_slice_poly6(d, h) * nrm
    grad_rho = dsum + bsum - st.wall_scale * gsum
    push = dsum + 2.0 * bsum - 2.0 * gsum
    return m * m * s2 + grad_rho.dot(push)
