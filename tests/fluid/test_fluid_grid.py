"""The uniform-grid neighbour search against brute force."""

import numpy as np
import pytest
from fluid_helpers import small_config, water
from scipy.spatial import cKDTree

from fluid import FluidWorld


def _blobs(rng: np.random.Generator, centres: list[tuple[float, float, float]], n: int) -> np.ndarray:
    """n points spread evenly over 6 x 6 x 4 cm blobs at the given centres [m]."""
    half = np.array([0.03, 0.03, 0.02])
    return np.concatenate(
        [rng.uniform(np.subtract(c, half), np.add(c, half), size=(n // len(centres), 3)) for c in centres]
    )


def _wrapping_cell_centre(w: FluidWorld, k: int) -> tuple[float, float, float]:
    """Centre [m] of the cell whose linear index is k times the hash table's size: the row of its
    x-neighbours runs from the table's last bucket to its first."""
    cfg, h = w.config, w.support_radius
    nx, ny, _ = cfg.grid_dims
    lin = k * w._st.grid.num_buckets
    cell = (lin % nx, (lin // nx) % ny, lin // (nx * ny))
    return tuple(cfg.domain_min[a] + (cell[a] + 0.5) * h for a in range(3))


# The small domain has fewer cells than the hash table; the wide one has 50 times more, so cells far
# apart share buckets, and one blob sits where rows of x-neighbouring cells wrap around the table.
@pytest.mark.parametrize(
    ("domain", "centres"),
    [
        (((-0.1, -0.1, -0.05), (0.1, 0.1, 0.15)), [(0.0, 0.0, 0.02)]),
        (((-0.5, -0.5, -0.05), (0.5, 0.5, 0.5)), [(-0.3, -0.3, 0.1), (0.31, 0.27, 0.33), "wrap"]),
    ],
)
def test_neighbour_lists_match_brute_force(domain, centres):
    rng = np.random.default_rng(7)
    cfg = small_config(
        preset=water(surface_tension=0.0), gravity=(0.0, 0.0, 0.0), domain_min=domain[0], domain_max=domain[1]
    )
    w = FluidWorld(cfg)
    centres = [_wrapping_cell_centre(w, 20) if c == "wrap" else c for c in centres]
    pts = _blobs(rng, centres, 1500)
    w.emit_points(pts)
    w.step(1e-7, substeps=1)  # builds the lists from pts; moves particles by < 1e-9 m
    counts, lists = w.neighbor_lists()
    h = w.support_radius
    tree = cKDTree(pts)
    for i in range(len(pts)):
        got = set(lists[i, : counts[i]].tolist())
        want = set(tree.query_ball_point(pts[i], h)) - {i}
        unsure = {j for j in want ^ got if abs(np.linalg.norm(pts[j] - pts[i]) - h) < 1e-6}
        assert got ^ want <= unsure, i
    assert counts.max() < w.config.max_neighbors
    if len(centres) > 1:  # the wide domain exercises what it is meant to
        dims = np.array(cfg.grid_dims)
        cells = np.clip(np.floor((pts - np.array(cfg.domain_min)) / h).astype(int), 0, dims - 1)
        lin = cells[:, 0] + dims[0] * (cells[:, 1] + dims[1] * cells[:, 2])
        buckets = w._st.grid.num_buckets
        assert np.prod(dims) > 10 * buckets
        assert np.any((lin - 1) % buckets > (lin + 1) % buckets)  # a row wraps
