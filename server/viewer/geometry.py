"""Meshes of a pybullet world's bodies, read from its collision shapes, for the viewer.

Each (body, link) becomes one triangle mesh in that link's inertial frame (pybullet reports collision
shape frames relative to it, and the link's world pose as that frame's pose), so the viewer moves a
link with one pose update. Primitives are built here with numpy: box, cylinder and capsule (axis
+z, pybullet's convention), sphere; a mesh shape is the convex hull of the vertices pybullet holds
for it (a mesh created from vertices alone collides as that hull; pybullet gives those vertices in the
inertial frame already, the shape's frame applied). Planes have no mesh (the caller
draws a grid instead). Vertices in m, float32 (V, 3); faces uint32 (F, 3), counter-clockwise seen
from outside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet
from scipy.spatial import ConvexHull

from sim.transforms import matrix, to_wxyz

DEFAULT_RGBA = (1.0, 1.0, 1.0, 1.0)
"""The colour pybullet gives a body created without a visual shape."""
SEGMENTS = 20
"""Facets around a cylinder or capsule."""


@dataclass(frozen=True)
class LinkMesh:
    """The mesh of one link: ``link`` -1 is the base; ``vertices`` (V, 3) m in the link's inertial
    frame; ``faces`` (F, 3); ``rgb`` from the link's pybullet visual colour (None when pybullet's
    default white stands in for a missing visual)."""

    body: int
    link: int
    vertices: np.ndarray
    faces: np.ndarray
    rgb: tuple[int, int, int] | None


@dataclass(frozen=True)
class Plane:
    """An infinite plane shape (the floor): its world position (3,) m and normal (3,)."""

    body: int
    position: np.ndarray
    normal: np.ndarray


def box_mesh(half_extents: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """A box centred on the origin with ``half_extents`` (3,) m: 8 vertices, 12 triangles."""
    hx, hy, hz = half_extents
    corners = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return _hull(corners)


def cylinder_mesh(radius: float, height: float, segments: int = SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """A cylinder of ``radius`` and ``height`` (m) along +z, centred on the origin."""
    ring = _ring(radius, segments)
    top = np.column_stack([ring, np.full(segments, 0.5 * height)])
    bottom = np.column_stack([ring, np.full(segments, -0.5 * height)])
    return _hull(np.concatenate([top, bottom]))


def capsule_mesh(
    radius: float, length: float, segments: int = SEGMENTS, rings: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """A capsule along +z: a cylinder of ``length`` (m, between the caps' centres) and two
    hemispherical caps of ``radius`` (m)."""
    points = []
    for sign in (1.0, -1.0):
        for i in range(rings + 1):
            polar = 0.5 * math.pi * i / rings  # 0 at the equator, pi/2 at the pole
            z = sign * (0.5 * length + radius * math.sin(polar))
            r = radius * math.cos(polar)
            if i == rings:
                points.append([[0.0, 0.0, z]])
            else:
                points.append(np.column_stack([_ring(r, segments), np.full(segments, z)]))
    return _hull(np.concatenate(points))


def sphere_mesh(radius: float, segments: int = SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """A sphere of ``radius`` (m) centred on the origin."""
    return capsule_mesh(radius, 0.0, segments, rings=max(2, segments // 4))


def _ring(radius: float, segments: int) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    return radius * np.column_stack([np.cos(a), np.sin(a)])


def _hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull of ``points`` (n, 3): its vertices and outward-wound triangles."""
    points = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    hull = ConvexHull(points)
    faces = hull.simplices.copy()
    tri = points[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    inward = np.einsum("ij,ij->i", normal, hull.equations[:, :3]) < 0
    faces[inward] = faces[inward][:, ::-1]
    used, faces = np.unique(faces, return_inverse=True)
    return points[used].astype(np.float32), faces.reshape(-1, 3).astype(np.uint32)


def _shape_mesh(
    client, body: int, link: int, index: int, shape: tuple
) -> tuple[np.ndarray, np.ndarray] | None:
    """The mesh of one collision shape in its own frame, or None for a plane or an unknown type."""
    geom, dims = shape[2], shape[3]
    if geom == pybullet.GEOM_BOX:
        return box_mesh((0.5 * dims[0], 0.5 * dims[1], 0.5 * dims[2]))
    if geom == pybullet.GEOM_CYLINDER:
        return cylinder_mesh(dims[1], dims[0])
    if geom == pybullet.GEOM_CAPSULE:
        return capsule_mesh(dims[1], dims[0])
    if geom == pybullet.GEOM_SPHERE:
        return sphere_mesh(dims[0])
    if geom == pybullet.GEOM_MESH:
        count, vertices = client.getMeshData(body, link, collisionShapeIndex=index)
        if count < 4:
            return None
        return _hull(np.asarray(vertices, dtype=np.float64) * np.asarray(dims[:3]))
    return None


def _link_rgb(visuals: list[tuple], link: int) -> tuple[int, int, int] | None:
    for v in visuals:
        if v[1] == link and tuple(v[7]) != DEFAULT_RGBA:
            return tuple(round(255 * c) for c in v[7][:3])
    return None


def body_meshes(client, body: int) -> tuple[list[LinkMesh], list[Plane]]:
    """The meshes of every link of ``body`` (links without a drawable shape are left out) and its
    plane shapes."""
    visuals = list(client.getVisualShapeData(body))
    meshes: list[LinkMesh] = []
    planes: list[Plane] = []
    for link in range(-1, client.getNumJoints(body)):
        parts_v, parts_f, count = [], [], 0
        for index, shape in enumerate(client.getCollisionShapeData(body, link)):
            if shape[2] == pybullet.GEOM_PLANE:
                pos, quat = link_poses(client, body, [link])
                planes.append(Plane(body, pos[0], matrix(quat[0]) @ np.asarray(shape[3], dtype=np.float64)))
                continue
            mesh = _shape_mesh(client, body, link, index, shape)
            if mesh is None:
                continue
            v, f = mesh
            if shape[2] != pybullet.GEOM_MESH:  # pybullet hands out mesh vertices already placed
                v = v @ matrix(to_wxyz(shape[6])).T + np.asarray(shape[5])
            parts_v.append(v.astype(np.float32))
            parts_f.append(f + count)
            count += len(v)
        if parts_v:
            meshes.append(
                LinkMesh(
                    body, link, np.concatenate(parts_v), np.concatenate(parts_f), _link_rgb(visuals, link)
                )
            )
    return meshes, planes


def link_poses(client, body: int, links: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """World poses of the inertial frames of ``links`` of ``body``: positions (L, 3) m, wxyz (L, 4)."""
    pos = np.empty((len(links), 3))
    quat = np.empty((len(links), 4))
    children = [link for link in links if link >= 0]
    states = (
        dict(zip(children, client.getLinkStates(body, children, computeForwardKinematics=1), strict=True))
        if children
        else {}
    )
    for i, link in enumerate(links):
        if link < 0:
            p, q = client.getBasePositionAndOrientation(body)
        else:
            p, q = states[link][0], states[link][1]
        pos[i] = p
        quat[i] = (q[3], q[0], q[1], q[2])
    return pos, quat
