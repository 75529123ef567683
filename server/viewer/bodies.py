"""The kitchen's pybullet bodies as viser mesh nodes, posed as the physics has them.

Every link with a collision shape is one mesh node (:mod:`server.viewer.geometry`) posed at the link's
inertial frame (m, wxyz): ``/kitchen/<body>`` for a body of one link; else ``/kitchen/<body>/<base>``
in the world and the body's other links as its children, ``/kitchen/<body>/<base>/<link>``, posed
relative to it (viser composes them, so the world poses are the kitchen's, and a body moving as a
whole sends one pose). Static bodies are posed once. A body that joins or leaves the world (the
pancake once formed) gains or loses its nodes at the next :meth:`KitchenBodies.sync`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import viser

from server.viewer.geometry import body_meshes, link_poses
from sim.kitchen import Kitchen
from sim.transforms import conjugate, matrix, multiply

RGB = tuple[int, int, int]

NODE_RGB: dict[str, RGB] = {
    "cup": (232, 232, 238),
    "blade": (176, 182, 192),
    "handle": (84, 58, 40),
}
"""Colours of nodes (by the last part of their name) pybullet holds no visual colour for."""
FIXTURE_RGB: RGB = (150, 150, 150)
"""Colour of any other body without a visual colour (the spatula's stand)."""
POSITION_EPS = 1e-4
"""m; a link that moved less than this since its last sent pose is not resent (a finger flexing a
hair under the palm's acceleration, a cup settling on the counter)."""
ANGLE_EPS = 1e-3
"""rad; likewise for its orientation."""
SPATULA_LINKS = {-1: "blade", 0: "handle"}


@dataclass
class _BodyNodes:
    """The nodes of one pybullet body: its links, their handles and the poses last sent."""

    body: int
    static: bool
    links: list[int]
    handles: list[viser.MeshHandle]
    grids: list[viser.GridHandle]
    parented: bool
    position: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))
    wxyz: np.ndarray = field(default_factory=lambda: np.empty((0, 4)))


def _body_roles(kitchen: Kitchen) -> dict[int, str]:
    """Node names of the kitchen's known bodies by pybullet id (a body absent in this phase is left out)."""
    roles: dict[int, str] = {}
    for role in ("hand", "cup", "spatula", "pancake"):
        part = getattr(kitchen, role, None)
        if part is not None:
            roles[part.body] = role
    scene = getattr(kitchen, "scene", None)
    if scene is not None:
        roles.update({scene.floor: "floor", scene.counter: "counter", scene.griddle: "griddle"})
    return roles


