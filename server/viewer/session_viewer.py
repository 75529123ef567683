"""One session's live scene in viser: bodies, batter, the hand's path, alert markers, event labels.

:class:`SessionViewer` runs a ``viser.ViserServer`` (in the session's worker process, bound to
127.0.0.1 by default) and mirrors a :class:`sim.kitchen.Kitchen` into it: the bodies as mesh nodes
under ``/kitchen`` (see :mod:`server.viewer.bodies`); batter particles as the point cloud
``/batter``; the hand's path as ``/trajectory/chunk_<i>`` (see :mod:`server.viewer.trajectory`);
alerts as red spheres ``/alerts/<i>`` with a child label; event labels as ``/events/<i>``; the live
scores in the GUI panel.

viser sends a node's pose or property only when it is assigned: nodes are created once, and an
update assigns only what moved. The viewer is not thread-bound; its public methods hold one lock.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import socket
import threading

import numpy as np
import viser

from server.viewer.bodies import RGB, KitchenBodies
from server.viewer.trajectory import Trajectory
from sim.episode import HeldObject
from sim.kitchen import Kitchen, KitchenState

log = logging.getLogger(__name__)


BATTER_RGB: RGB = (236, 205, 130)
PATH_RGB: dict[HeldObject, RGB] = {
    HeldObject.NONE: (60, 130, 230),
    HeldObject.CUP: (40, 175, 90),
    HeldObject.SPATULA: (240, 150, 30),
}
"""The path's colour by what the hand holds."""
ALERT_RGB: RGB = (220, 30, 30)
ALERT_RADIUS = 0.01
"""m, radius of an alert marker."""
MAX_LABELS = 200
"""Alert markers and event labels each kept at most (the oldest go first)."""


