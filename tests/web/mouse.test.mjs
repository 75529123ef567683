// The mouse-drag mapping of web_static/js/input/mouse.js.
import assert from "node:assert/strict";
import { test } from "node:test";

import { close } from "./close.mjs";

import {
  dragIncrement,
  dragMode,
  METRES_PER_PIXEL,
  METRES_PER_WHEEL_UNIT,
  RADIANS_PER_PIXEL,
  wheelIncrement,
} from "../../web_static/js/input/mouse.js";


test("buttons and modifiers pick the drag's mode", () => {
  assert.equal(dragMode({ buttons: 1 }), "translate");
  assert.equal(dragMode({ buttons: 1, shiftKey: true }), "rotate");
  assert.equal(dragMode({ buttons: 2 }), "rotate");
  assert.equal(dragMode({ buttons: 1, altKey: true }), "lift");
  assert.equal(dragMode({ buttons: 4 }), "lift");
});

test("a plain drag right and up the pad moves right (+x) and away (+y)", () => {
  const { dp, dr } = dragIncrement(100, -50, { buttons: 1 });
  close(dp, [100 * METRES_PER_PIXEL, 50 * METRES_PER_PIXEL, 0]);
  close(dr, [0, 0, 0]);
});

test("a rotate drag turns about z across and tilts about x up and down", () => {
  const { dp, dr } = dragIncrement(10, -20, { shiftKey: true, buttons: 1 });
  close(dp, [0, 0, 0]);
  close(dr, [20 * RADIANS_PER_PIXEL, 0, -10 * RADIANS_PER_PIXEL]);
});

test("a lift drag moves in z up and down and tilts about y across", () => {
  const { dp, dr } = dragIncrement(5, -30, { buttons: 4 });
  close(dp, [0, 0, 30 * METRES_PER_PIXEL]);
  close(dr, [0, 5 * RADIANS_PER_PIXEL, 0]);
});

test("the wheel moves in z, lines and pages scaled to pixels", () => {
  close(wheelIncrement(100).dp, [0, 0, -100 * METRES_PER_WHEEL_UNIT]);
  close(wheelIncrement(-3, 1).dp, [0, 0, 48 * METRES_PER_WHEEL_UNIT]);
  close(wheelIncrement(1, 2).dp, [0, 0, -400 * METRES_PER_WHEEL_UNIT]);
});