class KitchenBodies:
    """The nodes of a kitchen's bodies in ``scene``."""

    def __init__(self, scene: viser.SceneApi):
        self._scene = scene
        self._client = None
        self._roles: dict[int, str] = {}
        self._bodies: dict[int, _BodyNodes] = {}

    def clear(self) -> None:
        """Remove every body's nodes."""
        for body in list(self._bodies):
            self._remove_body(body)
        self._client, self._roles = None, {}

    def _remove_body(self, body: int) -> None:
        nodes = self._bodies.pop(body)
        for handle in [*reversed(nodes.handles), *nodes.grids]:  # children before the base they hang on
            handle.remove()

    def sync(self, kitchen: Kitchen) -> None:
        """Create nodes for the bodies new in ``kitchen``'s world, remove those of bodies gone from it."""
        c = self._client = kitchen.client
        ids = {c.getBodyUniqueId(i) for i in range(c.getNumBodies())}
        if ids == self._bodies.keys():
            return
        self._roles = _body_roles(kitchen)
        for body in self._bodies.keys() - ids:
            self._remove_body(body)
        for body in sorted(ids - self._bodies.keys()):
            self._add_body(c, body)

    def _add_body(self, client, body: int) -> None:
        """Nodes for ``body`` (kept even when it has nothing to draw, so it is not looked at again)."""
        role = self._roles.get(body, f"body{body}")
        meshes, planes = body_meshes(client, body)
        grids = []
        for plane in planes:
            grids.append(
                self._scene.add_grid(
                    f"/kitchen/{role}",
                    width=2.0,
                    height=2.0,
                    cell_size=0.1,
                    section_size=0.5,
                    position=plane.position,
                )
            )
        static = client.getNumJoints(body) == 0 and client.getDynamicsInfo(body, -1)[0] == 0.0
        links = [m.link for m in meshes]
        # Links hang under the base's node, posed relative to it: when a body moves as a whole (the
        # hand with its fingers still) only the base's pose changes and is sent.
        parented = len(links) > 1 and links[0] == -1
        nodes = _BodyNodes(body, static, links, [], grids, parented)
        position, wxyz = self._node_poses(nodes, *link_poses(client, body, links))
        names = self._node_names(client, role, body, links, parented)
        for mesh, name, p, q in zip(meshes, names, position, wxyz, strict=True):
            rgb = mesh.rgb or NODE_RGB.get(name.rsplit("/", 1)[1], FIXTURE_RGB)
            nodes.handles.append(
                self._scene.add_mesh_simple(
                    name, mesh.vertices, mesh.faces, color=rgb, flat_shading=True, position=p, wxyz=q
                )
            )
        nodes.position, nodes.wxyz = position, wxyz
        self._bodies[body] = nodes

    @staticmethod
    def _node_poses(
        nodes: _BodyNodes, position: np.ndarray, wxyz: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The poses viser takes for the links of ``nodes`` from their world poses (L, 3) m and (L, 4)
        wxyz: the base's in the world, its children's relative to it."""
        if not nodes.parented:
            return position, wxyz
        position, wxyz = position.copy(), wxyz.copy()
        p0, q0 = position[0].copy(), wxyz[0].copy()
        position[1:] = (position[1:] - p0) @ matrix(q0)  # rows: R0^T (p - p0)
        wxyz[1:] = multiply(conjugate(q0), wxyz[1:].T).T  # multiply takes columns of components
        return position, wxyz

    @classmethod
    def _node_names(cls, client, role: str, body: int, links: list[int], parented: bool) -> list[str]:
        """``/kitchen/<role>`` for a body of one link, else ``/kitchen/<role>/<link>`` for each link,
        the base's children under the base's name when ``parented``."""
        base = f"/kitchen/{role}"
        if len(links) == 1:
            return [base]
        names = [f"{base}/{cls._link_name(client, role, body, link)}" for link in links]
        if parented:
            names[1:] = [f"{names[0]}/{name.rsplit('/', 1)[1]}" for name in names[1:]]
        return names

    @staticmethod
    def _link_name(client, role: str, body: int, link: int) -> str:
        if role == "spatula" and link in SPATULA_LINKS:
            return SPATULA_LINKS[link]
        raw = client.getBodyInfo(body)[0] if link < 0 else client.getJointInfo(body, link)[12]
        name = raw.decode(errors="replace").strip("/ ") or f"link{link}"
        return name.replace("/", "_")

    def send_poses(self) -> None:
        """Assign the poses of the moving bodies' links that moved more than the tolerances."""
        for nodes in self._bodies.values():
            if not nodes.static:
                self._send_poses(nodes)

    def _send_poses(self, nodes: _BodyNodes) -> None:
        position, wxyz = self._node_poses(nodes, *link_poses(self._client, nodes.body, nodes.links))
        moved = np.linalg.norm(position - nodes.position, axis=1) > POSITION_EPS
        dot = np.abs(np.einsum("ij,ij->i", wxyz, nodes.wxyz))
        turned = 2.0 * np.arccos(np.clip(dot, 0.0, 1.0)) > ANGLE_EPS
        for i in np.flatnonzero(moved | turned):
            handle = nodes.handles[i]
            handle.position = position[i]
            handle.wxyz = wxyz[i]
            nodes.position[i] = position[i]
            nodes.wxyz[i] = wxyz[i]