def _check_vector(name: str, value, size: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {size} finite numbers, got {value!r}")
    return arr


def _check_time(t) -> float:
    if (
        isinstance(t, bool)
        or not isinstance(t, (int, float, np.floating, np.integer))
        or not math.isfinite(t)
    ):
        raise ValueError(f"t must be a finite time in s, got {t!r}")
    return float(t)


def _check_name(name: str, value) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{name} must be a non-empty string, got {value!r}")
    return value


def _check_bindable(host: str, port: int) -> None:
    """Fail fast on an address this machine cannot listen on (viser would retry 1000 ports, then hang)."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ValueError(f"port must be an integer in [0, 65535] (0: any free port), got {port!r}")
    try:
        infos = socket.getaddrinfo(host, 0, type=socket.SOCK_STREAM)
        with socket.socket(infos[0][0], socket.SOCK_STREAM) as probe:
            probe.bind(infos[0][4])
    except OSError as exc:
        raise ValueError(f"cannot listen on host {host!r} ({exc}); use 127.0.0.1 or a local address") from exc


class SessionViewer:
    """A viser server showing ``kitchen`` live; ``port`` 0 takes any free port, and a taken port
    moves on to the next free one: :attr:`port` is the one really bound.

    ``chunk_segments``: segments per path chunk; ``max_particles``: batter particles drawn at most
    (evenly thinned above it).
    """

    def __init__(
        self,
        kitchen: Kitchen,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        chunk_segments: int = 32,
        max_particles: int = 5000,
    ):
        _check_bindable(host, port)
        if isinstance(max_particles, bool) or not isinstance(max_particles, int) or max_particles < 1:
            raise ValueError(f"max_particles must be an integer >= 1, got {max_particles!r}")
        self._lock = threading.RLock()
        # viser prints a banner with its URL whatever `verbose` says; the worker logs the port instead
        # (the public URL is the app's /viewer/{id}/, not this one).
        with contextlib.redirect_stdout(io.StringIO()):
            self._server = viser.ViserServer(host=host, port=port, label="pancake kitchen", verbose=False)
        try:
            self.host = host
            self.port: int = self._server.get_port()
            log.info("viewer listening", extra={"host": host, "port": self.port})
            self._max_particles = max_particles
            scene = self._server.scene
            scene.set_up_direction("+z")
            # A plain sky light instead of viser's image-based one, which washes the kitchen's colours
            # out (and a preset environment map would add its JPEG to every viewer's first download).
            scene.configure_environment_map(hdri=None)
            scene.add_light_hemisphere("/lights/sky", ground_color=(120, 110, 100), intensity=1.6)
            self._server.initial_camera.position = (0.35, -0.6, 0.45)
            self._server.initial_camera.look_at = (0.0, -0.08, 0.05)
            self._client = None
            self._bodies = KitchenBodies(scene)
            self._particles: viser.PointCloudHandle | None = None
            self._trajectory = Trajectory(scene, chunk_segments=chunk_segments)
            self._alerts: list[viser.IcosphereHandle] = []
            self._labels: list[viser.LabelHandle] = []
            self._alert_count = 0
            self._label_count = 0
            self._scores: dict[str, viser.GuiMarkdownHandle] = {}
            self._closed = False
            self.reset(kitchen)
        except BaseException:
            self._server.stop()  # no server thread outlives a viewer that failed to start
            raise

    @property
    def server(self) -> viser.ViserServer:
        """The viser server (for its clients and scene)."""
        return self._server

    # --- episodes --------------------------------------------------------------------------------

    def reset(self, kitchen: Kitchen) -> None:
        """A new episode in ``kitchen``: rebuild its bodies; clear the path, markers, labels and scores."""
        with self._lock:
            self._check_open()
            self._bodies.clear()
            if self._particles is not None:
                self._particles.remove()
                self._particles = None
            self._trajectory.clear()
            for handle in [*self._alerts, *self._labels, *self._scores.values()]:
                handle.remove()
            self._alerts, self._labels, self._scores = [], [], {}
            self._client = kitchen.client
            if self._client is not None:
                self._bodies.sync(kitchen)
                self._update_particles(kitchen)

    def update(self, kitchen: Kitchen, state: KitchenState) -> None:
        """Show ``kitchen`` after a step (meant for ~30 Hz): poses of the links that moved, the batter,
        and the hand's path extended to ``state.hand_pos``. Bodies created or removed since the last
        call (the pancake once formed) appear or go; a kitchen reset without :meth:`reset` is rebuilt."""
        with self._lock:
            self._check_open()
            if kitchen.client is None:
                raise ValueError("the kitchen has no world (closed or never reset); call kitchen.reset(seed)")
            with self._server.atomic():
                if kitchen.client is not self._client:
                    self.reset(kitchen)
                self._bodies.sync(kitchen)
                self._bodies.send_poses()
                self._update_particles(kitchen)
                self._trajectory.append(state.hand_pos, PATH_RGB.get(state.held, PATH_RGB[HeldObject.NONE]))
            # Out now rather than at viser's next 1/60 s window: one frame per update either way, and
            # the hand's move reaches the browser up to a window sooner.
            self._server.flush()

    # --- annotations -----------------------------------------------------------------------------

    def mark_alert(self, segment: str, position: tuple[float, float, float], t: float) -> None:
        """A red marker where the ``segment``'s failure alert fired: ``position`` (3,) m, world frame,
        at episode time ``t`` (s), with a label."""
        segment = _check_name("segment", segment)
        p = _check_vector("position", position, 3)
        t = _check_time(t)
        with self._lock:
            self._check_open()
            name = f"/alerts/{self._alert_count}"
            self._alert_count += 1
            marker = self._server.scene.add_icosphere(
                name, radius=ALERT_RADIUS, color=ALERT_RGB, subdivisions=2, position=p
            )
            self._server.scene.add_label(
                f"{name}/label",
                f"{segment} alert {t:.2f} s",
                position=(0.0, 0.0, 2.5 * ALERT_RADIUS),
                anchor="bottom-center",
            )
            self._alerts.append(marker)  # removing the marker removes its label
            self._trim(self._alerts)
            self._server.flush()

    def label_event(self, kind: str, position: tuple[float, float, float], t: float) -> None:
        """A small text label ``kind`` at ``position`` (3,) m, world frame, for an event at ``t`` (s)."""
        kind = _check_name("kind", kind)
        p = _check_vector("position", position, 3)
        t = _check_time(t)
        with self._lock:
            self._check_open()
            self._labels.append(
                self._server.scene.add_label(
                    f"/events/{self._label_count}",
                    f"{kind} {t:.2f} s",
                    position=p,
                    font_screen_scale=0.7,
                    anchor="bottom-left",
                )
            )
            self._label_count += 1
            self._trim(self._labels)

    def set_score(self, segment: str, score: float | None) -> None:
        """Show the predictor's live failure score of ``segment`` (None: no score, the segment is not
        active) in the GUI panel."""
        segment = _check_name("segment", segment)
        if score is not None:
            if isinstance(score, bool) or not isinstance(score, (int, float, np.floating, np.integer)):
                raise ValueError(f"score must be a number or None, got {score!r}")
            if not math.isfinite(score):
                raise ValueError(f"score must be finite, got {score!r}")
        text = f"**{segment}** failure score: " + ("–" if score is None else f"{float(score):.3f}")
        with self._lock:
            self._check_open()
            handle = self._scores.get(segment)
            if handle is None:
                self._scores[segment] = self._server.gui.add_markdown(text)
            else:
                handle.content = text

    # --- life cycle ------------------------------------------------------------------------------

    def close(self) -> None:
        """Stop the viser server (idempotent)."""
        with self._lock:
            if not self._closed:
                self._closed = True
                self._server.stop()

    def __enter__(self) -> SessionViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the viewer is closed; create a new SessionViewer")

    def _update_particles(self, kitchen: Kitchen) -> None:
        batter = getattr(kitchen, "batter", None)
        if batter is None:
            if self._particles is not None:
                self._particles.remove()
                self._particles = None
            return
        points = np.asarray(batter.positions(), dtype=np.float64)
        if len(points) > self._max_particles:
            points = points[:: math.ceil(len(points) / self._max_particles)]
        points = points.astype(np.float16)  # viser's default precision: 0.5 mm at 1 m, ample for drops
        if self._particles is None:
            if len(points):
                self._particles = self._server.scene.add_point_cloud(
                    "/batter", points, BATTER_RGB, point_size=float(batter.spacing), point_shape="circle"
                )
            return
        self._particles.visible = bool(len(points))
        current = self._particles.points
        if len(points) and not (current.shape == points.shape and np.array_equal(current, points)):
            self._particles.points = points

    @staticmethod
    def _trim(handles: list) -> None:
        while len(handles) > MAX_LABELS:
            handles.pop(0).remove()
