"""The kitchen: one pybullet world with the hand, griddle, cup (with SPH batter), spatula and pancake.

``Kitchen(config).reset(seed)`` builds a fresh world and returns its :class:`KitchenState`;
``step(command)`` applies one :class:`Command` (a target hand pose and grip, what every input device
produces) for ``config.steps_per_command`` physics steps of 1/240 s and returns a :class:`StepResult`
(the new state, this step's events, whether the episode is over). The same config, seed and command
stream give the same episode, step for step.

Within one command the target is interpolated from the previous command (linear in position,
slerp in orientation), so 60 Hz commands drive a smooth 240 Hz reference; the wrist PID
(:mod:`sim.controller`) pushes the palm towards it every physics step.

Bad input (see :meth:`Kitchen.step`): a non-finite pose or a zero quaternion raises ``ValueError``; a
target outside the workspace is clamped into it (with a ``target_clamped`` event when clamping starts);
a grip outside [0, 1] is clamped (``GripPolicy.CLAMP``, the default) or raises (``GripPolicy.ERROR``).
A body whose state turns non-finite or absurd ends the episode as aborted, with a ``physics_error``
event that names the body.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pybullet

from sim.config import PHYSICS_DT, GripPolicy, KitchenConfig, PhaseSelect
from sim.controller import WristController
from sim.cooking import SettleClock, footprint, pancake_shape
from sim.cup import Cup
from sim.episode import Event, EventKind, HeldObject, PhaseResult
from sim.events import EventDetector, Sensors, frame_index_at
from sim.grasp import GraspAssist, GraspObject
from sim.hand import Hand
from sim.pancake import Pancake, PancakeShape
from sim.scene import BaseState, BaseStates, build_static_scene, make_client, on_griddle_xy
from sim.spatula import HANDLE_LINK, Spatula, blade_edge_local
from sim.transforms import (
    IDENTITY_WXYZ,
    Slerp,
    conjugate,
    from_axis_angle,
    norm,
    normalize,
    rotate,
    rotvec_between,
)

MAX_SPEED = 50.0
"""m/s; a body moving faster than this has blown up."""
MAX_DISTANCE = 20.0
"""m from the origin; a body farther than this has blown up."""
COLLISION_MARGIN = 0.0002
"""m, collision margin of the griddle, blade and pancake (pybullet's default 1 mm would float the blade)."""


@dataclass(frozen=True)
class Command:
    """A target for the hand: palm ``position`` (3,) m and ``quat`` (4,) wxyz in the world frame, the
    ``grip`` in [0, 1] (0 open, 1 closed) and optional per-finger closure ``fingers`` (4,) in [0, 1]
    (index, middle, ring, thumb) that replaces the grip for the fingers when given."""

    position: Sequence[float]
    quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0)
    grip: float = 0.0
    fingers: Sequence[float] | None = None

    def to_dict(self) -> dict:
        """JSON form (the command file format of ``pancake play``)."""
        out = {"position": [float(v) for v in self.position], "quat": [float(v) for v in self.quat]}
        out["grip"] = float(self.grip)
        if self.fingers is not None:
            out["fingers"] = [float(v) for v in self.fingers]
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Command:
        """Inverse of :meth:`to_dict`; missing ``quat``/``grip`` take the defaults."""
        if "position" not in data:
            raise ValueError(f"command {data!r} lacks 'position'")
        return cls(
            position=tuple(data["position"]),
            quat=tuple(data.get("quat", (1.0, 0.0, 0.0, 0.0))),
            grip=data.get("grip", 0.0),
            fingers=None if data.get("fingers") is None else tuple(data["fingers"]),
        )


