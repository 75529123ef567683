"""Configuration of the kitchen: one frozen dataclass per part, validated on creation.

Units are SI (m, s, kg, rad, N); positions are in the world frame (z up, origin at the centre of the
griddle's top surface). Every default lives here; :func:`default_config` returns them all.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field
from typing import Any

PHYSICS_DT = 1.0 / 240.0
"""The one physics step (s). The outcome map depends on it, so it is a constant, not a setting."""


class PhaseSelect(enum.StrEnum):
    """Which part of the game an episode plays.

    ``pour``: the cup of batter and the griddle, no pancake yet. ``flip``: the pancake is already formed
    (no fluid, no taichi needed). ``both``: pour, cook, then flip.
    """

    POUR = "pour"
    FLIP = "flip"
    BOTH = "both"


class GripPolicy(enum.StrEnum):
    """What :class:`sim.kitchen.Kitchen` does with a grip value outside [0, 1]."""

    CLAMP = "clamp"
    ERROR = "error"


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")


def _nonneg(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")


def _in_range(name: str, value: float, lo: float, hi: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{name}: must lie in [{lo}, {hi}], got {value!r}")


def _vec(name: str, value: tuple[float, ...], size: int) -> None:
    if len(value) != size or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value):
        raise ValueError(f"{name}: expected {size} finite numbers, got {value!r}")


@dataclass(frozen=True)
class SolverConfig:
    """pybullet engine settings (documented because the outcome map depends on them)."""

    solver_iterations: int = 30  # sequential-impulse iterations per step (hand-tool-griddle chains)
    erp: float = 0.2  # contact error reduction (fraction of penetration removed per step)
    contact_erp: float = 0.2  # same, for the contact solver's split impulse
    friction_erp: float = 0.2  # same, for friction anchors
    contact_breaking_threshold: float = 0.002  # m, contacts kept while closer than this (thin blade)
    split_impulse_penetration_threshold: float = -0.002  # m, deeper than this uses split impulse
    gravity: float = 9.81  # m/s^2, along -z

    def __post_init__(self) -> None:
        if not isinstance(self.solver_iterations, int) or self.solver_iterations < 1:
            raise ValueError(f"solver_iterations: must be an integer >= 1, got {self.solver_iterations!r}")
        for name in ("erp", "contact_erp", "friction_erp"):
            _in_range(name, getattr(self, name), 0.0, 1.0)
        _positive("contact_breaking_threshold", self.contact_breaking_threshold)
        _nonneg("gravity", self.gravity)


@dataclass(frozen=True)
class SceneConfig:
    """The static kitchen: floor, counter and the griddle (the paper's "oven")."""

    griddle_size: tuple[float, float] = (0.28, 0.24)  # m, x and y extent of the griddle top
    griddle_thickness: float = 0.03  # m; its top is at z = 0, it stands on the counter
    counter_size: tuple[float, float] = (1.2, 0.8)  # m, x and y extent of the counter top
    counter_thickness: float = 0.04  # m
    floor_z: float = -0.9  # m, the floor plane
    griddle_friction: float = (
        0.8  # Coulomb friction of the griddle (pybullet multiplies the two coefficients)
    )
    counter_friction: float = 0.6
    workspace_lo: tuple[float, float, float] = (-0.45, -0.45, -0.02)  # m, lower corner of the hand workspace
    workspace_hi: tuple[float, float, float] = (0.45, 0.4, 0.45)  # m, upper corner

    def __post_init__(self) -> None:
        _vec("griddle_size", self.griddle_size, 2)
        _vec("counter_size", self.counter_size, 2)
        for v in (*self.griddle_size, *self.counter_size):
            _positive("size", v)
        _positive("griddle_thickness", self.griddle_thickness)
        _positive("counter_thickness", self.counter_thickness)
        if self.floor_z >= -(self.griddle_thickness + self.counter_thickness):
            raise ValueError(f"floor_z: {self.floor_z} must lie below the counter")
        _vec("workspace_lo", self.workspace_lo, 3)
        _vec("workspace_hi", self.workspace_hi, 3)
        if any(lo >= hi for lo, hi in zip(self.workspace_lo, self.workspace_hi, strict=True)):
            raise ValueError(f"workspace: lo {self.workspace_lo} must be below hi {self.workspace_hi}")

    @property
    def counter_top_z(self) -> float:
        """z of the counter surface (m): the griddle's underside."""
        return -self.griddle_thickness


@dataclass(frozen=True)
class HandConfig:
    """Geometry and masses of the procedural four-finger hand (see :mod:`sim.hand_urdf`).

    Hand frame: origin at the palm centre, +x from wrist to fingertips, +y towards the thumb,
    +z out of the back of the hand (the palm faces -z).
    """

    palm_size: tuple[float, float, float] = (0.09, 0.085, 0.024)  # m
    palm_mass: float = 0.45  # kg
    palm_inertia_scale: float = 4.0  # palm inertia / a solid box's (it carries the wrist flange and motors)
    finger_radius: float = 0.0085  # m, capsule radius of finger links
    finger_lengths: tuple[float, float, float] = (0.045, 0.03, 0.024)  # m, proximal, middle, distal
    finger_spacing: float = 0.027  # m, between finger roots across the palm
    thumb_lengths: tuple[float, float] = (0.04, 0.03)  # m, proximal, distal
    link_mass: float = 0.012  # kg per finger link
    finger_close_angle: float = 1.35  # rad, flexion of each finger joint at grip 1
    thumb_close_abduction: float = 1.2  # rad, thumb opposition at grip 1
    thumb_close_flexion: float = 0.9  # rad, thumb flexion at grip 1
    finger_force: float = 3.0  # N m, torque limit of each finger joint motor
    finger_gain: float = 0.3  # position gain of the finger joint motors (pybullet units)

    def __post_init__(self) -> None:
        _vec("palm_size", self.palm_size, 3)
        _vec("finger_lengths", self.finger_lengths, 3)
        _vec("thumb_lengths", self.thumb_lengths, 2)
        for name in (
            "palm_mass",
            "palm_inertia_scale",
            "finger_radius",
            "finger_spacing",
            "link_mass",
            "finger_force",
        ):
            _positive(name, getattr(self, name))
        for v in (*self.palm_size, *self.finger_lengths, *self.thumb_lengths):
            _positive("length", v)
        _in_range("finger_close_angle", self.finger_close_angle, 0.0, 2.0)
        _in_range("thumb_close_abduction", self.thumb_close_abduction, 0.0, 2.0)
        _in_range("thumb_close_flexion", self.thumb_close_flexion, 0.0, 2.0)
        _in_range("finger_gain", self.finger_gain, 0.0, 1.0)


@dataclass(frozen=True)
class ControllerConfig:
    """The wrist's PID on forces and torques (the paper's PI controller plus damping).

    Gains are given as a natural frequency and a damping ratio and scaled by the hand's mass and
    inertia, so they hold whatever the hand's size; the integral closes the static error left by a
    held load. Limits keep a far or sudden target from launching the hand.
    """

    pos_frequency: float = 9.0  # Hz, natural frequency of the position loop
    pos_damping: float = 1.0  # damping ratio of the position loop
    pos_integral_time: float = 0.25  # s, integral time constant (Ti) of the position loop
    rot_frequency: float = 9.0  # Hz, natural frequency of the orientation loop
    rot_damping: float = 1.0  # damping ratio of the orientation loop
    rot_integral_time: float = 0.25  # s, integral time constant of the orientation loop
    max_force: float = 100.0  # N, limit of the wrist force
    max_torque: float = 3.0  # N m, limit of the wrist torque
    integral_force_limit: float = 12.0  # N, anti-windup bound of the integral term's force
    integral_torque_limit: float = 1.0  # N m, anti-windup bound of the integral term's torque
    gravity_compensation: bool = True  # cancel the hand's own weight

    def __post_init__(self) -> None:
        for name in (
            "pos_frequency",
            "pos_damping",
            "pos_integral_time",
            "rot_frequency",
            "rot_damping",
            "rot_integral_time",
            "max_force",
            "max_torque",
            "integral_force_limit",
            "integral_torque_limit",
        ):
            _positive(name, getattr(self, name))
        if 2 * math.pi * max(self.pos_frequency, self.rot_frequency) * PHYSICS_DT > 0.5:
            raise ValueError(
                "pos_frequency/rot_frequency: too high for the 240 Hz step (w dt must be <= 0.5)"
            )


@dataclass(frozen=True)
class GraspConfig:
    """Assisted grasp: a breakable fixed constraint between palm and object."""

    min_links: int = 2  # hand links touching the object needed to attach
    attach_grip: float = 0.45  # grip at or above which touching links attach
    release_grip: float = 0.3  # grip below which the object is let go (hysteresis)
    max_force: float = 60.0  # N, the constraint's force limit
    break_force: float = 45.0  # N, a sustained reaction above this breaks the grasp (overload)
    break_steps: int = 30  # steps the overload must last (0.125 s)
    slip_distance: float = 0.03  # m, drift from the attached pose that breaks the grasp

    def __post_init__(self) -> None:
        if not isinstance(self.min_links, int) or self.min_links < 1:
            raise ValueError(f"min_links: must be an integer >= 1, got {self.min_links!r}")
        _in_range("attach_grip", self.attach_grip, 0.0, 1.0)
        _in_range("release_grip", self.release_grip, 0.0, 1.0)
        if self.release_grip >= self.attach_grip:
            raise ValueError("release_grip must be below attach_grip (hysteresis)")
        for name in ("max_force", "break_force", "slip_distance"):
            _positive(name, getattr(self, name))
        if not isinstance(self.break_steps, int) or self.break_steps < 1:
            raise ValueError(f"break_steps: must be an integer >= 1, got {self.break_steps!r}")


@dataclass(frozen=True)
class SpatulaConfig:
    """The spatula: a handle and a thin tapered blade on a spring-damped hinge."""

    position: tuple[float, float, float] = (-0.2, 0.22, 0.03)  # m, handle centre, resting on its stand
    yaw: float = 0.0  # rad; the blade points along +x rotated by yaw
    handle_size: tuple[float, float, float] = (0.16, 0.024, 0.018)  # m
    handle_mass: float = 0.08  # kg
    blade_length: float = 0.11  # m, hinge to edge
    blade_width: float = 0.085  # m
    blade_thickness_root: float = 0.004  # m, at the hinge
    blade_thickness_edge: float = 0.0008  # m, at the front edge
    blade_mass: float = 0.05  # kg
    rest_angle: float = (
        0.25  # rad, blade bent up from the handle's axis at rest (the handle rises to the hand)
    )
    hinge_stiffness: float = 1.2  # N m / rad
    hinge_damping: float = 0.005  # N m s / rad (explicit: larger values destabilise the light blade)
    hinge_limit: float = 0.5  # rad, bend either way from rest
    blade_friction: float = 0.25  # steel (pybullet multiplies the two bodies' coefficients)

    def __post_init__(self) -> None:
        _vec("position", self.position, 3)
        _vec("handle_size", self.handle_size, 3)
        for name in (
            "handle_mass",
            "blade_length",
            "blade_width",
            "blade_thickness_root",
            "blade_thickness_edge",
            "blade_mass",
            "hinge_stiffness",
            "hinge_damping",
            "hinge_limit",
        ):
            _positive(name, getattr(self, name))
        if self.blade_thickness_edge > self.blade_thickness_root:
            raise ValueError("blade_thickness_edge must not exceed blade_thickness_root (a tapered blade)")
        _in_range("rest_angle", self.rest_angle, 0.0, 1.2)
        _nonneg("blade_friction", self.blade_friction)


@dataclass(frozen=True)
class CupConfig:
    """The cup: a thin-walled open cylinder on the counter."""

    position: tuple[float, float] = (0.0, -0.27)  # m, x y of the cup's axis on the counter
    radius: float = 0.032  # m, inner radius
    height: float = 0.09  # m, inner height
    wall: float = 0.004  # m
    mass: float = 0.12  # kg, empty
    wall_segments: int = 16  # boxes approximating the wall

    def __post_init__(self) -> None:
        _vec("position", self.position, 2)
        for name in ("radius", "height", "wall", "mass"):
            _positive(name, getattr(self, name))
        if not isinstance(self.wall_segments, int) or self.wall_segments < 6:
            raise ValueError(f"wall_segments: must be an integer >= 6, got {self.wall_segments!r}")


@dataclass(frozen=True)
class BatterConfig:
    """The SPH batter (fluid/) as the kitchen uses it."""

    fill_height: float = 0.028  # m, batter depth in the cup at reset (~90 mL of cup, ~1080 particles)
    spacing: float = 0.0  # m, particle spacing; 0 takes the fluid preset's
    solver: str = "dfsph"  # fluid.SolverKind: "dfsph" (real time), "pcisph" or "wcsph" (the paper's)
    max_dt: float = 1.0 / 120.0  # s, largest fluid substep (the CFL rule shortens it when batter moves)
    tolerance: float = 0.002  # mean relative compression the DFSPH/PCISPH solve leaves per substep
    domain_lo: tuple[float, float, float] = (-0.5, -0.46, -0.06)  # m, fluid domain lower corner (covers the
    domain_hi: tuple[float, float, float] = (0.5, 0.3, 0.5)  # m, upper corner; hand workspace, cup included)
    density: float = 1050.0  # kg/m^3, batter rest density (volume from particle mass)

    def __post_init__(self) -> None:
        _positive("fill_height", self.fill_height)
        _nonneg("spacing", self.spacing)
        _positive("max_dt", self.max_dt)
        _positive("tolerance", self.tolerance)
        if self.solver not in ("dfsph", "pcisph", "wcsph"):
            raise ValueError(f"solver: must be 'dfsph', 'pcisph' or 'wcsph', got {self.solver!r}")
        _vec("domain_lo", self.domain_lo, 3)
        _vec("domain_hi", self.domain_hi, 3)
        _positive("density", self.density)


@dataclass(frozen=True)
class CookingConfig:
    """When poured batter turns into a pancake, and what a good one is."""

    settle_speed: float = 0.02  # m/s, mean particle speed below which batter counts as settled
    settle_time: float = 0.5  # s, how long it must stay settled
    cook_time: float = 6.0  # s after the pour stops, the pancake forms even if not settled
    min_particles: int = 20  # particles on the griddle needed to form anything
    blob_link: float = 2.2  # link distance between particles of one blob, in particle spacings
    min_diameter: float = 0.07  # m, a smaller pancake is "too little"
    max_diameter: float = 0.16  # m, a larger one is "too much"
    min_thickness: float = 0.004  # m, the pancake is never thinner than this
    max_spill_fraction: float = 0.15  # spilled / poured above this is "spilled"
    min_on_griddle_fraction: float = 0.2  # on griddle / poured below this is "missed griddle"
    rim_width: float = 0.012  # m, horizontal width of the pancake's tapered rim
    pancake_density: float = 600.0  # kg/m^3, cooked pancake (lighter than batter)
    pancake_friction: float = 0.8  # times the griddle 0.8 -> 0.64, times the blade 0.25 -> 0.2

    def __post_init__(self) -> None:
        for name in ("settle_speed", "settle_time", "cook_time", "blob_link", "min_diameter"):
            _positive(name, getattr(self, name))
        if self.max_diameter <= self.min_diameter:
            raise ValueError("max_diameter must exceed min_diameter")
        _positive("min_thickness", self.min_thickness)
        _in_range("max_spill_fraction", self.max_spill_fraction, 0.0, 1.0)
        _in_range("min_on_griddle_fraction", self.min_on_griddle_fraction, 0.0, 1.0)
        _positive("rim_width", self.rim_width)
        _positive("pancake_density", self.pancake_density)


@dataclass(frozen=True)
class PancakeConfig:
    """The pancake a flip-only episode starts with (formed, resting on the griddle)."""

    position: tuple[float, float] = (0.05, 0.0)  # m, x y of its centre on the griddle
    diameter: tuple[float, float] = (0.1, 0.1)  # m, along x and y
    thickness: float = 0.007  # m (the rim width is cooking.rim_width)
    yaw: float = 0.0  # rad

    def __post_init__(self) -> None:
        _vec("position", self.position, 2)
        _vec("diameter", self.diameter, 2)
        for v in self.diameter:
            _positive("diameter", v)
        _positive("thickness", self.thickness)


@dataclass(frozen=True)
class EventConfig:
    """Debouncing and thresholds of the event detectors."""

    debounce_steps: int = 6  # physics steps a condition must hold (or be absent) to switch
    lift_height: float = 0.012  # m, pancake bottom above the griddle top counts as lifted
    turned_cos: float = -0.5  # pancake's up axis z below this counts as turned over
    landed_speed: float = 0.08  # m/s, a landed pancake moves slower than this
    pour_window: int = 60  # physics steps (0.25 s) over which the cup's outflow is counted
    pour_min_particles: int = 3  # particles leaving the cup within the window count as pouring
    drop_height: float = 0.03  # m, a released object this far above its rest height is dropped

    def __post_init__(self) -> None:
        if not isinstance(self.debounce_steps, int) or self.debounce_steps < 1:
            raise ValueError(f"debounce_steps: must be an integer >= 1, got {self.debounce_steps!r}")
        if not isinstance(self.pour_window, int) or self.pour_window < 1:
            raise ValueError(f"pour_window: must be an integer >= 1, got {self.pour_window!r}")
        if not isinstance(self.pour_min_particles, int) or self.pour_min_particles < 1:
            raise ValueError(f"pour_min_particles: must be an integer >= 1, got {self.pour_min_particles!r}")
        for name in ("lift_height", "landed_speed", "drop_height"):
            _positive(name, getattr(self, name))
        _in_range("turned_cos", self.turned_cos, -1.0, 1.0)


@dataclass(frozen=True)
class KitchenConfig:
    """Everything that defines a kitchen episode apart from the seed and the commands."""

    phase: PhaseSelect = PhaseSelect.BOTH
    steps_per_command: int = 4  # physics steps per Kitchen.step (4 -> 60 Hz, the frame rate)
    grip_policy: GripPolicy = GripPolicy.CLAMP
    hand_start: tuple[float, float, float] = (0.0, 0.0, 0.25)  # m, hand position at reset
    hand_start_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)  # wxyz at reset
    max_time: float = 120.0  # s, the episode ends (done) after this
    randomize_start: float = 0.0  # m, seeded uniform jitter of the hand start and object placement
    solver: SolverConfig = field(default_factory=SolverConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    hand: HandConfig = field(default_factory=HandConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    spatula: SpatulaConfig = field(default_factory=SpatulaConfig)
    cup: CupConfig = field(default_factory=CupConfig)
    batter: BatterConfig = field(default_factory=BatterConfig)
    cooking: CookingConfig = field(default_factory=CookingConfig)
    pancake: PancakeConfig = field(default_factory=PancakeConfig)
    events: EventConfig = field(default_factory=EventConfig)

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "phase", PhaseSelect(self.phase))
            object.__setattr__(self, "grip_policy", GripPolicy(self.grip_policy))
        except ValueError as exc:
            raise ValueError(f"phase/grip_policy: {exc}") from None
        if not isinstance(self.steps_per_command, int) or self.steps_per_command < 1:
            raise ValueError(f"steps_per_command: must be an integer >= 1, got {self.steps_per_command!r}")
        _vec("hand_start", self.hand_start, 3)
        _vec("hand_start_quat", self.hand_start_quat, 4)
        if abs(math.sqrt(sum(c * c for c in self.hand_start_quat)) - 1.0) > 1e-6:
            raise ValueError(f"hand_start_quat: must be a unit wxyz quaternion, got {self.hand_start_quat}")
        _positive("max_time", self.max_time)
        _nonneg("randomize_start", self.randomize_start)

    @property
    def command_dt(self) -> float:
        """Seconds of simulated time per :meth:`sim.kitchen.Kitchen.step`."""
        return self.steps_per_command * PHYSICS_DT

    @property
    def uses_fluid(self) -> bool:
        """True when the episode pours (and so needs fluid/ and taichi)."""
        return self.phase is not PhaseSelect.FLIP

    def to_dict(self) -> dict[str, Any]:
        """The configuration as JSON data (enums as their values, tuples as lists)."""

        def convert(value: Any) -> Any:
            if isinstance(value, enum.Enum):
                return value.value
            if isinstance(value, tuple):
                return [convert(v) for v in value]
            if isinstance(value, dict):
                return {k: convert(v) for k, v in value.items()}
            return value

        return convert(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> KitchenConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``."""
        parts = {
            "solver": SolverConfig,
            "scene": SceneConfig,
            "hand": HandConfig,
            "controller": ControllerConfig,
            "grasp": GraspConfig,
            "spatula": SpatulaConfig,
            "cup": CupConfig,
            "batter": BatterConfig,
            "cooking": CookingConfig,
            "pancake": PancakeConfig,
            "events": EventConfig,
        }
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown kitchen config keys {sorted(unknown)}")
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key in parts:
                sub = parts[key]
                sub_known = {f.name for f in dataclasses.fields(sub)}
                bad = set(value) - sub_known
                if bad:
                    raise ValueError(f"unknown {key} config keys {sorted(bad)}")
                kwargs[key] = sub(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
            else:
                kwargs[key] = tuple(value) if isinstance(value, list) else value
        return cls(**kwargs)


def default_config(phase: PhaseSelect | str = PhaseSelect.BOTH, **overrides: Any) -> KitchenConfig:
    """The default kitchen for ``phase``, with top-level fields replaced by ``overrides``."""
    return KitchenConfig(phase=PhaseSelect(phase), **overrides)
