"""Analytic static boundaries (kitchen box, griddle plate) with density support.

A static box is either a container (``kind = INSIDE``: fluid kept inside, the solid is outside each of
its six faces) or a solid (``kind = SOLID``: fluid kept outside, e.g. the griddle plate). Near a wall
the fluid sees a continuum of boundary material at rest density on the solid side of a plane at
distance d (a density map in the sense of Koschier & Bender 2017, evaluated in closed form for a
plane): density support ``rho0 * Phi(d)``, pressure by mirroring ``p_b = p_i`` (Akinci et al. 2012,
eq. 10 with the pressure mirrored), viscosity with the wall at rest (eq. 6 with ``u_j = 0``), and the
colour field (the wall wets). A container combines its faces' density support as
``1 - prod_f (1 - s Phi(d_f))`` (``fluid.forces.wall_fraction``: exact on faces, within 1.5 % of a
lattice in edges and corners) but sums the faces' gradients, which in an edge overstate each face's
pull (by 28 % one radius from two faces). The combination's exact derivative was tried (d5fffb4,
reverted by c02e27f): on the benchmark's dam break it did not lower the 10k run's errors and raised
the 2k run's max-error spikes, so the plain sum stays. A solid uses the plane of its nearest
feature. Particles that still cross a wall are projected back onto ``FluidConfig.wall_margin`` and
lose their velocity into the wall. That is meant as a safety net, but a resting column's floor
layer in fact rests on it (a known fault, kept in view by ``tests/fluid/test_fluid_validation.py::test_walls_hold_a_resting_column_off_the_safety_net``):
for WCSPH and DFSPH a wall pushes with the particle's own pressure alone, and its gradient half a
spacing from a face is 0.88 of the missing half lattice's (``rho0 s A_spiky(d)`` against
``sum_j m grad W_spiky`` over the lattice beyond the face), so the pair terms of the fluid above push
harder. The PCISPH and DFSPH solves therefore move particles where the net will put them, so that
the density they predict is the one that follows.
"""

import numpy as np
import taichi as ti

from .kernels import vec3

INSIDE = 1
SOLID = 0
MAX_BOXES = 8


@ti.func
def box_face(x: vec3, lo: vec3, hi: vec3, kind: ti.i32, f: ti.i32):
    """Plane ``f`` (0..5) of a static box as seen from x: (distance d [m], unit normal into the fluid, active).

    INSIDE boxes: faces -x,+x,-y,+y,-z,+z; ``d`` is the distance from the face into the box. SOLID
    boxes: only f == 0 is active, the plane tangent to the box at its nearest point (normal = SDF
    gradient), ``d`` the signed distance (negative inside the solid).
    """
    d = 0.0
    nrm = ti.Vector([0.0, 0.0, 0.0])
    active = 0
    if kind == INSIDE:
        axis = f // 2
        e = ti.Vector([ti.cast(axis == 0, ti.f32), ti.cast(axis == 1, ti.f32), ti.cast(axis == 2, ti.f32)])
        active = 1
        if f % 2 == 0:
            d = (x - lo).dot(e)
            nrm = e
        else:
            d = (hi - x).dot(e)
            nrm = -e
    elif f == 0:
        active = 1
        c = 0.5 * (lo + hi)
        half = 0.5 * (hi - lo)
        rel = x - c
        q = ti.abs(rel) - half
        qmax = ti.max(q[0], ti.max(q[1], q[2]))
        if qmax > 0.0:
            outside = ti.max(q, 0.0)
            d = outside.norm()
            sgn = ti.Vector(
                [1.0 if rel[0] >= 0 else -1.0, 1.0 if rel[1] >= 0 else -1.0, 1.0 if rel[2] >= 0 else -1.0]
            )
            nrm = sgn * outside / ti.max(d, 1e-12)
        else:
            d = qmax
            if q[0] >= q[1] and q[0] >= q[2]:
                nrm = ti.Vector([1.0 if rel[0] >= 0 else -1.0, 0.0, 0.0])
            elif q[1] >= q[2]:
                nrm = ti.Vector([0.0, 1.0 if rel[1] >= 0 else -1.0, 0.0])
            else:
                nrm = ti.Vector([0.0, 0.0, 1.0 if rel[2] >= 0 else -1.0])
    return d, nrm, active


def box_distance_np(pts: np.ndarray, lo: np.ndarray, hi: np.ndarray, kind: int) -> np.ndarray:
    """Distance [m] from points (N,3) to the solid side of a static box (negative: inside the solid)."""
    if kind == INSIDE:
        return np.minimum(pts - lo, hi - pts).min(axis=1)
    c, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    q = np.abs(pts - c) - half
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
