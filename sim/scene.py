"""The static kitchen in its own pybullet world: floor, counter and the bounded griddle.

Each :class:`Scene` owns one DIRECT physics client (``BulletClient``), so any number of kitchens can
live in one process. The griddle's top surface is the world origin's plane: z = 0, centred on the
origin; it stands on the counter, so anything that leaves it ends below its top.

Solver settings (see :class:`sim.config.SolverConfig`): the fixed step is ``PHYSICS_DT`` = 1/240 s with
no substeps; 30 sequential-impulse iterations keep the hand-tool-griddle contact chain stiff;
deterministic overlapping pairs make the same command stream give the same episode; a 2 mm contact
breaking threshold suits the 0.8 mm blade edge; split impulse removes penetration without adding
energy (a pancake resting on a blade does not jitter).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import pybullet
from pybullet_utils.bullet_client import BulletClient

from sim.config import PHYSICS_DT, SceneConfig, SolverConfig


def make_client(solver: SolverConfig) -> BulletClient:
    """A fresh DIRECT pybullet world with the kitchen's solver settings and gravity along -z."""
    client = BulletClient(connection_mode=pybullet.DIRECT)
    client.resetSimulation()
    client.setPhysicsEngineParameter(
        fixedTimeStep=PHYSICS_DT,
        numSubSteps=0,
        numSolverIterations=solver.solver_iterations,
        erp=solver.erp,
        contactERP=solver.contact_erp,
        frictionERP=solver.friction_erp,
        useSplitImpulse=1,
        splitImpulsePenetrationThreshold=solver.split_impulse_penetration_threshold,
        contactBreakingThreshold=solver.contact_breaking_threshold,
        deterministicOverlappingPairs=1,
        enableConeFriction=1,
    )
    client.setGravity(0.0, 0.0, -solver.gravity)
    # BulletClient builds a partial on every attribute access; bind the per-step calls once.
    for name in _HOT_CALLS:
        setattr(client, name, functools.partial(getattr(pybullet, name), physicsClientId=client._client))
    return client


_HOT_CALLS = (
    "stepSimulation",
    "getBasePositionAndOrientation",
    "getBaseVelocity",
    "applyExternalForce",
    "applyExternalTorque",
    "getJointState",
    "getJointStates",
    "setJointMotorControl2",
    "setJointMotorControlArray",
    "getContactPoints",
    "getAABB",
    "getLinkState",
    "getConstraintState",
    "multiplyTransforms",
    "invertTransform",
)


class BaseState(NamedTuple):
    """A body's base as pybullet reports it, world frame, plain floats: ``pos`` (3,) m (the centre of
    mass), ``xyzw`` (4,) pybullet's orientation, ``quat`` (4,) the same wxyz, ``lin`` (3,) m/s and
    ``ang`` (3,) rad/s."""

    pos: tuple[float, float, float]
    xyzw: tuple[float, float, float, float]
    quat: tuple[float, float, float, float]
    lin: tuple[float, float, float]
    ang: tuple[float, float, float]


class BaseStates:
    """Base states of a world's bodies, each queried from pybullet at most once between two
    :meth:`clear` calls. The kitchen clears after every physics step and when a ``step`` or ``end``
    call begins (a caller may have moved a body in between); the controller, the grasp, the sensors
    and the state then share one reading instead of querying a body several times a step."""

    def __init__(self, client: BulletClient):
        self._client = client
        self._read: dict[int, BaseState] = {}

    def __getitem__(self, body: int) -> BaseState:
        state = self._read.get(body)
        if state is None:
            c = self._client
            pos, xyzw = c.getBasePositionAndOrientation(body)
            lin, ang = c.getBaseVelocity(body)
            state = BaseState(pos, xyzw, (xyzw[3], xyzw[0], xyzw[1], xyzw[2]), lin, ang)
            self._read[body] = state
        return state

    def clear(self) -> None:
        """Forget every reading (the world has moved)."""
        self._read.clear()


@dataclass(frozen=True)
class SceneBodies:
    """pybullet body ids of the static scene."""

    floor: int
    counter: int
    griddle: int


def build_static_scene(client: BulletClient, cfg: SceneConfig) -> SceneBodies:
    """Create the floor plane, the counter and the griddle (all static, mass 0)."""
    floor_shape = client.createCollisionShape(pybullet.GEOM_PLANE)
    floor = client.createMultiBody(0.0, floor_shape, -1, (0.0, 0.0, cfg.floor_z))
    cx, cy = cfg.counter_size
    counter_top = cfg.counter_top_z
    counter_shape = client.createCollisionShape(
        pybullet.GEOM_BOX, halfExtents=(0.5 * cx, 0.5 * cy, 0.5 * cfg.counter_thickness)
    )
    counter_visual = client.createVisualShape(
        pybullet.GEOM_BOX,
        halfExtents=(0.5 * cx, 0.5 * cy, 0.5 * cfg.counter_thickness),
        rgbaColor=(0.7, 0.6, 0.45, 1.0),
    )
    counter = client.createMultiBody(
        0.0, counter_shape, counter_visual, (0.0, 0.0, counter_top - 0.5 * cfg.counter_thickness)
    )
    gx, gy = cfg.griddle_size
    half = (0.5 * gx, 0.5 * gy, 0.5 * cfg.griddle_thickness)
    griddle_shape = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
    griddle_visual = client.createVisualShape(
        pybullet.GEOM_BOX, halfExtents=half, rgbaColor=(0.2, 0.2, 0.22, 1)
    )
    griddle = client.createMultiBody(0.0, griddle_shape, griddle_visual, (0.0, 0.0, -half[2]))
    client.changeDynamics(counter, -1, lateralFriction=cfg.counter_friction)
    client.changeDynamics(griddle, -1, lateralFriction=cfg.griddle_friction)
    client.changeDynamics(floor, -1, lateralFriction=cfg.counter_friction)
    return SceneBodies(floor=floor, counter=counter, griddle=griddle)


def on_griddle_xy(cfg: SceneConfig, x: float, y: float, margin: float = 0.0) -> bool:
    """True when the point (x, y) (m) lies over the griddle top, shrunk by ``margin`` (m)."""
    return abs(x) <= 0.5 * cfg.griddle_size[0] - margin and abs(y) <= 0.5 * cfg.griddle_size[1] - margin
