// The keyboard mapping of web_static/js/input/keyboard.js.
import assert from "node:assert/strict";
import { test } from "node:test";

import {
  ANGULAR_SPEED,
  isBound,
  KEY_BINDINGS,
  keyboardGrip,
  keyboardTwist,
  LINEAR_SPEED,
  nextGripLatch,
  PRECISE_FACTOR,
} from "../../web_static/js/input/keyboard.js";

test("no key held is no motion", () => {
  assert.deepEqual(keyboardTwist(new Set()), { linear: [0, 0, 0], angular: [0, 0, 0] });
});

test("each translation key moves along its world axis at the linear speed", () => {
  const cases = { KeyD: [1, 0, 0], KeyA: [-1, 0, 0], KeyW: [0, 1, 0], KeyS: [0, -1, 0], KeyR: [0, 0, 1], KeyF: [0, 0, -1] };
  for (const [code, dir] of Object.entries(cases)) {
    const t = keyboardTwist(new Set([code]));
    assert.deepEqual(t.linear, dir.map((d) => d * LINEAR_SPEED), code);
    assert.deepEqual(t.angular, [0, 0, 0], code);
  }
});

test("each rotation key turns about its world axis at the angular speed", () => {
  const cases = { KeyI: [1, 0, 0], KeyK: [-1, 0, 0], KeyL: [0, 1, 0], KeyJ: [0, -1, 0], KeyQ: [0, 0, 1], KeyE: [0, 0, -1] };
  for (const [code, dir] of Object.entries(cases)) {
    const t = keyboardTwist(new Set([code]));
    assert.deepEqual(t.angular, dir.map((d) => d * ANGULAR_SPEED), code);
    assert.deepEqual(t.linear, [0, 0, 0], code);
  }
});

test("opposite keys cancel, different axes combine, and W with ArrowUp is one key's speed", () => {
  assert.deepEqual(keyboardTwist(new Set(["KeyW", "KeyS"])).linear, [0, 0, 0]);
  assert.deepEqual(keyboardTwist(new Set(["KeyD", "KeyW", "KeyQ"])), {
    linear: [LINEAR_SPEED, LINEAR_SPEED, 0],
    angular: [0, 0, ANGULAR_SPEED],
  });
  assert.deepEqual(keyboardTwist(new Set(["KeyW", "ArrowUp"])).linear, [0, LINEAR_SPEED, 0]);
});

test("Shift slows every motion for fine placement; speeds can be configured", () => {
  const t = keyboardTwist(new Set(["KeyD", "KeyQ", "ShiftLeft"]));
  assert.ok(Math.abs(t.linear[0] - LINEAR_SPEED * PRECISE_FACTOR) < 1e-12);
  assert.ok(Math.abs(t.angular[2] - ANGULAR_SPEED * PRECISE_FACTOR) < 1e-12);
  assert.deepEqual(keyboardTwist(new Set(["KeyR"]), { linear: 0.5 }).linear, [0, 0, 0.5]);
});

test("Space grips while held; G latches the grip until pressed again", () => {
  assert.equal(keyboardGrip(new Set(), false), 0);
  assert.equal(keyboardGrip(new Set(["Space"]), false), 1);
  let latched = nextGripLatch(false, "KeyG");
  assert.equal(latched, true);
  assert.equal(keyboardGrip(new Set(), latched), 1);
  assert.equal(nextGripLatch(latched, "KeyW"), true); // other keys leave the latch alone
  latched = nextGripLatch(latched, "KeyG");
  assert.equal(keyboardGrip(new Set(), latched), 0);
});

test("unbound keys do nothing and are left to the browser", () => {
  assert.deepEqual(keyboardTwist(new Set(["KeyZ", "Tab"])), { linear: [0, 0, 0], angular: [0, 0, 0] });
  assert.equal(isBound("Tab"), false);
  assert.equal(isBound("Space"), true);
  assert.equal(isBound("ShiftRight"), true);
});

test("every binding is documented and no key is bound twice", () => {
  const codes = KEY_BINDINGS.map((b) => b.code);
  assert.equal(new Set(codes).size, codes.length);
  for (const b of KEY_BINDINGS) assert.ok(b.label && b.does, b.code);
});
