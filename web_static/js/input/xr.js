// WebXR controllers and tracked hands to hand targets: the pure part (frames, clutch, pinch).
//
// WebXR reference spaces are y up with -z forward; the world is z up with +y away from the player.
// The mapping is the rotation of +90 deg about x: (x, y, z)_xr -> (x, -z, y)_world.
// Control is clutched: when the clutch engages (a controller's squeeze button goes down, or a hand
// starts being tracked), the controller's pose and the hand target are anchored; from then on the
// target follows the controller's motion relative to the anchor, scaled by `scale`. So the player
// can re-grab to reach further, and the hand never jumps to where the controller happens to be.

import { quatConjugate, quatFromAxisAngle, quatMultiply, quatNormalize } from "../pose.js";

/** Rotation taking WebXR's y-up frame to the world's z-up frame (wxyz). */
export const XR_TO_WORLD = Object.freeze(quatFromAxisAngle([1, 0, 0], Math.PI / 2));

/** Thumb-to-index tip distance (m) at and below which a pinch reads as a closed grip. */
export const PINCH_CLOSED = 0.015;
/** Distance (m) at and above which the hand reads as open. */
export const PINCH_OPEN = 0.06;

/** A WebXR position (DOMPointReadOnly-like {x, y, z}, m) in the world frame, as [x, y, z]. */
export function xrPositionToWorld(p) {
  return [p.x, -p.z, p.y];
}

/** A WebXR orientation ({x, y, z, w}) as a world-frame wxyz quaternion. */
export function xrOrientationToWorld(o) {
  const q = [o.w, o.x, o.y, o.z];
  return quatNormalize(quatMultiply(quatMultiply(XR_TO_WORLD, q), quatConjugate(XR_TO_WORLD)));
}

/** A WebXR rigid transform ({position, orientation}) as a world pose {position, quaternion}. */
export function xrTransformToWorld(transform) {
  return {
    position: xrPositionToWorld(transform.position),
    quaternion: xrOrientationToWorld(transform.orientation),
  };
}

/** The anchor of a clutch engaged now: the device's world pose and the hand target at that moment. */
export function engageClutch(devicePose, handTarget) {
  return {
    device: { position: [...devicePose.position], quaternion: [...devicePose.quaternion] },
    hand: { position: [...handTarget.position], quaternion: [...handTarget.quaternion] },
  };
}

/** The hand target while the clutch is engaged: the anchor's hand moved by the device's motion since
 * the anchor (translation times `scale`; rotation about the hand's own position, unscaled). */
export function clutchTarget(anchor, devicePose, scale = 1) {
  const position = anchor.hand.position.map(
    (v, i) => v + scale * (devicePose.position[i] - anchor.device.position[i]),
  );
  const delta = quatMultiply(devicePose.quaternion, quatConjugate(anchor.device.quaternion));
  const quaternion = quatNormalize(quatMultiply(delta, anchor.hand.quaternion));
  return { position, quaternion };
}

/** Grip [0, 1] from the thumb-to-index tip distance (m): 1 when pinched, 0 when open, linear between. */
export function pinchGrip(distance) {
  if (!Number.isFinite(distance)) return 0;
  const s = (PINCH_OPEN - distance) / (PINCH_OPEN - PINCH_CLOSED);
  return Math.min(1, Math.max(0, s));
}

/** Distance (m) between two WebXR points. */
export function pointDistance(a, b) {
  return Math.hypot(a.x - b.x, a.y - b.y, a.z - b.z);
}
