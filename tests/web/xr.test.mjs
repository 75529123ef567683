// WebXR frames, clutch and pinch of web_static/js/input/xr.js.
import assert from "node:assert/strict";
import { test } from "node:test";

import { close } from "./close.mjs";

import { quatFromAxisAngle, rotateVector } from "../../web_static/js/pose.js";
import {
  clutchTarget,
  engageClutch,
  PINCH_CLOSED,
  PINCH_OPEN,
  pinchGrip,
  pointDistance,
  xrOrientationToWorld,
  xrPositionToWorld,
  xrTransformToWorld,
} from "../../web_static/js/input/xr.js";


test("WebXR's up (+y) is the world's up (+z) and its forward (-z) is away (+y)", () => {
  close(xrPositionToWorld({ x: 0, y: 1, z: 0 }), [0, 0, 1]);
  close(xrPositionToWorld({ x: 0, y: 0, z: -1 }), [0, 1, 0]);
  close(xrPositionToWorld({ x: 2, y: 0, z: 0 }), [2, 0, 0]);
});

test("a turn about WebXR's up is a turn about the world's z", () => {
  const s = Math.sin(Math.PI / 4);
  const q = xrOrientationToWorld({ x: 0, y: s, z: 0, w: Math.cos(Math.PI / 4) }); // 90 deg about xr y
  close(q, quatFromAxisAngle([0, 0, 1], Math.PI / 2));
  const t = xrTransformToWorld({ position: { x: 0, y: 1.5, z: -0.3 }, orientation: { x: 0, y: 0, z: 0, w: 1 } });
  close(t.position, [0, 0.3, 1.5]);
  close(t.quaternion, [1, 0, 0, 0]);
});

test("the clutched target follows the device's motion from the anchor, scaled", () => {
  const device0 = { position: [0.1, 0.2, 1.0], quaternion: [1, 0, 0, 0] };
  const hand0 = { position: [0, 0, 0.25], quaternion: quatFromAxisAngle([1, 0, 0], Math.PI / 2) };
  const anchor = engageClutch(device0, hand0);
  close(clutchTarget(anchor, device0).position, hand0.position); // no jump on engaging
  const turned = { position: [0.2, 0.2, 1.1], quaternion: quatFromAxisAngle([0, 0, 1], Math.PI / 2) };
  const target = clutchTarget(anchor, turned, 0.5);
  close(target.position, [0.05, 0, 0.3]);
  // The device turned 90 deg about z; the hand's x axis turns with it, x -> y.
  close(rotateVector(target.quaternion, [1, 0, 0]), [0, 1, 0]);
  // The anchor is a copy: moving the inputs afterwards changes nothing.
  device0.position[0] = 9;
  close(clutchTarget(anchor, anchor.device).position, [0, 0, 0.25]);
});

test("a pinch closes the grip, an open hand opens it, linearly between", () => {
  assert.equal(pinchGrip(0.005), 1);
  assert.equal(pinchGrip(PINCH_CLOSED), 1);
  assert.equal(pinchGrip(PINCH_OPEN), 0);
  assert.equal(pinchGrip(0.2), 0);
  assert.ok(Math.abs(pinchGrip((PINCH_CLOSED + PINCH_OPEN) / 2) - 0.5) < 1e-12);
  assert.equal(pinchGrip(NaN), 0); // a joint not tracked this frame
  assert.ok(Math.abs(pointDistance({ x: 0, y: 0, z: 0 }, { x: 0.03, y: 0.04, z: 0 }) - 0.05) < 1e-12);
});
