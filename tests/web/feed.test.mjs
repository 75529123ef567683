// The session feed of web_static/js/feed.js: what a client keeps from the server's messages.
import assert from "node:assert/strict";
import { test } from "node:test";

import { MAX_ITEMS, SessionFeed } from "../../web_static/js/feed.js";

const welcome = (episode) => ({
  type: "welcome",
  protocol_version: 1,
  session_id: "s1",
  episode_id: episode,
  role: "controller",
  state_rate_hz: 30,
  viewer_url: "/viewer/s1/",
});
const event = (kind, t = 0) => ({ type: "event", kind, t, frame_index: Math.round(t * 60), data: {} });

test("events, alerts and the outcome accumulate for the episode", () => {
  const feed = new SessionFeed();
  assert.ok(feed.apply(welcome("e1")).has("episode"));
  feed.apply(event("episode_started"));
  feed.apply(event("spatula_grasped", 1));
  const alert = { type: "alert", segment: "flip", t: 2, frame_index: 120, score: 0.9, threshold: 0.6, position: [0, 0, 0.1] };
  assert.deepEqual([...feed.apply(alert)], ["alert"]);
  assert.equal(feed.threshold, 0.6);
  assert.deepEqual(feed.events.map((e) => e.kind), ["episode_started", "spatula_grasped"]);
  assert.ok(feed.seen.has("spatula_grasped"));
  feed.apply({ type: "outcome", episode_id: "e1", status: "complete", outcome: "failed", results: {}, score: 0 });
  assert.equal(feed.outcome.outcome, "failed");
  assert.equal(feed.role, "controller");
});

test("a new episode (after play again) starts a clean feed; a reconnect gets the history again", () => {
  const feed = new SessionFeed();
  assert.deepEqual([...feed.apply(welcome("e1"))].sort(), ["episode", "history"]);
  feed.apply(event("episode_started"));
  feed.apply(event("cup_grasped", 1));
  // Reconnected to the same episode: the lists start afresh, the server sends what happened so far.
  assert.deepEqual([...feed.apply(welcome("e1"))], ["history"]);
  assert.equal(feed.events.length, 0);
  feed.apply(event("episode_started"));
  feed.apply(event("cup_grasped", 1));
  assert.deepEqual(feed.events.map((e) => e.kind), ["episode_started", "cup_grasped"]); // no duplicates
  // Play again: the next episode_started clears the old episode's events.
  assert.deepEqual([...feed.apply(event("episode_started", 0))].sort(), ["episode", "event"]);
  assert.deepEqual(feed.events.map((e) => e.kind), ["episode_started"]);
  assert.equal(feed.seen.has("cup_grasped"), false);
  assert.deepEqual([...feed.apply(welcome("e2"))].sort(), ["episode", "history"]);
  assert.equal(feed.events.length, 0);
});

test("the steps of a phase count only the events since the task entered it", () => {
  const feed = new SessionFeed();
  const state = (phase, t) => ({ type: "state", t, phase });
  feed.apply(welcome("e1"));
  feed.apply(event("spatula_grasped", 1)); // history, before the first state: kept
  feed.apply(state("flip", 1.1));
  assert.ok(feed.phaseSeen.has("spatula_grasped"));
  feed.apply(event("spatula_touches_griddle", 2));
  feed.apply(event("spatula_released", 3));
  feed.apply(state("grasp_spatula", 3.1)); // put down unused: take it again, steps afresh
  assert.equal(feed.phaseSeen.size, 0);
  assert.ok(feed.seen.has("spatula_grasped")); // the episode still remembers
  feed.apply(state("grasp_spatula", 3.2));
  feed.apply(event("spatula_grasped", 4));
  assert.deepEqual([...feed.phaseSeen], ["spatula_grasped"]);
});

test("the feed keeps at most MAX_ITEMS events", () => {
  const feed = new SessionFeed();
  for (let i = 0; i < MAX_ITEMS + 5; i++) feed.apply(event("target_clamped", i));
  assert.equal(feed.events.length, MAX_ITEMS);
  assert.equal(feed.events[0].t, 5);
});
