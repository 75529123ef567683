"""The uniform-grid neighbour search against brute force."""

import numpy as np
from fluid_helpers import small_config, water
from scipy.spatial import cKDTree

from fluid import FluidWorld


def test_neighbour_lists_match_brute_force():
    rng = np.random.default_rng(7)
    w = FluidWorld(small_config(preset=water(surface_tension=0.0), gravity=(0.0, 0.0, 0.0)))
    pts = rng.uniform((-0.03, -0.03, 0.0), (0.03, 0.03, 0.04), size=(1500, 3))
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
