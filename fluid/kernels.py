"""SPH smoothing kernels after Mueller et al. 2003 and their half-space integrals.

Notation: ``h`` is the support radius [m] (the kernels vanish for ``r >= h``), ``r`` a distance [m],
``rv`` a displacement vector ``x_i - x_j`` [m]. Kernels have units 1/m^3, gradients 1/m^4,
Laplacians 1/m^5.

The paper (eq. 4-6) uses "the form suggested by Mueller" [12]: poly6 for densities and the colour
field, the spiky gradient for pressure, the viscosity kernel's Laplacian for viscosity.

The half-space integrals give the density support of an analytic wall (a continuum of boundary
"particles" at rest density filling the solid side of a plane at distance ``d`` from the particle):
``Phi(d) = int_{solid} W dV`` and the slice integral ``A(d) = int_{plane at d} W dA = -dPhi/dd``.
They are exact polynomials for these kernels, derived by integrating the kernel over discs.
"""

import math

import numpy as np
import taichi as ti

vec3 = ti.types.vector(3, ti.f32)

PI = math.pi


# --- Mueller et al. 2003, eq. (20): poly6 -------------------------------------------------------------
@ti.func
def poly6(r2: ti.f32, h: ti.f32) -> ti.f32:
    """W_poly6 = 315/(64 pi h^9) (h^2 - r^2)^3 for r < h (takes r^2) [1/m^3]."""
    res = 0.0
    h2 = h * h
    if r2 < h2:
        q = h2 - r2
        res = 315.0 / (64.0 * PI * h**9) * q * q * q
    return res


@ti.func
def poly6_grad_weight(r2: ti.f32, h: ti.f32) -> ti.f32:
    """w with grad W_poly6 = w rv: -945/(32 pi h^9) (h^2 - r^2)^2 for r < h (takes r^2) [1/m^5]."""
    res = 0.0
    h2 = h * h
    if r2 < h2:
        q = h2 - r2
        res = -945.0 / (32.0 * PI * h**9) * q * q
    return res


@ti.func
def poly6_grad(rv: vec3, r2: ti.f32, h: ti.f32) -> vec3:
    """grad W_poly6 = -945/(32 pi h^9) (h^2 - r^2)^2 rv [1/m^4]."""
    return poly6_grad_weight(r2, h) * rv


@ti.func
def poly6_lap(r2: ti.f32, h: ti.f32) -> ti.f32:
    """lap W_poly6 = -945/(32 pi h^9) (h^2 - r^2)(3 h^2 - 7 r^2) [1/m^5]."""
    res = 0.0
    h2 = h * h
    if r2 < h2:
        res = -945.0 / (32.0 * PI * h**9) * (h2 - r2) * (3.0 * h2 - 7.0 * r2)
    return res


# --- Mueller et al. 2003, eq. (21): spiky gradient (pressure) -----------------------------------------
@ti.func
def spiky_grad_weight(r: ti.f32, h: ti.f32) -> ti.f32:
    """w with grad W_spiky = w rv: -45/(pi h^6) (h - r)^2 / r for 0 < r < h [1/m^5]."""
    res = 0.0
    if 1e-9 < r < h:
        q = h - r
        res = -45.0 / (PI * h**6) * q * q / r
    return res


@ti.func
def spiky_grad(rv: vec3, r: ti.f32, h: ti.f32) -> vec3:
    """grad W_spiky = -45/(pi h^6) (h - r)^2 rv/r for 0 < r < h [1/m^4]."""
    return spiky_grad_weight(r, h) * rv


# --- Mueller et al. 2003, eq. (22): viscosity kernel Laplacian ----------------------------------------
@ti.func
def visc_lap(r: ti.f32, h: ti.f32) -> ti.f32:
    """lap W_viscosity = 45/(pi h^6) (h - r) for r < h [1/m^5]."""
    res = 0.0
    if r < h:
        res = 45.0 / (PI * h**6) * (h - r)
    return res


