// The gamepad mapping of web_static/js/input/gamepad.js (standard mapping snapshots).
import assert from "node:assert/strict";
import { test } from "node:test";

import { close } from "./close.mjs";

import {
  applyDeadZone,
  BUTTON,
  DEAD_ZONE,
  GAMEPAD_ANGULAR_SPEED,
  GAMEPAD_LINEAR_SPEED,
  gamepadInput,
  isActive,
} from "../../web_static/js/input/gamepad.js";

function pad({ axes = [0, 0, 0, 0], pressed = {} } = {}) {
  const buttons = Array.from({ length: 17 }, (_, i) => ({ value: pressed[i] ?? 0, pressed: (pressed[i] ?? 0) > 0.5 }));
  return { axes, buttons };
}


// Numerically equal (a stick at rest may read -0, which goes on the wire as 0).
function sameInput(actual, expected) {
  close(actual.linear, expected.linear);
  close(actual.angular, expected.angular);
  assert.equal(actual.grip, expected.grip);
}

test("a resting pad does nothing, even with a little stick drift", () => {
  const input = gamepadInput(pad({ axes: [0.05, -0.1, 0.1, 0.02] }));
  sameInput(input, { linear: [0, 0, 0], angular: [0, 0, 0], grip: 0 });
  assert.equal(isActive(pad({ axes: [0.1, 0, 0, 0] })), false);
});

test("the dead zone is radial and the rest of the range is rescaled to reach full speed", () => {
  assert.deepEqual(applyDeadZone(DEAD_ZONE * 0.9, 0), [0, 0]);
  close(applyDeadZone(1, 0), [1, 0]);
  close(applyDeadZone(0, -1), [0, -1]);
  const [x, y] = applyDeadZone(0.6, 0.8); // length 1 on a diagonal
  close([Math.hypot(x, y)], [1]);
  const half = applyDeadZone((1 + DEAD_ZONE) / 2, 0);
  close(half, [0.5, 0]);
});

test("the left stick moves in the horizontal plane; pushed forward (negative y) moves away", () => {
  const input = gamepadInput(pad({ axes: [1, -1, 0, 0] }));
  const s = GAMEPAD_LINEAR_SPEED * Math.SQRT1_2; // a full diagonal has length 1
  close(input.linear, [s, s, 0], 1e-6);
});

test("bumpers move down and up; the right stick and d-pad turn", () => {
  close(gamepadInput(pad({ pressed: { [BUTTON.RB]: 1 } })).linear, [0, 0, GAMEPAD_LINEAR_SPEED]);
  close(gamepadInput(pad({ pressed: { [BUTTON.LB]: 1 } })).linear, [0, 0, -GAMEPAD_LINEAR_SPEED]);
  close(gamepadInput(pad({ axes: [0, 0, 1, 0] })).angular, [0, 0, -GAMEPAD_ANGULAR_SPEED]);
  close(gamepadInput(pad({ axes: [0, 0, 0, -1] })).angular, [GAMEPAD_ANGULAR_SPEED, 0, 0]);
  close(gamepadInput(pad({ pressed: { [BUTTON.DPAD_RIGHT]: 1 } })).angular, [0, GAMEPAD_ANGULAR_SPEED, 0]);
});

test("the right trigger grips analogously and is clamped to [0, 1]", () => {
  assert.equal(gamepadInput(pad({ pressed: { [BUTTON.RT]: 0.4 } })).grip, 0.4);
  assert.equal(gamepadInput(pad({ pressed: { [BUTTON.RT]: 1.3 } })).grip, 1);
  assert.equal(isActive(pad({ pressed: { [BUTTON.RT]: 0.4 } })), true);
});

test("pads with fewer buttons, numeric buttons or broken axes read as at rest", () => {
  const input = gamepadInput({ axes: [NaN, undefined], buttons: [0, 0, 0, 0, 1] });
  sameInput(input, { linear: [0, 0, -GAMEPAD_LINEAR_SPEED], angular: [0, 0, 0], grip: 0 });
  sameInput(gamepadInput({}), { linear: [0, 0, 0], angular: [0, 0, 0], grip: 0 });
});
