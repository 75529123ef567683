"""The hand's path in the viewer as chunked line segments.

The path grows by one segment whenever the hand has moved ``min_step`` since the last point. Segments
go into the current chunk, one viser line-segments node; a chunk holds at most ``chunk_segments``
segments and one colour (the held object's), so a new node starts when the chunk is full or the
colour changes. An update resends only the current chunk, never the whole path.
"""

from __future__ import annotations

import numpy as np
import viser


class Trajectory:
    """The path under the scene node ``name`` (chunks are its children ``chunk_0``, ``chunk_1`` ...).

    ``chunk_segments`` segments per chunk; ``min_step`` m between points; ``thickness`` m line width.
    """

    def __init__(
        self,
        scene: viser.SceneApi,
        name: str = "/trajectory",
        chunk_segments: int = 32,
        min_step: float = 0.002,
        thickness: float = 0.003,
    ):
        if not isinstance(chunk_segments, int) or chunk_segments < 1:
            raise ValueError(f"chunk_segments must be an integer >= 1, got {chunk_segments!r}")
        if not (min_step >= 0.0 and np.isfinite(min_step)):
            raise ValueError(f"min_step must be a finite distance >= 0 m, got {min_step!r}")
        self._scene = scene
        self._name = name
        self._chunk_segments = chunk_segments
        self._min_step = float(min_step)
        self._thickness = float(thickness)
        self._handles: list[viser.LineSegmentsHandle] = []
        self._points = np.empty((0, 2, 3), dtype=np.float32)
        self._rgb: tuple[int, int, int] | None = None
        self._last: np.ndarray | None = None

    @property
    def chunks(self) -> int:
        """Number of chunk nodes so far."""
        return len(self._handles)

    def append(self, position: np.ndarray, rgb: tuple[int, int, int]) -> None:
        """Extend the path to ``position`` (3,) m, world frame, drawn in ``rgb``."""
        p = np.asarray(position, dtype=np.float32)
        if self._last is None:
            self._last = p
            return
        if float(np.linalg.norm(p - self._last)) < self._min_step:
            return
        segment = np.stack([self._last, p])[None]
        self._last = p
        if self._handles and len(self._points) < self._chunk_segments and rgb == self._rgb:
            self._points = np.concatenate([self._points, segment])
            self._handles[-1].points = self._points
            return
        self._points = segment
        self._rgb = rgb
        self._handles.append(
            self._scene.add_line_segments(
                f"{self._name}/chunk_{len(self._handles)}",
                self._points,
                rgb,
                thickness=self._thickness,
            )
        )

    def clear(self) -> None:
        """Remove every chunk; the next point starts a new path."""
        for handle in self._handles:
            handle.remove()
        self._handles = []
        self._points = np.empty((0, 2, 3), dtype=np.float32)
        self._rgb = None
        self._last = None