# --- Half-space integrals (analytic wall boundary) ----------------------------------------------------
@ti.func
def wall_phi_poly6(d: ti.f32, h: ti.f32) -> ti.f32:
    """Phi(d) = int over the solid half-space beyond distance d of W_poly6 (dimensionless, 0..1).

    Disc integral of poly6 at height z: (315/(256 h^9)) (h^2-z^2)^4; integrated from d to h.
    Valid for -h <= d <= h (Phi(-h) = 1: the particle is a full support radius inside the solid).
    """
    dd = ti.min(ti.max(d, -h), h)
    c = 315.0 / (256.0 * h**9)
    fh = h**9 * (1.0 - 4.0 / 3.0 + 6.0 / 5.0 - 4.0 / 7.0 + 1.0 / 9.0)
    fd = (
        h**8 * dd
        - 4.0 / 3.0 * h**6 * dd**3
        + 6.0 / 5.0 * h**4 * dd**5
        - 4.0 / 7.0 * h**2 * dd**7
        + dd**9 / 9.0
    )
    return c * (fh - fd)


@ti.func
def wall_slice_poly6(d: ti.f32, h: ti.f32) -> ti.f32:
    """A(d) = -dPhi_poly6/dd = 315/(256 h^9) (h^2 - d^2)^4 [1/m]: colour-field gradient magnitude."""
    res = 0.0
    if ti.abs(d) < h:
        q = h * h - d * d
        res = 315.0 / (256.0 * h**9) * q**4
    return res


@ti.func
def wall_slice_spiky(d: ti.f32, h: ti.f32) -> ti.f32:
    """A(d) for the spiky kernel: 30/h^6 (h (h-d)^4/4 - (h-d)^5/5) [1/m] (d clamped to [0, h])."""
    dd = ti.min(ti.max(d, 0.0), h)
    u = h - dd
    return 30.0 / h**6 * (h * u**4 / 4.0 - u**5 / 5.0)


@ti.func
def wall_visc_lap(d: ti.f32, h: ti.f32) -> ti.f32:
    """int over the solid half-space of lap W_viscosity: 90/h^6 (h^4/12 - h^3 d/6 + h d^3/6 - d^4/12)."""
    dd = ti.min(ti.max(d, 0.0), h)
    return 90.0 / h**6 * (h**4 / 12.0 - h**3 * dd / 6.0 + h * dd**3 / 6.0 - dd**4 / 12.0)


# --- NumPy versions (used on the host: calibration of the particle mass, PCISPH delta, tests) ---------
def poly6_np(r: np.ndarray, h: float) -> np.ndarray:
    """W_poly6(r) [1/m^3] for an array of distances r [m]."""
    q = np.clip(h * h - r * r, 0.0, None)
    return 315.0 / (64.0 * PI * h**9) * q**3


def poly6_grad_np(rv: np.ndarray, h: float) -> np.ndarray:
    """grad W_poly6 for displacements rv (N,3) [m] -> (N,3) [1/m^4]."""
    r2 = np.sum(rv * rv, axis=1)
    q = np.clip(h * h - r2, 0.0, None)
    return (-945.0 / (32.0 * PI * h**9) * q * q)[:, None] * rv


def spiky_grad_np(rv: np.ndarray, h: float) -> np.ndarray:
    """grad W_spiky for displacements rv (N,3) [m] -> (N,3) [1/m^4] (zero at r = 0 and r >= h)."""
    r = np.linalg.norm(rv, axis=1)
    out = np.zeros_like(rv)
    ok = (r > 1e-12) & (r < h)
    q = h - r[ok]
    out[ok] = (-45.0 / (PI * h**6) * q * q / r[ok])[:, None] * rv[ok]
    return out


def lattice_offsets(spacing: float, h: float) -> np.ndarray:
    """Offsets (K,3) [m] of a cubic lattice of the given spacing within the support radius h (incl. 0)."""
    k = math.ceil(h / spacing)
    g = np.arange(-k, k + 1, dtype=np.float64) * spacing
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return pts[np.linalg.norm(pts, axis=1) < h]
