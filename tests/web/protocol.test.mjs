// Message builders and parsing of web_static/js/protocol.js, and the reconnect helpers of connection.js.
import assert from "node:assert/strict";
import { test } from "node:test";

import { backoffDelay, resolveWsUrl, smooth } from "../../web_static/js/connection.js";
import {
  helloMessage,
  parseServerMessage,
  pingMessage,
  poseMessage,
  PROTOCOL_VERSION,
  resetMessage,
} from "../../web_static/js/protocol.js";

test("hello asks for control with a token and spectates without one", () => {
  assert.deepEqual(helloMessage({ token: "t0k", device: "keyboard" }), {
    type: "hello",
    protocol_version: PROTOCOL_VERSION,
    device: "keyboard",
    token: "t0k",
  });
  assert.equal("token" in helloMessage(), false);
});

test("a pose message carries the target, the sequence number and a clamped grip", () => {
  const pose = { position: [0.1, 0, 0.2], quaternion: [1, 0, 0, 0] };
  assert.deepEqual(poseMessage(7, 1.5, pose, 1.2), {
    type: "pose",
    seq: 7,
    client_time: 1.5,
    position: [0.1, 0, 0.2],
    quaternion: [1, 0, 0, 0],
    grip: 1,
  });
  assert.equal(poseMessage(0, 0, pose, -1).grip, 0);
  assert.deepEqual(resetMessage(), { type: "reset" });
  assert.deepEqual(pingMessage(2), { type: "ping", client_time: 2 });
});

test("server messages are parsed, and garbage is refused with a readable reason", () => {
  assert.equal(parseServerMessage('{"type": "pong", "client_time": 1, "server_time": 2}').type, "pong");
  assert.throws(() => parseServerMessage("not json"), /not JSON/);
  assert.throws(() => parseServerMessage('{"type": "shout"}'), /unknown message type: "shout"/);
  assert.throws(() => parseServerMessage("null"), /unknown message type/);
});

test("reconnect delays grow exponentially to a cap, with bounded jitter", () => {
  const none = { random: () => 0 };
  assert.deepEqual([0, 1, 2, 3].map((a) => backoffDelay(a, none)), [0.5, 1, 2, 4]);
  assert.equal(backoffDelay(20, none), 10);
  assert.equal(backoffDelay(0, { random: () => 0.999999, jitter: 0.25 }) <= 0.625, true);
  assert.equal(backoffDelay(-3, none), 0.5);
});

test("WebSocket URLs resolve against the page, wss behind https", () => {
  assert.equal(resolveWsUrl("/ws/sessions/abc", "http://127.0.0.1:8000/"), "ws://127.0.0.1:8000/ws/sessions/abc");
  assert.equal(resolveWsUrl("/ws/sessions/abc", "https://kitchen.example/play"), "wss://kitchen.example/ws/sessions/abc");
  assert.equal(resolveWsUrl("ws://other:1/ws/x", "https://kitchen.example/"), "ws://other:1/ws/x");
  assert.throws(() => resolveWsUrl("ftp://x/y", "http://a/"), /not a WebSocket URL/);
});

test("latency is smoothed, starting from the first sample", () => {
  assert.equal(smooth(null, 0.05), 0.05);
  assert.ok(Math.abs(smooth(0.05, 0.15, 0.5) - 0.1) < 1e-12);
});
