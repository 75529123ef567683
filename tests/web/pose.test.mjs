// Quaternion and workspace math of web_static/js/pose.js.
import assert from "node:assert/strict";
import { test } from "node:test";

import { close } from "./close.mjs";

import {
  addTwists,
  applyIncrement,
  clampToWorkspace,
  integrateTwist,
  quatAngle,
  quatConjugate,
  quatFromAxisAngle,
  quatFromRotationVector,
  quatMultiply,
  quatNormalize,
  rotateVector,
} from "../../web_static/js/pose.js";

const WS = { lo: [-0.45, -0.45, -0.02], hi: [0.45, 0.4, 0.45] };


test("a quarter turn about z takes x to y, and two make a half turn", () => {
  const q = quatFromAxisAngle([0, 0, 1], Math.PI / 2);
  close(rotateVector(q, [1, 0, 0]), [0, 1, 0]);
  const half = quatMultiply(q, q);
  close(rotateVector(half, [1, 0, 0]), [-1, 0, 0]);
  assert.ok(Math.abs(quatAngle(half) - Math.PI) < 1e-9);
});

test("the product applies the right factor first", () => {
  const aboutX = quatFromAxisAngle([1, 0, 0], Math.PI / 2);
  const aboutZ = quatFromAxisAngle([0, 0, 1], Math.PI / 2);
  // z first: x -> y; then x: y -> z.
  close(rotateVector(quatMultiply(aboutX, aboutZ), [1, 0, 0]), [0, 0, 1]);
  // x first: x stays; then z: x -> y.
  close(rotateVector(quatMultiply(aboutZ, aboutX), [1, 0, 0]), [0, 1, 0]);
});

test("a quaternion times its conjugate is the identity", () => {
  const q = quatNormalize([0.3, -0.2, 0.9, 0.1]);
  close(quatMultiply(q, quatConjugate(q)), [1, 0, 0, 0]);
});

test("normalising gives unit length and w >= 0, and refuses a zero quaternion", () => {
  const q = quatNormalize([-2, 0, 0, 2]);
  close(q, [Math.SQRT1_2, 0, 0, -Math.SQRT1_2]);
  assert.throws(() => quatNormalize([0, 0, 0, 0]), /zero or non-finite/);
  assert.throws(() => quatNormalize([NaN, 0, 0, 1]), /zero or non-finite/);
  assert.throws(() => quatFromAxisAngle([0, 0, 0], 1), /zero length/);
});

test("a rotation vector's length is its angle; the zero vector is the identity", () => {
  close(quatFromRotationVector([0, 0, 0]), [1, 0, 0, 0]);
  const q = quatFromRotationVector([0, 0.5, 0]);
  assert.ok(Math.abs(quatAngle(q) - 0.5) < 1e-12);
  close(rotateVector(q, [0, 1, 0]), [0, 1, 0]);
});

test("clamping keeps a point inside the workspace and says when it moved", () => {
  assert.deepEqual(clampToWorkspace([0, 0, 0.2], WS.lo, WS.hi), { position: [0, 0, 0.2], clamped: false });
  assert.deepEqual(clampToWorkspace([1, -1, -0.5], WS.lo, WS.hi), {
    position: [0.45, -0.45, -0.02],
    clamped: true,
  });
});

test("integrating a twist moves and turns the pose, and stops at the workspace's wall", () => {
  const pose = { position: [0, 0, 0.25], quaternion: [1, 0, 0, 0] };
  const moved = integrateTwist(pose, { linear: [0.1, 0, -0.05], angular: [0, 0, 1] }, 0.5, WS);
  close(moved.position, [0.05, 0, 0.225]);
  assert.ok(Math.abs(quatAngle(moved.quaternion) - 0.5) < 1e-12);
  assert.equal(moved.clamped, false);
  const far = integrateTwist(pose, { linear: [0, 0, 1], angular: [0, 0, 0] }, 1, WS);
  close(far.position, [0, 0, 0.45]);
  assert.equal(far.clamped, true);
});

test("increments rotate in the world frame, about the hand's own position", () => {
  const tilted = { position: [0.1, 0.1, 0.1], quaternion: quatFromAxisAngle([1, 0, 0], Math.PI / 2) };
  const turned = applyIncrement(tilted, [0, 0, 0], [0, 0, Math.PI / 2], WS);
  close(turned.position, [0.1, 0.1, 0.1]);
  // The hand's own y axis points along world z after the tilt; a world yaw keeps it there.
  close(rotateVector(turned.quaternion, [0, 1, 0]), [0, 0, 1]);
  // Its x axis turns from world x to world y.
  close(rotateVector(turned.quaternion, [1, 0, 0]), [0, 1, 0]);
});

test("twists of devices used together add up", () => {
  const sum = addTwists(
    { linear: [1, 0, 0], angular: [0, 0, 1] },
    { linear: [0, 2, 0], angular: [0, 0, -1] },
  );
  assert.deepEqual(sum, { linear: [1, 2, 0], angular: [0, 0, 0] });
});
