// Gamepad (the Gamepad API's "standard" mapping) to hand motion: pure functions of one polled snapshot.
//
// Left stick: move in x (right) and y (away); bumpers: down (LB) and up (RB); right stick: turn about
// z (x axis of the stick) and tilt about x (its y axis); d-pad left/right: tilt about y; right trigger:
// grip, analog. Sticks get a radial dead zone so a resting stick does not drift the hand.

/** Full-deflection speeds: m/s and rad/s. */
export const GAMEPAD_LINEAR_SPEED = 0.2;
export const GAMEPAD_ANGULAR_SPEED = 1.5;
/** Stick deflection below this reads as zero; above, the rest of the range is rescaled to [0, 1]. */
export const DEAD_ZONE = 0.15;

/** Standard-mapping indices (https://w3c.github.io/gamepad/#remapping). */
export const BUTTON = Object.freeze({ LB: 4, RB: 5, LT: 6, RT: 7, DPAD_LEFT: 14, DPAD_RIGHT: 15 });
export const AXIS = Object.freeze({ LEFT_X: 0, LEFT_Y: 1, RIGHT_X: 2, RIGHT_Y: 3 });

/** The on-screen description of the mapping. */
export const GAMEPAD_BINDINGS = Object.freeze([
  { label: "left stick", does: "move right/left (x) and away/closer (y)" },
  { label: "LB / RB", does: "move down / up (z)" },
  { label: "right stick ←→", does: "turn about z" },
  { label: "right stick ↑↓", does: "tilt about x" },
  { label: "d-pad ←→", does: "tilt about y" },
  { label: "right trigger", does: "grip (the harder, the tighter)" },
]);

/** A stick (x, y) with the radial dead zone applied: [0, 0] inside it, rescaled to length <= 1 outside. */
export function applyDeadZone(x, y, deadZone = DEAD_ZONE) {
  const r = Math.hypot(x, y);
  if (r <= deadZone) return [0, 0];
  const scaled = Math.min(1, (r - deadZone) / (1 - deadZone));
  return [(x / r) * scaled, (y / r) * scaled];
}

function buttonValue(pad, index) {
  const b = pad.buttons?.[index];
  if (b === undefined) return 0;
  if (typeof b === "number") return b;
  return b.value ?? (b.pressed ? 1 : 0);
}

function axis(pad, index) {
  const v = pad.axes?.[index] ?? 0;
  return Number.isFinite(v) ? v : 0;
}

/** Twist {linear: m/s [3], angular: rad/s [3]} and grip [0, 1] from one gamepad snapshot
 * ({axes: number[], buttons: ({value, pressed} | number)[]}). Stick y axes point down on the
 * standard mapping, so pushing a stick forward reads negative: it is flipped here. */
export function gamepadInput(pad, speeds = {}) {
  const linearSpeed = speeds.linear ?? GAMEPAD_LINEAR_SPEED;
  const angularSpeed = speeds.angular ?? GAMEPAD_ANGULAR_SPEED;
  const [lx, ly] = applyDeadZone(axis(pad, AXIS.LEFT_X), axis(pad, AXIS.LEFT_Y));
  const [rx, ry] = applyDeadZone(axis(pad, AXIS.RIGHT_X), axis(pad, AXIS.RIGHT_Y));
  const up = buttonValue(pad, BUTTON.RB) - buttonValue(pad, BUTTON.LB);
  const roll = buttonValue(pad, BUTTON.DPAD_RIGHT) - buttonValue(pad, BUTTON.DPAD_LEFT);
  const grip = Math.min(1, Math.max(0, buttonValue(pad, BUTTON.RT)));
  return {
    linear: [lx * linearSpeed, -ly * linearSpeed, up * linearSpeed],
    angular: [-ry * angularSpeed, roll * angularSpeed, -rx * angularSpeed],
    grip,
  };
}

/** Whether a snapshot has any input beyond the dead zones (to tell the player the pad is live). */
export function isActive(pad) {
  const input = gamepadInput(pad);
  return input.grip > 0 || [...input.linear, ...input.angular].some((v) => v !== 0);
}
