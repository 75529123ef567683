"""Assisted grasps: a breakable fixed constraint holds an object once the fingers close on it.

As in VR games, a grasp is helped by the engine: when the grip is closed past ``attach_grip`` and two or
more hand links (palm, finger links) touch an object, a fixed constraint between the palm and the
object holds it where it is. While held, hand-object collisions are off (the constraint carries the
load, so its reaction is the object's measured weight) and the fingers stop at the angles they had on
contact. The grasp ends when the grip opens below ``release_grip``, when the constraint's reaction
exceeds ``break_force`` for ``break_steps`` steps (overload), or when the object slips more than
``slip_distance`` from where it was taken. Collisions come back once the hand is clear of the object.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from sim.config import GraspConfig
from sim.episode import HeldObject
from sim.hand import Hand
from sim.scene import BaseStates
from sim.transforms import norm


class ReleaseReason(enum.StrEnum):
    """Why a grasp ended."""

    OPENED = "opened"
    OVERLOAD = "overload"
    SLIPPED = "slipped"


@dataclass(frozen=True)
class GraspObject:
    """An object the hand can take: its kind, pybullet body id, link indices and the link it is held by."""

    kind: HeldObject
    body: int
    links: tuple[int, ...]
    link: int = -1


@dataclass(frozen=True)
class GraspChange:
    """A grasp transition of one step: ``attached`` True (taken) or False (let go, with ``reason``)."""

    kind: HeldObject
    attached: bool
    links: int = 0
    reason: ReleaseReason | None = None
    load: float = 0.0


class GraspAssist:
    """The assisted-grasp state machine for one hand and a set of graspable objects; ``bases`` is the
    world's cache of base states (the kitchen clears it whenever the world may have moved)."""

    def __init__(
        self,
        client: BulletClient,
        cfg: GraspConfig,
        hand: Hand,
        objects: list[GraspObject],
        bases: BaseStates,
    ):
        self.client = client
        self.bases = bases
        self.cfg = cfg
        self.hand = hand
        self.objects = {o.kind: o for o in objects}
        self.held: HeldObject = HeldObject.NONE
        self._cid: int | None = None
        self._rel: tuple[np.ndarray, np.ndarray] | None = None
        self._over = 0
        self._pending_collide: list[GraspObject] = []
        self.force = np.zeros(3)

    def _set_collision(self, obj: GraspObject, enable: bool) -> None:
        for lh in self.hand.links:
            for lo in obj.links:
                self.client.setCollisionFilterPair(self.hand.body, obj.body, lh, lo, int(enable))

    def contact_links(self, obj: GraspObject) -> set[int]:
        """Hand link indices touching ``obj`` now."""
        pts = self.client.getContactPoints(bodyA=self.hand.body, bodyB=obj.body)
        return {p[3] for p in pts}

    def _relative(self, obj: GraspObject) -> tuple[np.ndarray, np.ndarray]:
        c = self.client
        hand = self.bases[self.hand.body]
        hp, hq = hand.pos, hand.xyzw
        if obj.link < 0:
            base = self.bases[obj.body]
            op, oq = base.pos, base.xyzw
        else:
            op, oq = c.getLinkState(obj.body, obj.link, computeForwardKinematics=True)[
                :2
            ]  # its inertial frame
        ip, iq = c.invertTransform(hp, hq)
        rp, rq = c.multiplyTransforms(ip, iq, op, oq)
        return np.array(rp), np.array(rq)

    def update(self, grip: float) -> list[GraspChange]:
        """Advance the grasp by one step after the physics step; returns this step's transitions."""
        changes: list[GraspChange] = []
        self._restore_collisions()
        if self.held is HeldObject.NONE:
            if grip >= self.cfg.attach_grip:
                for obj in self.objects.values():
                    links = self.contact_links(obj)
                    if len(links) >= self.cfg.min_links:
                        self._attach(obj)
                        changes.append(GraspChange(obj.kind, True, links=len(links)))
                        break
            return changes
        obj = self.objects[self.held]
        assert self._cid is not None and self._rel is not None
        state = self.client.getConstraintState(self._cid)
        self.force = np.array(state[:3])
        load = norm(self.force)
        self._over = self._over + 1 if load > self.cfg.break_force else 0
        reason = None
        if grip < self.cfg.release_grip:
            reason = ReleaseReason.OPENED
        elif self._over >= self.cfg.break_steps:
            reason = ReleaseReason.OVERLOAD
        elif norm(self._relative(obj)[0] - self._rel[0]) > self.cfg.slip_distance:
            reason = ReleaseReason.SLIPPED
        if reason is not None:
            self._detach(obj)
            changes.append(GraspChange(obj.kind, False, reason=reason, load=load))
        return changes

    def _attach(self, obj: GraspObject) -> None:
        rp, rq = self._relative(obj)
        self._cid = self.client.createConstraint(
            self.hand.body,
            -1,
            obj.body,
            obj.link,
            pybullet.JOINT_FIXED,
            (0.0, 0.0, 0.0),
            parentFramePosition=rp.tolist(),
            childFramePosition=(0.0, 0.0, 0.0),
            parentFrameOrientation=rq.tolist(),
            childFrameOrientation=(0.0, 0.0, 0.0, 1.0),
        )
        self.client.changeConstraint(self._cid, maxForce=self.cfg.max_force)
        self._rel = (rp, rq)
        self._over = 0
        self.held = obj.kind
        self._set_collision(obj, False)
        if obj in self._pending_collide:
            self._pending_collide.remove(obj)
        self.hand.cap_fingers(self.hand.joint_angles())

    def _detach(self, obj: GraspObject) -> None:
        if self._cid is not None:
            self.client.removeConstraint(self._cid)
        self._cid, self._rel, self._over = None, None, 0
        self.held = HeldObject.NONE
        self.force = np.zeros(3)
        self.hand.cap_fingers(None)
        self._pending_collide.append(obj)

    def _restore_collisions(self) -> None:
        """Turn hand-object collisions back on for released objects once the hand is clear of them."""
        for obj in list(self._pending_collide):
            if self._clear_of(obj):
                self._set_collision(obj, True)
                self._pending_collide.remove(obj)

    def _clear_of(self, obj: GraspObject, gap: float = 0.003) -> bool:
        """True when no hand link's bounding box comes within ``gap`` m of one of ``obj``'s.

        (Bounding boxes, because pybullet's closest-point queries skip pairs whose collisions are off.)
        """
        c = self.client
        boxes = [c.getAABB(obj.body, lo) for lo in obj.links]
        for lh in self.hand.links:
            a_lo, a_hi = c.getAABB(self.hand.body, lh)
            for b_lo, b_hi in boxes:
                if all(a_lo[i] - gap < b_hi[i] and b_lo[i] - gap < a_hi[i] for i in range(3)):
                    return False
        return True

    def release(self) -> GraspChange | None:
        """Let go of the held object now (used when the episode ends); None if nothing was held."""
        if self.held is HeldObject.NONE:
            return None
        obj = self.objects[self.held]
        self._detach(obj)
        return GraspChange(obj.kind, False, reason=ReleaseReason.OPENED)
