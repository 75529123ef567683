"""Procedural URDF of an anthropomorphic four-finger hand (palm, three fingers, opposed thumb).

Modelled loosely on the DLR/HIT four-finger hand the paper used: three fingers with three flexion
joints each and a thumb with an abduction (opposition) joint and two flexion joints.

Hand frame (the URDF base link, the palm): origin at the palm centre, +x from wrist to fingertips,
+y towards the thumb, +z out of the back of the hand; the palm faces -z and the fingers curl
towards -z. Finger links are capsules, the palm a box. Lengths in m, masses in kg.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from pathlib import Path

from sim.config import HandConfig

FINGERS = ("index", "middle", "ring")
FINGER_JOINTS = ("mcp", "pip", "dip")
THUMB_JOINTS = ("thumb_abd", "thumb_mcp", "thumb_ip")


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (m * (sy**2 + sz**2) / 12.0, m * (sx**2 + sz**2) / 12.0, m * (sx**2 + sy**2) / 12.0)


def _rod_inertia(m: float, length: float, r: float) -> tuple[float, float, float]:
    """Solid cylinder along x: (ixx, iyy, izz)."""
    axial = 0.5 * m * r * r
    transverse = m * (3 * r * r + length * length) / 12.0
    return (axial, transverse, transverse)


def _inertial(m: float, xyz: tuple[float, float, float], inertia: tuple[float, float, float]) -> str:
    ixx, iyy, izz = inertia
    return (
        f'<inertial><origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}"/><mass value="{m:.6f}"/>'
        f'<inertia ixx="{ixx:.3e}" iyy="{iyy:.3e}" izz="{izz:.3e}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def _capsule_link(name: str, length: float, radius: float, mass: float) -> str:
    """A link whose capsule runs from its origin along +x for ``length``."""
    cyl = max(length - 2.0 * radius, 1e-3)
    geom = f'<geometry><capsule radius="{radius:.5f}" length="{cyl:.5f}"/></geometry>'
    origin = f'<origin xyz="{0.5 * length:.5f} 0 0" rpy="0 {math.pi / 2:.6f} 0"/>'
    return (
        f'<link name="{name}">{_inertial(mass, (0.5 * length, 0, 0), _rod_inertia(mass, length, radius))}'
        f'<visual>{origin}{geom}<material name="skin"/></visual>'
        f"<collision>{origin}{geom}</collision></link>"
    )


def _joint(
    name: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    axis: tuple[float, float, float],
    lower: float,
    upper: float,
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> str:
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz[0]:.5f} {xyz[1]:.5f} {xyz[2]:.5f}" rpy="{rpy[0]:.6f} {rpy[1]:.6f} {rpy[2]:.6f}"/>'
        f'<axis xyz="{axis[0]:.6f} {axis[1]:.6f} {axis[2]:.6f}"/>'
        f'<limit lower="{lower:.4f}" upper="{upper:.4f}" effort="10" velocity="20"/>'
        f'<dynamics damping="0.01" friction="0.0"/></joint>'
    )


def hand_urdf(cfg: HandConfig) -> str:
    """The URDF text of the hand described by ``cfg``.

    Joint order (pybullet joint indices): for each of index, middle, ring the mcp, pip and dip
    flexion joints (0..8), then thumb abduction, thumb mcp and thumb ip (9..11).
    """
    px, py, pz = cfg.palm_size
    r = cfg.finger_radius
    parts = ['<?xml version="1.0"?>', '<robot name="four_finger_hand">']
    parts.append('<material name="skin"><color rgba="0.85 0.75 0.65 1"/></material>')
    palm_inertia = tuple(cfg.palm_inertia_scale * i for i in _box_inertia(cfg.palm_mass, px, py, pz))
    palm_geom = f'<geometry><box size="{px:.5f} {py:.5f} {pz:.5f}"/></geometry>'
    parts.append(
        f'<link name="palm">{_inertial(cfg.palm_mass, (0, 0, 0), palm_inertia)}'
        f'<visual><origin xyz="0 0 0"/>{palm_geom}<material name="skin"/></visual>'
        f'<collision><origin xyz="0 0 0"/>{palm_geom}</collision></link>'
    )
    upper = cfg.finger_close_angle + 0.25
    for i, finger in enumerate(FINGERS):
        y = cfg.finger_spacing * (1 - i)  # index nearest the thumb (+y)
        parent = "palm"
        origin = (0.5 * px, y, -0.25 * pz)
        for j, (joint, length) in enumerate(zip(FINGER_JOINTS, cfg.finger_lengths, strict=True)):
            link = f"{finger}_{j}"
            parts.append(_capsule_link(link, length, r, cfg.link_mass))
            parts.append(_joint(f"{finger}_{joint}", parent, link, origin, (0, 1, 0), -0.1, upper))
            parent, origin = link, (length, 0.0, 0.0)
    # Thumb: root on the palm's thumb side near the wrist, resting 45 deg forward of sideways.
    yaw = math.radians(45.0)
    root = (-0.15 * px, 0.5 * py, -0.3 * pz)
    # Abduction about the palm's -x (rotates the thumb from beside the palm to under it), expressed
    # in the thumb's yawed frame.
    abd_axis = (-math.cos(yaw), math.sin(yaw), 0.0)
    parts.append(_capsule_link("thumb_0", cfg.thumb_lengths[0], r, cfg.link_mass))
    parts.append(
        _joint(
            "thumb_abd", "palm", "thumb_0", root, abd_axis, -0.1, cfg.thumb_close_abduction + 0.3, (0, 0, yaw)
        )
    )
    parts.append(_capsule_link("thumb_1", cfg.thumb_lengths[1], r, cfg.link_mass))
    parts.append(
        _joint(
            "thumb_mcp",
            "thumb_0",
            "thumb_1",
            (cfg.thumb_lengths[0], 0, 0),
            (0, 1, 0),
            -0.1,
            cfg.thumb_close_flexion + 0.4,
        )
    )
    parts.append(_capsule_link("thumb_2", 0.6 * cfg.thumb_lengths[1], r, cfg.link_mass))
    parts.append(
        _joint(
            "thumb_ip",
            "thumb_1",
            "thumb_2",
            (cfg.thumb_lengths[1], 0, 0),
            (0, 1, 0),
            -0.1,
            cfg.thumb_close_flexion + 0.4,
        )
    )
    parts.append("</robot>")
    return "\n".join(parts)


def write_hand_urdf(cfg: HandConfig, directory: Path | None = None) -> Path:
    """Write the hand's URDF to ``directory`` (a per-user temp folder by default) and return its path.

    The file name carries a hash of the text, so equal configs share one file and a write is atomic.
    """
    text = hand_urdf(cfg)
    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    directory = Path(directory) if directory is not None else Path(tempfile.gettempdir()) / "pancake_kitchen"
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"hand_{digest}.urdf"
    if not path.exists():
        fd, tmp = tempfile.mkstemp(dir=directory, suffix=".urdf.tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    return path
