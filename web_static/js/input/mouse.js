// Mouse drags on the control pad to hand motion: pure functions from pointer deltas to increments.
//
// Plain (left-button) drag moves in the horizontal plane: right is +x, up the pad is +y (away).
// Shift+drag or right-button drag rotates: across turns about z, up/down tilts about x.
// Alt+drag or middle-button drag: across tilts about y, up/down moves in z. The wheel moves in z.
// Screen y grows downwards, so an upward drag (negative dy) is a positive motion.

/** Metres per pixel of drag. */
export const METRES_PER_PIXEL = 0.0006;
/** Radians per pixel of drag. */
export const RADIANS_PER_PIXEL = 0.006;
/** Metres per wheel unit (a wheel notch is ~100 units in deltaMode 0, pixels). */
export const METRES_PER_WHEEL_UNIT = 0.0002;

/** The on-screen description of the mapping. */
export const MOUSE_BINDINGS = Object.freeze([
  { label: "drag", does: "move in x (across) and y (up the pad = away)" },
  { label: "Shift+drag / right drag", does: "turn about z (across), tilt about x (up/down)" },
  { label: "Alt+drag / middle drag", does: "tilt about y (across), move up/down in z" },
  { label: "wheel", does: "move up / down (z)" },
]);

/** Which kind of drag the pointer state makes: "translate", "rotate" or "lift" (see the module). */
export function dragMode({ buttons = 1, shiftKey = false, altKey = false } = {}) {
  if (altKey || buttons & 4) return "lift";
  if (shiftKey || buttons & 2) return "rotate";
  return "translate";
}

/** World-frame increments {dp: m [3], dr: rotation vector rad [3]} of a drag by (dx, dy) px. */
export function dragIncrement(dx, dy, pointer = {}) {
  const mode = dragMode(pointer);
  if (mode === "rotate") {
    return { dp: [0, 0, 0], dr: [-dy * RADIANS_PER_PIXEL, 0, -dx * RADIANS_PER_PIXEL] };
  }
  if (mode === "lift") {
    return { dp: [0, 0, -dy * METRES_PER_PIXEL], dr: [0, dx * RADIANS_PER_PIXEL, 0] };
  }
  return { dp: [dx * METRES_PER_PIXEL, -dy * METRES_PER_PIXEL, 0], dr: [0, 0, 0] };
}

/** Increment of a wheel turn: `deltaY` > 0 (wheel towards the player) moves down. `deltaMode` 1
 * (lines) and 2 (pages) are scaled to pixels first, as browsers do for scrolling. */
export function wheelIncrement(deltaY, deltaMode = 0) {
  const pixels = deltaMode === 1 ? deltaY * 16 : deltaMode === 2 ? deltaY * 400 : deltaY;
  return { dp: [0, 0, -pixels * METRES_PER_WHEEL_UNIT], dr: [0, 0, 0] };
}
