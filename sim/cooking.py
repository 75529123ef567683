"""Cooking: settled batter on the griddle becomes a rigid pancake.

The batter's particles on the griddle give the pancake: their footprint (a principal-axis ellipse
fit in the griddle plane: for a uniform ellipse of semi-axes a, b the covariance eigenvalues are
a^2/4, b^2/4) gives its size, shape and orientation, and their volume (particles x particle mass /
batter density) over the footprint gives its thickness. Particles are grouped into blobs by linking
those closer than ``blob_link`` particle spacings; batter in several sizeable blobs is a torn pancake.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from sim.config import CookingConfig
from sim.pancake import PancakeShape

MIN_BLOB_FRACTION = 0.1
"""A blob with at least this fraction of the batter counts as a piece of its own (torn)."""


@dataclass(frozen=True)
class Footprint:
    """The batter's footprint on the griddle (world frame, m).

    ``centre`` (2,) and ``yaw`` (rad) of the ellipse, semi-axes ``a >= b``, the ``volume`` (m^3) of the
    particles, ``blobs`` (pieces holding >= 10 % of the batter), ``particles`` counted.
    """

    centre: tuple[float, float]
    yaw: float
    a: float
    b: float
    volume: float
    blobs: int
    particles: int

    @property
    def diameter(self) -> float:
        """Mean diameter (m)."""
        return 2.0 * math.sqrt(self.a * self.b)


def count_blobs(xy: np.ndarray, link: float) -> tuple[int, np.ndarray]:
    """Connected groups of points ``xy`` (n, 2) m linked closer than ``link`` m: (count >= 10 %, labels)."""
    n = len(xy)
    if n == 0:
        return 0, np.zeros(0, dtype=np.int64)
    pairs = cKDTree(xy).query_pairs(link, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    return int(np.sum(sizes >= MIN_BLOB_FRACTION * n)), labels


def footprint(positions: np.ndarray, particle_volume: float, spacing: float, cfg: CookingConfig) -> Footprint:
    """Fit the footprint of batter particles ``positions`` (n, 3) m, each of ``particle_volume`` m^3.

    The ellipse is fitted to the largest blob; the volume counts every particle on the griddle.
    """
    xy = np.asarray(positions, dtype=np.float64)[:, :2]
    blobs, labels = count_blobs(xy, cfg.blob_link * spacing)
    main = xy[labels == np.argmax(np.bincount(labels))] if len(xy) else xy
    centre = main.mean(axis=0)
    cov = np.cov((main - centre).T) if len(main) > 2 else np.eye(2) * (spacing / 2) ** 2
    evals, evecs = np.linalg.eigh(cov)
    # A particle stands for a cell of width ``spacing``: widen the fit by half a spacing.
    b, a = (2.0 * math.sqrt(max(float(v), 0.0)) + 0.5 * spacing for v in evals)
    yaw = math.atan2(evecs[1, 1], evecs[0, 1])
    return Footprint(
        centre=(float(centre[0]), float(centre[1])),
        yaw=yaw,
        a=a,
        b=b,
        volume=len(xy) * particle_volume,
        blobs=blobs,
        particles=len(xy),
    )


def pancake_shape(fp: Footprint, cfg: CookingConfig, rim_width: float) -> PancakeShape:
    """The pancake of footprint ``fp``: its semi-axes, and the thickness that holds its volume.

    ``rim_width`` (m) is the horizontal width of the tapered rim (at most a third of the short axis).
    """
    a, b = fp.a, fp.b
    rim = min(rim_width, b / 3.0)
    unit = PancakeShape(a, b, 1.0, rim)  # volume is linear in thickness
    thickness = max(cfg.min_thickness, fp.volume / unit.volume())
    return PancakeShape(a, b, thickness, rim)


class SettleClock:
    """Decides when poured batter has settled (slow for ``settle_time``) or cooked long enough."""

    def __init__(self, cfg: CookingConfig):
        self.cfg = cfg
        self._slow_since: float | None = None
        self._pour_stopped_at: float | None = None
        self._in_cup = -1

    def pour_stopped(self, t: float) -> None:
        """The pour stopped at ``t`` (s); restarting a pour is :meth:`pour_started`."""
        self._pour_stopped_at = t

    def pour_started(self) -> None:
        self._pour_stopped_at = None

    def ready(self, t: float, mean_speed: float, on_griddle: int, in_flight: int, in_cup: int) -> bool:
        """True when the batter (``on_griddle`` particles, mean speed m/s) should become a pancake.

        Settled means: (almost) nothing in flight (batter clinging to the cup or the griddle's edge is
        not in flight, see :mod:`sim.batter`), the
        cup's content unchanged (no pour under way) and the batter on the griddle slower than
        ``settle_speed``, all for ``settle_time``.
        """
        if on_griddle < self.cfg.min_particles:
            self._slow_since = None
            return False
        steady = in_cup == self._in_cup
        self._in_cup = in_cup
        if mean_speed < self.cfg.settle_speed and in_flight <= max(2, 0.02 * on_griddle) and steady:
            if self._slow_since is None:
                self._slow_since = t
            if t - self._slow_since >= self.cfg.settle_time:
                return True
        else:
            self._slow_since = None
        return self._pour_stopped_at is not None and t - self._pour_stopped_at >= self.cfg.cook_time
