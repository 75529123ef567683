// The hand target of web_static/js/input/target.js.
import assert from "node:assert/strict";
import { test } from "node:test";

import { HandTarget, MAX_STEP } from "../../web_static/js/input/target.js";

const WS = { lo: [-0.45, -0.45, -0.02], hi: [0.45, 0.4, 0.45] };
const START = { position: [0, 0, 0.25], quaternion: [1, 0, 0, 0] };

test("the target does not move until it has been placed at the hand", () => {
  const target = new HandTarget(WS);
  target.advance({ linear: [1, 0, 0], angular: [0, 0, 0] }, 0.1);
  assert.equal(target.ready, false);
  target.reset(START);
  assert.deepEqual(target.pose, START);
});

test("a twist moves it for dt, but never more than MAX_STEP at once", () => {
  const target = new HandTarget(WS);
  target.reset(START);
  target.advance({ linear: [0.1, 0, 0], angular: [0, 0, 0] }, 0.05);
  assert.ok(Math.abs(target.position[0] - 0.005) < 1e-12);
  target.advance({ linear: [0.1, 0, 0], angular: [0, 0, 0] }, 5); // a tab back from the background
  assert.ok(Math.abs(target.position[0] - (0.005 + 0.1 * MAX_STEP)) < 1e-12);
  target.advance({ linear: [0.1, 0, 0], angular: [0, 0, 0] }, -1);
  assert.ok(Math.abs(target.position[0] - (0.005 + 0.1 * MAX_STEP)) < 1e-12);
});

test("nudges and placements are clamped into the workspace", () => {
  const target = new HandTarget(WS);
  target.reset({ position: [0, 0, 2], quaternion: [2, 0, 0, 0] });
  assert.deepEqual(target.pose, { position: [0, 0, 0.45], quaternion: [1, 0, 0, 0] });
  assert.equal(target.clamped, true);
  target.nudge([0, 0, -0.1], [0, 0, 0]);
  assert.ok(Math.abs(target.position[2] - 0.35) < 1e-12);
  assert.equal(target.clamped, false);
  target.place({ position: [-1, 0, 0], quaternion: [1, 0, 0, 0] });
  assert.deepEqual(target.position, [-0.45, 0, 0]);
  assert.equal(target.clamped, true);
});
