// Messages of the game-session WebSocket (server/protocol.py is the contract): builders for what the
// client sends and a check of what it receives. SI units, world frame z up, quaternions wxyz.

/** The protocol version this client speaks (server/protocol.py PROTOCOL_VERSION). */
export const PROTOCOL_VERSION = 1;

/** Server message types this client understands. */
export const SERVER_TYPES = Object.freeze(["welcome", "state", "event", "alert", "outcome", "error", "pong"]);

/** First message of a connection: with a token it asks for control, without one it spectates. */
export function helloMessage({ token = null, device = "generic", protocolVersion = PROTOCOL_VERSION } = {}) {
  const message = { type: "hello", protocol_version: protocolVersion, device };
  if (token) message.token = token;
  return message;
}

/** A target for the hand: `seq` increases per connection, `clientTime` in s, grip in [0, 1]. */
export function poseMessage(seq, clientTime, pose, grip) {
  return {
    type: "pose",
    seq,
    client_time: clientTime,
    position: pose.position,
    quaternion: pose.quaternion,
    grip: Math.min(1, Math.max(0, grip)),
  };
}

/** End the episode (aborted if unfinished) and start a new one: "play again". */
export function resetMessage() {
  return { type: "reset" };
}

/** Latency probe, answered by a pong that echoes `clientTime` (s). */
export function pingMessage(clientTime) {
  return { type: "ping", client_time: clientTime };
}

/** The parsed server message, or a thrown Error naming what is wrong with `text`. */
export function parseServerMessage(text) {
  let message;
  try {
    message = JSON.parse(text);
  } catch (err) {
    throw new Error(`server sent text that is not JSON: ${String(text).slice(0, 80)}`);
  }
  if (message === null || typeof message !== "object" || !SERVER_TYPES.includes(message.type)) {
    throw new Error(`server sent an unknown message type: ${JSON.stringify(message?.type)}`);
  }
  return message;
}