@dataclass(frozen=True)
class KitchenState:
    """The physical state after a step (world frame, SI, quaternions wxyz).

    ``frame_index`` is the 60 Hz frame of ``t``; ``cup_load`` (N) is the upward force the grasp carries
    when the cup is held (its measured weight), else 0; ``blade_bend`` (rad) is the hinge's bend
    upwards from rest. Pancake fields hold the origin/identity when ``pancake_present`` is False.
    """

    t: float
    frame_index: int
    hand_pos: np.ndarray
    hand_quat: np.ndarray
    hand_lin_vel: np.ndarray
    hand_ang_vel: np.ndarray
    target_pos: np.ndarray
    target_quat: np.ndarray
    grip: float
    fingers: np.ndarray
    held: HeldObject
    cup_pos: np.ndarray
    cup_quat: np.ndarray
    cup_load: float
    spatula_pos: np.ndarray
    spatula_quat: np.ndarray
    blade_pitch: float
    blade_bend: float
    pancake_present: bool
    pancake_pos: np.ndarray
    pancake_quat: np.ndarray
    pancake_up_z: float
    pancake_speed: float
    pancake_touches_griddle: bool
    pancake_on_griddle_xy: bool
    fluid_in_cup: int = 0
    fluid_on_griddle: int = 0
    fluid_spilled: int = 0
    fluid_total: int = 0
    aborted: bool = False
    abort_reason: str = ""


@dataclass(frozen=True)
class StepResult:
    """What one :meth:`Kitchen.step` returns: the new state, its events and whether the episode ended."""

    state: KitchenState
    events: tuple[Event, ...] = ()
    done: bool = False


@dataclass
class _Target:
    pos: np.ndarray
    quat: np.ndarray
    grip: float
    fingers: np.ndarray
    clamped: bool = False


@dataclass
class _Counts:
    in_cup: int = 0
    on_griddle: int = 0
    spilled: int = 0
    in_flight: int = 0
    total: int = 0
    poured: int = 0
    griddle_speed: float = 0.0


@dataclass
class _Episode:
    events: list[Event] = field(default_factory=list)
    aborted: bool = False
    abort_reason: str = ""
    done: bool = False


def validate_command(
    cmd: Command, policy: GripPolicy
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray | None]:
    """Check ``cmd`` and return (position (3,), unit quat (4,), grip, fingers (4,) | None).

    Raises ``ValueError`` for a wrong shape, a non-finite value or a quaternion of (near) zero
    length; a grip or finger value outside [0, 1] is clamped or raises, as ``policy`` says.
    """
    pos = np.asarray(cmd.position, dtype=np.float64)
    quat = np.asarray(cmd.quat, dtype=np.float64)
    if pos.shape != (3,):
        raise ValueError(f"command position must be 3 numbers (m), got {cmd.position!r}")
    if quat.shape != (4,):
        raise ValueError(f"command quat must be 4 numbers (w, x, y, z), got {cmd.quat!r}")
    # (math.isfinite on plain floats: np.isfinite costs more than the rest of the check on 3 numbers.)
    if not all(map(math.isfinite, pos.tolist())):
        raise ValueError(f"command position {pos.tolist()} is not finite; send a finite target in m")
    if not all(map(math.isfinite, quat.tolist())):
        raise ValueError(f"command quat {quat.tolist()} is not finite")
    if float(np.linalg.norm(quat)) < 1e-6:
        raise ValueError(f"command quat {quat.tolist()} has zero length; send a unit quaternion (w, x, y, z)")
    quat = normalize(quat)
    grip = cmd.grip
    if isinstance(grip, bool) or not isinstance(grip, (int, float, np.floating, np.integer)):
        raise ValueError(f"command grip must be a number in [0, 1], got {grip!r}")
    grip = float(grip)
    if not math.isfinite(grip):
        raise ValueError(f"command grip {grip} is not finite")
    fingers = None
    if cmd.fingers is not None:
        fingers = np.asarray(cmd.fingers, dtype=np.float64)
        if fingers.shape != (4,) or not all(map(math.isfinite, fingers.tolist())):
            raise ValueError(f"command fingers must be 4 finite numbers in [0, 1], got {cmd.fingers!r}")
    values = [grip] + ([] if fingers is None else fingers.tolist())
    if any(v < 0.0 or v > 1.0 for v in values):
        if policy is GripPolicy.ERROR:
            raise ValueError(f"command grip/fingers {values} outside [0, 1]")
        grip = min(1.0, max(0.0, grip))
        if fingers is not None:
            fingers = np.clip(fingers, 0.0, 1.0)
    return pos, quat, grip, fingers


