// One WebSocket to a game session that reconnects by itself with exponential backoff, says hello
// (with the control token when it has one), measures latency by ping/pong and reports its state.

import { helloMessage, parseServerMessage, pingMessage } from "./protocol.js";

/** Delay before reconnect attempt `attempt` (0 for the first), s: base * 2^attempt, capped, with
 * up to `jitter` of it added at random (`random` in [0, 1)) so many clients do not retry together. */
export function backoffDelay(attempt, { base = 0.5, max = 10, jitter = 0.25, random = Math.random } = {}) {
  const delay = Math.min(max, base * 2 ** Math.max(0, attempt));
  return delay * (1 + jitter * random());
}

/** An absolute ws:// or wss:// URL for `wsUrl` (absolute, or a path such as /ws/sessions/ID),
 * relative to the page at `pageUrl` (wss when the page is https). */
export function resolveWsUrl(wsUrl, pageUrl) {
  const url = new URL(wsUrl, pageUrl);
  if (url.protocol === "http:") url.protocol = "ws:";
  if (url.protocol === "https:") url.protocol = "wss:";
  if (url.protocol !== "ws:" && url.protocol !== "wss:") {
    throw new Error(`not a WebSocket URL: ${wsUrl}`);
  }
  return url.href;
}

/** Exponentially weighted mean: the latency shown does not jump with every sample. */
export function smooth(previous, sample, weight = 0.2) {
  return previous === null ? sample : previous + weight * (sample - previous);
}

/** Error codes after which reconnecting cannot help. */
const FINAL_ERRORS = new Set(["session_ended", "not_authorised", "unsupported_version"]);
/** `controller_taken` right after a drop or a reload is the old socket not yet gone: retried this many
 * times (with the backoff) before it counts as final (the game is open in another tab). */
export const TAKEN_RETRIES = 5;

export class SessionConnection {
  /** `url`: the session's WebSocket URL; `token`: the control token (null to spectate);
   * `onMessage(message)`: every server message; `onStatus({state, attempt, delay, latency, error})`:
   * state is "connecting", "open", "waiting" (to reconnect), or "closed" (for good). */
  constructor(url, { token = null, device = "generic", protocolVersion, onMessage, onStatus } = {}) {
    this.url = url;
    this.token = token;
    this.device = device;
    this.protocolVersion = protocolVersion;
    this.onMessage = onMessage ?? (() => {});
    this.onStatus = onStatus ?? (() => {});
    this.socket = null;
    this.attempt = 0;
    this.latency = null; // s, round trip
    this.stopped = false;
    this.finalError = null;
    this.taken = 0; // controller_taken answers in a row
    this._timer = null;
    this._ping = null;
  }

  /** Whether poses can be sent now. */
  get open() {
    return this.socket?.readyState === WebSocket.OPEN;
  }

  connect() {
    this.stopped = false;
    this._status("connecting");
    const socket = new WebSocket(this.url);
    this.socket = socket;
    socket.addEventListener("open", () => {
      if (socket !== this.socket) return;
      this.send(helloMessage({ token: this.token, device: this.device, protocolVersion: this.protocolVersion }));
      this._ping = setInterval(() => this.send(pingMessage(performance.now() / 1000)), 1000);
      this._status("open");
    });
    socket.addEventListener("message", (event) => {
      if (socket !== this.socket) return;
      let message;
      try {
        message = parseServerMessage(event.data);
      } catch (err) {
        console.warn(err.message);
        return;
      }
      if (message.type === "pong") {
        this.latency = smooth(this.latency, performance.now() / 1000 - message.client_time);
        this._status("open");
      }
      if (message.type === "welcome") {
        // Only a welcome proves the session took us back: a socket that opens and is refused keeps
        // the backoff growing.
        this.attempt = 0;
        this.taken = 0;
      }
      if (message.type === "error" && message.code === "controller_taken") {
        this.taken += 1;
        if (this.taken > TAKEN_RETRIES) this.finalError = message;
      } else if (message.type === "error" && FINAL_ERRORS.has(message.code)) {
        this.finalError = message;
      }
      this.onMessage(message);
    });
    socket.addEventListener("close", () => {
      if (socket !== this.socket) return;
      clearInterval(this._ping);
      if (this.stopped || this.finalError) {
        this._status("closed", { error: this.finalError });
        return;
      }
      const delay = backoffDelay(this.attempt);
      this._status("waiting", { delay });
      this.attempt += 1;
      this._timer = setTimeout(() => this.connect(), delay * 1000);
    });
  }

  /** Send a message object if the socket is open; returns whether it was sent. */
  send(message) {
    if (!this.open) return false;
    this.socket.send(JSON.stringify(message));
    return true;
  }

  /** Drop the current socket (as a network failure would) and let the backoff reconnect it. */
  drop() {
    this.socket?.close(4000, "dropped by the client");
  }

  /** Close for good: no reconnect. */
  close() {
    this.stopped = true;
    clearTimeout(this._timer);
    clearInterval(this._ping);
    this.socket?.close(1000, "closed by the client");
    this._status("closed");
  }

  _status(state, extra = {}) {
    this.state = state;
    this.onStatus({ state, attempt: this.attempt, latency: this.latency, ...extra });
  }
}
