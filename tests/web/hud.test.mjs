// What the HUD says (web_static/js/hud.js): instructions from phase and events, labels.
import assert from "node:assert/strict";
import { test } from "node:test";

import {
  alertText,
  connectionText,
  eventLabel,
  formatScore,
  instructions,
  outcomeSummary,
  PHASE_GUIDE,
} from "../../web_static/js/hud.js";

test("every phase of the protocol has a guide", () => {
  for (const phase of ["grasp_cup", "pour", "cook", "grasp_spatula", "flip", "done"]) {
    assert.ok(PHASE_GUIDE[phase].steps.length > 0, phase);
  }
});

test("the first step not done is the current one, as events come in", () => {
  let shown = instructions("flip", new Set());
  assert.equal(shown.title, "Flip the pancake");
  assert.deepEqual(shown.steps.map((s) => [s.done, s.current]), [
    [false, true],
    [false, false],
    [false, false],
    [false, false],
  ]);
  shown = instructions("flip", new Set(["spatula_touches_griddle", "blade_under_pancake"]));
  assert.deepEqual(shown.steps.map((s) => s.current), [false, false, true, false]);
  shown = instructions("flip", new Set(["blade_under_pancake", "pancake_lifted", "pancake_turned"]));
  assert.deepEqual(shown.steps.map((s) => s.done), [true, true, true, true]);
  assert.equal(shown.steps.some((s) => s.current), false);
});

test("an unknown phase still says something", () => {
  assert.deepEqual(instructions("juggle", new Set()), { title: "Phase: juggle", steps: [] });
  assert.equal(instructions(undefined, new Set()).title, "Waiting for the kitchen");
});

test("labels read as words", () => {
  assert.equal(eventLabel("cup_grasped"), "cup grasped");
  assert.equal(
    alertText({ segment: "flip", t: 3.21, score: 0.834, threshold: 0.5 }),
    "flip predicted to fail at 3.2 s (score 0.834 > 0.5)",
  );
  assert.equal(
    alertText({ segment: "flip", t: 9.7, score: 0.0041234, threshold: 0.0000372 }),
    "flip predicted to fail at 9.7 s (score 0.00412 > 3.72e-5)",
  );
  assert.equal(formatScore(null), "–");
  assert.equal(formatScore(0), "0");
  assert.equal(formatScore(12.345), "12.3");
  assert.equal(connectionText({ state: "open", latency: 0.0123 }), "connected · 12 ms");
  assert.equal(connectionText({ state: "waiting", delay: 2 }), "reconnecting in 2.0 s");
  assert.equal(connectionText({ state: "closed" }), "disconnected");
});

test("the outcome reads as a headline and one line per phase", () => {
  const good = outcomeSummary({ outcome: "ok", status: "complete", results: { flip: "ok" }, score: 100 });
  assert.deepEqual(good, { headline: "Well done!", lines: ["flip: ok"], good: true });
  const bad = outcomeSummary({
    outcome: "failed",
    status: "complete",
    results: { pour: "ok", flip: "pushed_off" },
    reason: null,
  });
  assert.deepEqual(bad.lines, ["pour: ok", "flip: pushed off"]);
  assert.equal(bad.good, false);
  assert.equal(outcomeSummary({ outcome: "failed", status: "aborted", reason: "left" }).headline, "Episode aborted");
});
