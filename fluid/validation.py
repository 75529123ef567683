"""Experimental reference data and measurements for validating the solver.

Martin, J. C. and Moyce, W. J. (1952), "Part IV. An experimental study of the collapse of liquid
columns on a rigid horizontal plane", Phil. Trans. R. Soc. Lond. A 244 (882), 312-324: surge front
position Z = z/a against T = t sqrt(2 g / a) for a column of width a and height n^2 a, here n^2 = 2,
a = 2.25 in (their Figure 3). The numbers are the digitisation shipped with PySPH
(pypr/pysph, ``pysph/examples/db_exp_data.py``, ``mm_data_2``).
"""

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

# (T, Z) for n^2 = 2, a = 2.25 in (Martin & Moyce 1952, Fig. 3; digitised in pysph db_exp_data.py)
MARTIN_MOYCE_N2_2 = np.array(
    [
        (0.832, 1.217),
        (1.219, 1.474),
        (1.997, 2.292),
        (2.547, 2.995),
        (3.345, 4.134),
        (4.034, 4.944),
        (4.418, 5.881),
        (5.091, 6.980),
        (5.685, 7.945),
        (6.306, 8.966),
    ]
)


def martin_moyce(t_min: float = 0.8, t_max: float = 3.3) -> tuple[np.ndarray, np.ndarray]:
    """Experimental (T, Z) points with t_min <= T <= t_max (dimensionless)."""
    d = MARTIN_MOYCE_N2_2
    sel = (d[:, 0] >= t_min) & (d[:, 0] <= t_max)
    return d[sel, 0], d[sel, 1]


def surge_front(positions: np.ndarray, wall_x: float, spacing: float, z_max: float) -> float:
    """Surge front distance from the wall the column stood against [m].

    The front is the largest x among the floor layer's particles (``z < z_max``) of the fluid's main
    body, plus half a spacing (the particle's own extent). The main body is the largest set of
    particles connected by links shorter than 1.5 spacings. Martin & Moyce read the leading edge of
    the continuous sheet. Droplets splashed ahead of it, one or a few together, are not that edge:
    counted, a pair of them flung ahead of a 5 mm dam break moved its front by 8 % from one run to a
    run that differed only in the rounding of a sum.

    Args:
        positions: (n,3) particle positions [m].
        wall_x: x of the wall behind the column [m].
        spacing: particle spacing [m].
        z_max: height of the floor layer considered [m].
    """
    p = np.asarray(positions, dtype=np.float64)
    n = len(p)
    if n == 0:
        return 0.0
    pairs = cKDTree(p).query_pairs(1.5 * spacing, output_type="ndarray")
    links = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(links, directed=False)
    floor = (labels == np.bincount(labels).argmax()) & (p[:, 2] < z_max)
    if not floor.any():
        return 0.0
    return float(p[floor, 0].max() - wall_x + 0.5 * spacing)


def principal_axes_ratio(positions: np.ndarray) -> float:
    """sqrt(largest / smallest eigenvalue) of the position covariance (1 for a sphere) [1]."""
    c = np.cov((positions - positions.mean(axis=0)).T)
    ev = np.linalg.eigvalsh(c)
    return float(np.sqrt(ev[-1] / ev[0]))
