"""The SPH kernels (Mueller et al. 2003) and their half-space integrals, against numerical quadrature."""

import numpy as np
import pytest
import taichi as ti

from fluid import kernels

H = 0.01


def _grid(h: float, n: int = 80):
    g = (np.arange(n) + 0.5) / n * 2 * h - h
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return pts, (2 * h / n) ** 3


def test_poly6_is_normalised():
    pts, dv = _grid(H)
    w = kernels.poly6_np(np.linalg.norm(pts, axis=1), H)
    assert w.sum() * dv == pytest.approx(1.0, rel=2e-3)


@ti.kernel
def _wall_terms(
    d: ti.types.ndarray(dtype=ti.f32, ndim=1), out: ti.types.ndarray(dtype=ti.f32, ndim=2), h: ti.f32
):
    for i in range(d.shape[0]):
        out[i, 0] = kernels.wall_phi_poly6(d[i], h)
        out[i, 1] = kernels.wall_slice_poly6(d[i], h)
        out[i, 2] = kernels.wall_slice_spiky(d[i], h)
        out[i, 3] = kernels.wall_visc_lap(d[i], h)


def test_half_space_integrals_match_quadrature():
    pts, dv = _grid(H)
    r = np.linalg.norm(pts, axis=1)
    ds = np.array([-0.5 * H, 0.0, 0.25 * H, 0.5 * H, 0.8 * H], dtype=np.float32)
    out = np.zeros((len(ds), 4), dtype=np.float32)
    _wall_terms(ds, out, H)
    w6 = kernels.poly6_np(r, H)
    gs = np.linalg.norm(kernels.spiky_grad_np(pts, H), axis=1)
    lap = np.where(r < H, 45.0 / (np.pi * H**6) * (H - r), 0.0)
    for k, d in enumerate(ds):
        solid = pts[:, 2] > d  # the particle at the origin, the wall's solid side beyond z = d
        assert out[k, 0] == pytest.approx(w6[solid].sum() * dv, abs=3e-3)
        # slice integral: magnitude of the spiky gradient's normal component integrated over the solid
        gz = kernels.spiky_grad_np(pts, H)[:, 2]
        if d >= 0:
            assert out[k, 2] == pytest.approx(abs(gz[solid].sum()) * dv, rel=3e-2)
            assert out[k, 3] == pytest.approx(lap[solid].sum() * dv, rel=3e-2)
    assert np.all(gs >= 0)
    # Phi is 1 a full support inside the solid, 1/2 on the plane, 0 a support away
    full = np.zeros((3, 4), dtype=np.float32)
    _wall_terms(np.array([-H, 0.0, H], dtype=np.float32), full, H)
    assert full[:, 0] == pytest.approx([1.0, 0.5, 0.0], abs=1e-5)


def test_slice_is_minus_derivative_of_phi():
    ds = np.linspace(-0.8 * H, 0.8 * H, 9).astype(np.float32)
    eps = np.float32(1e-5)
    out = np.zeros((len(ds), 4), dtype=np.float32)
    up, dn = np.zeros_like(out), np.zeros_like(out)
    _wall_terms(ds, out, H)
    _wall_terms(ds + eps, up, H)
    _wall_terms(ds - eps, dn, H)
    deriv = (up[:, 0] - dn[:, 0]) / (2 * eps)
    assert -deriv == pytest.approx(out[:, 1], rel=2e-2, abs=1.0)


def test_lattice_offsets_lie_within_support():
    off = kernels.lattice_offsets(0.005, H)
    assert np.all(np.linalg.norm(off, axis=1) < H)
    # support radius of 2 spacings: the 3x3x3 block (corners at sqrt(3) spacings); r = 2 is excluded
    assert len(off) == 27
