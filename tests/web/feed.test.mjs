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
  assert.deepEqual([...feed.apply(welcome("e1"))], ["episode"]);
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

test("a new episode (after play again) starts a clean feed; a reconnect to the same one keeps it", () => {
  const feed = new SessionFeed();
  feed.apply(welcome("e1"));
  feed.apply(event("episode_started"));
  feed.apply(event("cup_grasped", 1));
  assert.deepEqual([...feed.apply(welcome("e1"))], []); // reconnected: same episode, nothing lost
  assert.equal(feed.events.length, 2);
  assert.deepEqual([...feed.apply(event("episode_started"))].sort(), ["episode", "event"]);
  assert.deepEqual(feed.events.map((e) => e.kind), ["episode_started"]);
  assert.equal(feed.seen.has("cup_grasped"), false);
  feed.apply(event("cup_grasped", 1));
  assert.deepEqual([...feed.apply(welcome("e2"))], ["episode"]);
  assert.equal(feed.events.length, 0);
});

test("the feed keeps at most MAX_ITEMS events", () => {
  const feed = new SessionFeed();
  for (let i = 0; i < MAX_ITEMS + 5; i++) feed.apply(event("target_clamped", i));
  assert.equal(feed.events.length, MAX_ITEMS);
  assert.equal(feed.events[0].t, 5);
});
