// Keyboard to hand motion: the documented mapping (shown on screen from KEY_BINDINGS) and the pure
// functions that turn the set of held keys into a world-frame twist and a grip.
//
// Keys are KeyboardEvent.code values, so the mapping sits at the same places on every layout.
// Translations and rotations are along and about the world axes (x right, y away from the player,
// z up), at LINEAR_SPEED m/s and ANGULAR_SPEED rad/s; Shift moves at PRECISE_FACTOR of that.

/** Speed of a held translation key, m/s. */
export const LINEAR_SPEED = 0.15;
/** Speed of a held rotation key, rad/s. */
export const ANGULAR_SPEED = 1.2;
/** Speed factor while Shift is held, for fine placement. */
export const PRECISE_FACTOR = 0.3;

/** Every key binding: `motion` is "linear" or "angular" with a world `axis` (0 x, 1 y, 2 z) and a
 * `sign`; `grip` bindings close the hand ("hold") or toggle a latched grip ("toggle"). */
export const KEY_BINDINGS = Object.freeze([
  { code: "KeyD", motion: "linear", axis: 0, sign: 1, label: "D", does: "move right (+x)" },
  { code: "KeyA", motion: "linear", axis: 0, sign: -1, label: "A", does: "move left (-x)" },
  { code: "KeyW", motion: "linear", axis: 1, sign: 1, label: "W", does: "move away (+y)" },
  { code: "KeyS", motion: "linear", axis: 1, sign: -1, label: "S", does: "move closer (-y)" },
  { code: "KeyR", motion: "linear", axis: 2, sign: 1, label: "R", does: "move up (+z)" },
  { code: "KeyF", motion: "linear", axis: 2, sign: -1, label: "F", does: "move down (-z)" },
  { code: "ArrowRight", motion: "linear", axis: 0, sign: 1, label: "→", does: "move right (+x)" },
  { code: "ArrowLeft", motion: "linear", axis: 0, sign: -1, label: "←", does: "move left (-x)" },
  { code: "ArrowUp", motion: "linear", axis: 1, sign: 1, label: "↑", does: "move away (+y)" },
  { code: "ArrowDown", motion: "linear", axis: 1, sign: -1, label: "↓", does: "move closer (-y)" },
  { code: "KeyI", motion: "angular", axis: 0, sign: 1, label: "I", does: "tilt about x (+)" },
  { code: "KeyK", motion: "angular", axis: 0, sign: -1, label: "K", does: "tilt about x (−)" },
  { code: "KeyL", motion: "angular", axis: 1, sign: 1, label: "L", does: "tilt about y (+)" },
  { code: "KeyJ", motion: "angular", axis: 1, sign: -1, label: "J", does: "tilt about y (−)" },
  { code: "KeyQ", motion: "angular", axis: 2, sign: 1, label: "Q", does: "turn left (about +z)" },
  { code: "KeyE", motion: "angular", axis: 2, sign: -1, label: "E", does: "turn right (about −z)" },
  { code: "Space", grip: "hold", label: "Space", does: "close the hand while held" },
  { code: "KeyG", grip: "toggle", label: "G", does: "close / open the hand (stays)" },
]);

/** Keys that slow every motion to PRECISE_FACTOR. */
export const PRECISE_KEYS = Object.freeze(["ShiftLeft", "ShiftRight"]);

const BY_CODE = new Map(KEY_BINDINGS.map((b) => [b.code, b]));

/** Whether the page should take `code` (and stop the browser's default action, e.g. Space scrolling). */
export function isBound(code) {
  return BY_CODE.has(code) || PRECISE_KEYS.includes(code);
}

/** The world-frame twist {linear: m/s [3], angular: rad/s [3]} of the held keys (a Set of codes).
 * Opposite keys cancel; two keys on one axis (W and ↑) do not add up beyond one key's speed. */
export function keyboardTwist(held, speeds = {}) {
  const linearSpeed = speeds.linear ?? LINEAR_SPEED;
  const angularSpeed = speeds.angular ?? ANGULAR_SPEED;
  const factor = PRECISE_KEYS.some((k) => held.has(k)) ? PRECISE_FACTOR : 1;
  const dir = { linear: [0, 0, 0], angular: [0, 0, 0] };
  const seen = new Set();
  for (const code of held) {
    const b = BY_CODE.get(code);
    if (!b || !b.motion) continue;
    const key = `${b.motion}${b.axis}${b.sign}`;
    if (seen.has(key)) continue; // W and ArrowUp held together: one key's worth
    seen.add(key);
    dir[b.motion][b.axis] += b.sign;
  }
  return {
    linear: dir.linear.map((d) => d * linearSpeed * factor),
    angular: dir.angular.map((d) => d * angularSpeed * factor),
  };
}

/** The latched grip after the key `code` went down: a toggle key flips it, other keys keep it. */
export function nextGripLatch(latched, code) {
  return BY_CODE.get(code)?.grip === "toggle" ? !latched : latched;
}

/** Grip in [0, 1] from the held keys and the latch: closed (1) while a hold key is down or latched. */
export function keyboardGrip(held, latched) {
  if (latched) return 1;
  for (const code of held) {
    if (BY_CODE.get(code)?.grip === "hold") return 1;
  }
  return 0;
}