class Kitchen:
    """One kitchen episode at a time in its own pybullet DIRECT world (see the module docstring)."""

    def __init__(self, config: KitchenConfig | None = None):
        self.config = config if config is not None else KitchenConfig()
        self.client = None
        self.seed: int | None = None
        self._state: KitchenState | None = None

    # --- life cycle ------------------------------------------------------------------------------

    def reset(self, seed: int = 0) -> KitchenState:
        """Build a fresh world for ``seed`` and return its initial state (t = 0, frame 0)."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        self.close()
        cfg = self.config
        self.seed = int(seed)
        rng = np.random.default_rng(self.seed)
        jitter = cfg.randomize_start
        self.client = make_client(cfg.solver)
        c = self.client
        self._bases = BaseStates(c)
        self._workspace = (np.array(cfg.scene.workspace_lo), np.array(cfg.scene.workspace_hi))
        self.scene = build_static_scene(c, cfg.scene)
        c.changeDynamics(self.scene.griddle, -1, collisionMargin=COLLISION_MARGIN)
        hand_start = np.array(cfg.hand_start) + rng.uniform(-jitter, jitter, 3) * np.array([1, 1, 0.5])
        self.hand = Hand(c, cfg.hand, hand_start, cfg.hand_start_quat)
        self.controller = WristController(
            cfg.controller, self.hand.mass, self.hand.inertia, cfg.solver.gravity
        )
        self.cup = Cup(c, cfg.cup, cfg.scene.counter_top_z)
        sp = cfg.spatula
        self._stand = self._spatula_stand()
        self.spatula = Spatula(c, sp, margin=COLLISION_MARGIN)
        self.pancake: Pancake | None = None
        self._pancake_formed_at: float | None = None
        if cfg.phase is PhaseSelect.FLIP:
            pc = cfg.pancake
            xy = np.array(pc.position) + rng.uniform(-jitter, jitter, 2) * 0.5
            shape = PancakeShape(
                0.5 * pc.diameter[0], 0.5 * pc.diameter[1], pc.thickness, cfg.cooking.rim_width
            )
            self._make_pancake(shape, (float(xy[0]), float(xy[1])), pc.yaw)
        self.grasp = GraspAssist(
            c,
            cfg.grasp,
            self.hand,
            [
                GraspObject(HeldObject.CUP, self.cup.body, self.cup.links),
                GraspObject(HeldObject.SPATULA, self.spatula.body, self.spatula.links, link=HANDLE_LINK),
            ],
            self._bases,
        )
        self.detector = EventDetector(cfg.events)
        self.settle = SettleClock(cfg.cooking)
        self.batter = None
        self._counts = _Counts()
        if cfg.uses_fluid:
            from sim.batter import Batter  # taichi is only needed when the episode pours

            self.batter = Batter(cfg, self.cup)
            self._counts = self._fluid_counts()
        self._step_index = 0
        self._t = 0.0
        hand = self._bases[self.hand.body]
        self._target = _Target(np.array(hand.pos), np.array(hand.quat), 0.0, np.zeros(4))
        self._episode = _Episode()
        self._fluid_wrench = (np.zeros(3), np.zeros(3))
        self._last_sensors = Sensors(t=0.0)
        start = self.detector.event(EventKind.EPISODE_STARTED, 0.0, seed=self.seed, phase=cfg.phase.value)
        self._episode.events.append(start)
        self._state = self._read_state()
        return self._state

    def _spatula_stand(self) -> int:
        """A static block under the spatula's handle, so it waits level beside the griddle."""
        sp = self.config.spatula
        top = sp.position[2] - 0.5 * sp.handle_size[2]
        bottom = self.config.scene.counter_top_z
        # Under the handle's front half only (the spatula's centre of mass is there), narrower than
        # the handle, so fingers closing round the handle's back never squeeze the stand.
        half = (0.22 * sp.handle_size[0], 0.4 * sp.handle_size[1], 0.5 * (top - bottom))
        if half[2] <= 0:
            raise ValueError(f"spatula.position z {sp.position[2]} must put the handle above the counter")
        shape = self.client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        centre = rotate(from_axis_angle((0, 0, 1), sp.yaw), (0.22 * sp.handle_size[0], 0, 0))
        pos = (sp.position[0] + centre[0], sp.position[1] + centre[1], bottom + half[2])
        orn = self.client.getQuaternionFromEuler((0, 0, sp.yaw))
        body = self.client.createMultiBody(0.0, shape, -1, pos, orn)
        self.client.changeDynamics(body, -1, lateralFriction=0.8)
        return body

    def _make_pancake(self, shape: PancakeShape, xy: tuple[float, float], yaw: float) -> None:
        ck = self.config.cooking
        self.pancake = Pancake(
            self.client, shape, ck.pancake_density, ck.pancake_friction, (xy[0], xy[1], 0.0), yaw
        )
        self.client.changeDynamics(self.pancake.body, -1, collisionMargin=COLLISION_MARGIN)

    def close(self) -> None:
        """Disconnect the physics world (the kitchen can be reset again)."""
        if self.client is not None:
            self.client.disconnect()
            self.client = None
        if getattr(self, "batter", None) is not None:
            self.batter.close()
            self.batter = None

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # the interpreter may be shutting down
            self.close()

    @property
    def state(self) -> KitchenState:
        """The latest state (after reset or the last step)."""
        if self._state is None:
            raise RuntimeError("call Kitchen.reset(seed) before using the kitchen")
        return self._state

    @property
    def events(self) -> list[Event]:
        """Every event of the episode so far, in order."""
        return list(self._episode.events)

    @property
    def done(self) -> bool:
        """True once the episode is over (time up, aborted or ended)."""
        return self._episode.done

    @property
    def t(self) -> float:
        """Simulated time since reset (s)."""
        return self._t

    # --- stepping --------------------------------------------------------------------------------

    def step(self, command: Command) -> StepResult:
        """Apply ``command`` for ``steps_per_command`` physics steps; see the module docstring for bad input."""
        if self._state is None:
            raise RuntimeError("call Kitchen.reset(seed) before Kitchen.step")
        if self._episode.done:
            raise RuntimeError("the episode is over (done); call reset(seed) to start another")
        cfg = self.config
        pos, quat, grip, fingers = validate_command(command, cfg.grip_policy)
        self._bases.clear()  # the caller may have moved a body since the last step
        events: list[Event] = []
        clamped = pos.clip(*self._workspace)
        is_clamped = bool((clamped != pos).any())
        if is_clamped and not self._target.clamped:
            events.append(
                self.detector.event(
                    EventKind.TARGET_CLAMPED, self._t, requested=pos.tolist(), clamped=clamped.tolist()
                )
            )
        finger_values = fingers if fingers is not None else np.full(4, grip)
        prev = self._target
        if float(np.dot(prev.quat, quat)) < 0:
            quat = -quat
        self._target = _Target(clamped, quat, grip, finger_values, is_clamped)
        n = cfg.steps_per_command
        span = n * PHYSICS_DT
        delta = clamped - prev.pos
        v_ff = (delta / span).tolist()
        w_ff = [w / span for w in rotvec_between(quat, prev.quat)]
        arc = Slerp(prev.quat, quat)
        start, delta = prev.pos.tolist(), delta.tolist()  # floats: numpy on 3-vectors costs more
        self.hand.set_fingers(finger_values)
        for i in range(n):
            s = (i + 1) / n
            ref_p = [p + s * d for p, d in zip(start, delta, strict=True)]
            events.extend(self._physics_step(ref_p, arc(s), v_ff, w_ff, grip))
        # Checked once per command: a blow-up cannot raise a debounced event within one command.
        reason = self._blow_up()
        if reason:
            self._abort(reason, events)
        if not self._episode.done:
            events.extend(self._command_step())
        if not self._episode.done and self._t >= cfg.max_time - 1e-9:
            self._episode.done = True
        if self._episode.done:
            events.append(
                self.detector.event(
                    EventKind.EPISODE_ENDED,
                    self._t,
                    aborted=self._episode.aborted,
                    reason=self._episode.abort_reason,
                )
            )
        self._episode.events.extend(events)
        self._step_index += 1
        self._state = self._read_state()
        return StepResult(self._state, tuple(events), self._episode.done)

    def run(self, commands: Iterable[Command]) -> list[StepResult]:
        """Step through ``commands`` (stopping early when the episode ends); returns every result."""
        out = []
        for cmd in commands:
            out.append(self.step(cmd))
            if out[-1].done:
                break
        return out

    def hold(self, seconds: float, command: Command | None = None) -> list[StepResult]:
        """Repeat ``command`` (default: the current target) for ``seconds`` of simulated time."""
        if command is None:
            tg = self._target
            command = Command(tg.pos.copy(), tg.quat.copy(), tg.grip, tg.fingers.copy())
        n = round(seconds / self.config.command_dt)
        return self.run([command] * n)

    def _physics_step(
        self,
        ref_p: Sequence[float],
        ref_q: Sequence[float],
        v_ff: Sequence[float],
        w_ff: Sequence[float],
        grip: float,
    ) -> list[Event]:
        """One 1/240 s step towards the reference pose ``ref_p`` (3,) m / ``ref_q`` (4,) wxyz moving at
        ``v_ff`` (3,) m/s / ``w_ff`` (3,) rad/s; returns its events."""
        c = self.client
        hand = self._bases[self.hand.body]  # as the last step left it
        force, torque = self.controller.compute(
            hand.pos, hand.quat, hand.lin, hand.ang, ref_p, ref_q, v_ff, w_ff, PHYSICS_DT
        )
        self.hand.apply_wrench(force, torque, hand.pos)
        self.spatula.apply_hinge_spring()
        if self.batter is not None:
            f, tq = self._fluid_wrench
            origin = self.cup.pose()[0]
            if np.all(np.isfinite(f)) and np.all(np.isfinite(tq)):
                c.applyExternalForce(self.cup.body, -1, f.tolist(), origin.tolist(), pybullet.WORLD_FRAME)
                c.applyExternalTorque(self.cup.body, -1, tq.tolist(), pybullet.WORLD_FRAME)
        c.stepSimulation()
        self._bases.clear()
        self._t += PHYSICS_DT
        events: list[Event] = []
        for change in self.grasp.update(grip):
            events.extend(self._grasp_event(change))
        for kind in self.detector.pending_releases():
            body = self.cup.body if kind is HeldObject.CUP else self.spatula.body
            vz = self._bases[body].lin[2]
            ev = self.detector.check_dropped(kind, self._t, vz, self.grasp.held is kind)
            if ev is not None:
                events.append(ev)
        sensors = self._sensors()
        events.extend(self.detector.update(sensors))
        for ev in events:
            if ev.kind is EventKind.POUR_STOPPED:
                self.settle.pour_stopped(ev.t)
            elif ev.kind is EventKind.POUR_STARTED:
                self.settle.pour_started()
        return events

    def _grasp_event(self, change) -> list[Event]:
        t = self._t
        kinds = {
            (HeldObject.CUP, True): EventKind.CUP_GRASPED,
            (HeldObject.CUP, False): EventKind.CUP_RELEASED,
            (HeldObject.SPATULA, True): EventKind.SPATULA_GRASPED,
            (HeldObject.SPATULA, False): EventKind.SPATULA_RELEASED,
        }
        kind = kinds[(change.kind, change.attached)]
        if change.attached:
            return [self.detector.event(kind, t, links=change.links)]
        body = self.cup.body if change.kind is HeldObject.CUP else self.spatula.body
        z = self._bases[body].pos[2]
        self.detector.released(change.kind, t, z)
        return [self.detector.event(kind, t, reason=change.reason.value, load=change.load)]

    def _command_step(self) -> list[Event]:
        """Once per command: fluid bookkeeping and cooking."""
        events: list[Event] = []
        if self.batter is None:
            return events
        try:
            self._fluid_wrench = self.batter.step(self.config.command_dt)
        except Exception as exc:  # fluid.NonFiniteStateError, or a solver failure
            self._abort(f"batter: {exc}", events)
            return events
        self._counts = self._fluid_counts()
        k = self._counts
        if self.pancake is None and self.settle.ready(
            self._t, k.griddle_speed, k.on_griddle, k.in_flight, k.in_cup
        ):
            events.append(self._cook())
        return events

    def _cook(self) -> Event:
        """Turn the batter on the griddle into a pancake; returns the PANCAKE_FORMED event."""
        ck = self.config.cooking
        pts = self.batter.griddle_positions()
        fp = footprint(pts, self.batter.particle_volume, self.batter.spacing, ck)
        shape = pancake_shape(fp, ck, ck.rim_width)
        removed = self.batter.remove_griddle()
        self._make_pancake(shape, fp.centre, fp.yaw)
        self._pancake_formed_at = self._t
        self._counts = self._fluid_counts()
        gx, gy = self.config.scene.griddle_size
        # Does the ellipse reach past the griddle's edge? (its bounding extents along x and y)
        ca, sa = math.cos(fp.yaw), math.sin(fp.yaw)
        ex = math.hypot(fp.a * ca, fp.b * sa)
        ey = math.hypot(fp.a * sa, fp.b * ca)
        over_edge = abs(fp.centre[0]) + ex > 0.5 * gx or abs(fp.centre[1]) + ey > 0.5 * gy
        return self.detector.event(
            EventKind.PANCAKE_FORMED,
            self._t,
            diameter=shape.diameter,
            a=shape.a,
            b=shape.b,
            thickness=shape.thickness,
            blobs=fp.blobs,
            particles=fp.particles,
            removed=removed,
            volume=fp.volume,
            over_edge=bool(over_edge),
            centre=list(fp.centre),
        )

    def _fluid_counts(self) -> _Counts:
        b = self.batter
        in_cup, on_griddle, spilled, in_flight, speed = b.counts()
        total = b.initial_particles
        return _Counts(
            in_cup=in_cup,
            on_griddle=on_griddle + b.cooked,
            spilled=spilled,
            in_flight=in_flight,
            total=total,
            poured=total - in_cup,
            griddle_speed=speed,
        )

    def _blow_up(self) -> str:
        """A reason string when a body's state is non-finite or absurd, else ''."""
        bodies = [("hand", self.hand.body), ("cup", self.cup.body), ("spatula", self.spatula.body)]
        if self.pancake is not None:
            bodies.append(("pancake", self.pancake.body))
        for name, body in bodies:
            p, q, _, v, w = self._bases[body]
            if not all(map(math.isfinite, (*p, *q, *v, *w))):
                return f"{name} state is not finite"
            if (
                math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) > MAX_DISTANCE
                or math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) > MAX_SPEED
            ):
                return f"{name} left the kitchen (|p| {math.dist(p, (0, 0, 0)):.3g} m, |v| {math.hypot(*v):.3g} m/s)"
        return ""

    def _abort(self, reason: str, events: list[Event]) -> None:
        self._episode.aborted = True
        self._episode.abort_reason = reason
        self._episode.done = True
        events.append(self.detector.event(EventKind.PHYSICS_ERROR, self._t, reason=reason))

    def _sensors(self) -> Sensors:
        c = self.client
        s = Sensors(t=self._t)
        g = self.scene.griddle
        sp = self.spatula.body
        s.spatula_on_griddle = bool(c.getContactPoints(bodyA=sp, bodyB=g))
        k = self._counts
        s.fluid_in_cup, s.fluid_on_griddle, s.fluid_spilled = k.in_cup, k.on_griddle, k.spilled
        pk = self.pancake
        if pk is None:
            return s
        s.pancake_present = True
        base = self._bases[pk.body]
        pts = c.getContactPoints(bodyA=sp, bodyB=pk.body)
        s.spatula_touches_pancake = bool(pts)
        s.blade_under_pancake = self._blade_under(pts, base)
        aabb = c.getAABB(pk.body)
        s.pancake_bottom_z = float(aabb[0][2])
        com = base.pos
        s.pancake_com_z = float(com[2])
        s.pancake_on_griddle_xy = on_griddle_xy(self.config.scene, com[0], com[1])
        s.pancake_touches_griddle = bool(c.getContactPoints(bodyA=pk.body, bodyB=g))
        s.pancake_up_z = float(pk.up(base)[2])
        s.pancake_speed = norm(np.array(base.lin))
        self._last_sensors = s
        return s

    def _blade_under(self, pts: Sequence[tuple], pancake: BaseState) -> bool:
        """Whether the blade is under the pancake: one of the spatula-pancake contact points ``pts``
        has the blade below the pancake (the normal on it points down) and the blade's edge lies inside
        the pancake's footprint. ``pancake``: its base state this step."""
        # Link -1 is the blade; ``not > -0.5`` (not ``<= -0.5``) lets a non-finite normal count as down.
        if not any(pt[3] == -1 and not pt[7][2] > -0.5 for pt in pts):
            return False
        p, q = self.pancake.pose(pancake)
        local = rotate(conjugate(q), self._blade_edge_world() - p)
        sh = self.pancake.shape
        return (local[0] / sh.a) ** 2 + (local[1] / sh.b) ** 2 < 1.0

    def _blade_edge_world(self) -> np.ndarray:
        p, q = self.spatula.blade_pose(self._bases[self.spatula.body])
        return p + rotate(q, blade_edge_local(self.config.spatula))

    # --- state -----------------------------------------------------------------------------------

    def _read_state(self) -> KitchenState:
        hand = self._bases[self.hand.body]
        cp, cq = self.cup.pose()
        spp, spq = self.spatula.pose()
        bend = self.spatula.bend()
        s = self._last_sensors
        pk = self.pancake
        if pk is not None:
            base = self._bases[pk.body]
            pp, pq = pk.pose(base)
            up_z = float(pk.up(base)[2])
        else:
            pp, pq, up_z = np.zeros(3), IDENTITY_WXYZ.copy(), 1.0
        load = 0.0
        if self.grasp.held is HeldObject.CUP:
            load = float(abs(self.grasp.force[2]))
        k = self._counts
        tg = self._target
        return KitchenState(
            t=self._t,
            frame_index=frame_index_at(self._t),
            hand_pos=np.array(hand.pos),
            hand_quat=np.array(hand.quat),
            hand_lin_vel=np.array(hand.lin),
            hand_ang_vel=np.array(hand.ang),
            target_pos=tg.pos.copy(),
            target_quat=tg.quat.copy(),
            grip=tg.grip,
            fingers=self.hand.finger_closure(),
            held=self.grasp.held,
            cup_pos=cp,
            cup_quat=cq,
            cup_load=load,
            spatula_pos=spp,
            spatula_quat=spq,
            blade_pitch=self.spatula.blade_pitch(self._bases[self.spatula.body]),
            blade_bend=float(bend),
            pancake_present=pk is not None,
            pancake_pos=pp,
            pancake_quat=pq,
            pancake_up_z=up_z,
            pancake_speed=s.pancake_speed if pk is not None else 0.0,
            pancake_touches_griddle=s.pancake_touches_griddle if pk is not None else False,
            pancake_on_griddle_xy=s.pancake_on_griddle_xy if pk is not None else True,
            fluid_in_cup=k.in_cup,
            fluid_on_griddle=k.on_griddle,
            fluid_spilled=k.spilled,
            fluid_total=k.total,
            aborted=self._episode.aborted,
            abort_reason=self._episode.abort_reason,
        )

    # --- judging ---------------------------------------------------------------------------------

    def judge(self) -> list[PhaseResult]:
        """The outcome of each phase this episode plays, from the physical state and the events."""
        from sim.outcome import judge

        return judge(self.config, self.state, self.events, self._counts.poured, self._counts.total)

    def end(self) -> StepResult:
        """End the episode now (the caller stops playing): releases the grasp, returns the final result."""
        if self._state is None:
            raise RuntimeError("call Kitchen.reset(seed) first")
        events: list[Event] = []
        if not self._episode.done:
            self._bases.clear()  # the caller may have moved a body since the last step
            change = self.grasp.release()
            if change is not None:
                events.extend(self._grasp_event(change))
            self._episode.done = True
            events.append(
                self.detector.event(EventKind.EPISODE_ENDED, self._t, aborted=self._episode.aborted)
            )
            self._episode.events.extend(events)
        return StepResult(self.state, tuple(events), True)
