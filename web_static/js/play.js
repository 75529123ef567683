// The play page: the lobby, then the game (viewer, HUD, inputs at 60 Hz, reconnecting connection).
//
// The session (id, token, URLs) is kept in sessionStorage, so a page reload resumes it: the page
// reconnects with the token and the server gives the control seat back.

import { getJSON, request } from "./api.js";
import { resolveWsUrl, SessionConnection } from "./connection.js";
import { byId, clockTime, el, fillMapping } from "./dom.js";
import { SessionFeed } from "./feed.js";
import { alertText, connectionText, eventLabel, formatScore, formatSeconds, instructions, outcomeSummary } from "./hud.js";
import { GamepadDevice, KeyboardDevice, MouseDevice } from "./input/devices.js";
import { GAMEPAD_BINDINGS } from "./input/gamepad.js";
import { KEY_BINDINGS } from "./input/keyboard.js";
import { MOUSE_BINDINGS } from "./input/mouse.js";
import { ReplayDevice } from "./input/replay.js";
import { HandTarget } from "./input/target.js";
import { XRDevice, xrMode } from "./input/webxr.js";
import { clearViewer, showViewer } from "./viewer.js";
import { addTwists } from "./pose.js";
import { poseMessage, resetMessage } from "./protocol.js";

const STORAGE_KEY = "pancake.session";

const page = {
  config: null,
  session: null, // {session_id, token, episode_id, ws_url, viewer_url, nickname, device, phase}
  connection: null,
  feed: new SessionFeed(),
  target: null,
  needsSync: true, // place the target at the hand on the next state
  seq: 0,
  lastTick: null,
  devices: null,
  xr: null,
  replay: new ReplayDevice(),
  statusLog: [], // the connection's states, oldest first (the last 50)
};

// Exposed for the browser tests and for curious players: views of the page's state, and a way to
// drop the connection as a network failure would (it then reconnects by itself).
window.pancake = {
  get state() {
    return page.feed.state;
  },
  get target() {
    return page.target?.ready ? page.target.pose : null;
  },
  get connectionState() {
    return page.connection?.state ?? "closed";
  },
  get sessionId() {
    return page.session?.session_id ?? null;
  },
  get poseCount() {
    return page.seq;
  },
  get statusLog() {
    return [...page.statusLog];
  },
  drop() {
    page.connection?.drop();
  },
  /** Play a command list ([{position, quaternion, grip}], `pancake play`'s command file form too), one
   * command per 1/60 s of simulated time, instead of the live devices; resolves with the number played. */
  replay(commands) {
    return page.replay.start(commands, 1 / page.config.pose_rate_hz);
  },
};

function storedSession() {
  try {
    return JSON.parse(sessionStorage.getItem(STORAGE_KEY));
  } catch {
    return null;
  }
}

// --- lobby ---------------------------------------------------------------------------------------

function showLobby(message = null) {
  byId("game").hidden = true;
  byId("lobby").hidden = false;
  byId("connection").hidden = true;
  const error = byId("lobby-error");
  error.hidden = !message;
  error.textContent = message ?? "";
}

async function startSession(event) {
  event.preventDefault();
  const form = byId("lobby-form");
  if (!form.reportValidity()) return;
  const body = {
    nickname: byId("nickname").value.trim(),
    consent: byId("consent").checked,
    device: byId("device").value,
    phase: form.elements.phase.value,
  };
  const button = byId("start");
  button.disabled = true;
  try {
    const created = await request("POST", "/api/sessions", { body });
    page.session = { ...created, nickname: body.nickname, device: body.device, phase: body.phase };
    sessionStorage.setItem(STORAGE_KEY, JSON.stringify(page.session));
    enterGame();
  } catch (err) {
    const wait = err.retryAfter ? ` Try again in ${err.retryAfter} s.` : "";
    showLobby(`Could not start a game: ${err.message}.${wait}`);
  } finally {
    button.disabled = false;
  }
}

// --- game ----------------------------------------------------------------------------------------

function enterGame() {
  byId("lobby").hidden = true;
  byId("game").hidden = false;
  byId("connection").hidden = false;
  showViewer(byId("viewer"), byId("viewer-note"), page.session.viewer_url);
  page.feed = new SessionFeed();
  page.needsSync = true;
  page.connection?.close();
  page.connection = new SessionConnection(resolveWsUrl(page.session.ws_url, location.href), {
    token: page.session.token,
    device: page.session.device,
    protocolVersion: page.config.protocol_version,
    onMessage,
    onStatus,
  });
  page.connection.connect();
  renderAll();
}

function onStatus(status) {
  if (page.statusLog.at(-1) !== status.state) page.statusLog = [...page.statusLog, status.state].slice(-50);
  const badge = byId("connection");
  badge.dataset.state = status.state;
  badge.textContent = connectionText(status);
  if (status.state === "closed" && status.error) endSession(status.error);
}

function endSession(error) {
  sessionStorage.removeItem(STORAGE_KEY);
  page.session = null;
  page.connection = null;
  clearViewer(byId("viewer"), byId("viewer-note"));
  const why = error.code === "controller_taken" ? "this game is being played in another tab" : error.message;
  showLobby(`Your game has ended: ${why}. Start a new one.`);
}

function onMessage(message) {
  const changed = page.feed.apply(message);
  if (message.type === "welcome") {
    if (message.viewer_url && message.viewer_url !== page.session.viewer_url) {
      page.session.viewer_url = message.viewer_url;
      showViewer(byId("viewer"), byId("viewer-note"), message.viewer_url);
    }
    page.session.episode_id = message.episode_id;
    sessionStorage.setItem(STORAGE_KEY, JSON.stringify(page.session));
  }
  if (changed.has("episode")) {
    page.needsSync = true;
    byId("outcome").hidden = true;
    byId("alert-banner").hidden = true;
  }
  if (message.type === "state" && page.needsSync) {
    page.target.reset(message.hand);
    page.needsSync = false;
  }
  if (message.type === "outcome" && page.replay.active) {
    page.replay.stop(); // the episode is judged: later commands would play into nothing
  }
  if (message.type === "state" && page.replay.active) {
    // A replay is paced by the simulation's clock: the next command goes out as soon as it is due.
    const due = page.replay.at(message.t);
    if (due?.fresh) {
      page.target.place(due.command);
      sendPose(due.command.grip);
    }
  }
  if (message.type === "error") console.warn(`server: ${message.code}: ${message.message}`);
  if (changed.has("history")) {
    byId("outcome").hidden = true; // the server sends it again if the episode is over
    byId("alert-banner").hidden = true;
  }
  const lists = changed.has("episode") || changed.has("history");
  if (lists || changed.has("state") || changed.has("event")) renderHud();
  if (lists || changed.has("event")) renderEvents();
  if (lists || changed.has("alert")) renderAlerts(changed.has("alert"));
  if (changed.has("outcome")) renderOutcome();
  if (changed.has("state")) renderScore();
}

// --- rendering -----------------------------------------------------------------------------------

function renderAll() {
  renderHud();
  renderEvents();
  renderAlerts(false);
  renderScore();
}

function renderHud() {
  const state = page.feed.state;
  const shown = instructions(state?.phase, page.feed.phaseSeen);
  byId("phase-title").textContent = shown.title;
  byId("steps").replaceChildren(
    ...shown.steps.map((s) =>
      el("li", { class: s.done ? "done" : s.current ? "current" : null }, s.done ? `✓ ${s.text}` : s.text),
    ),
  );
  byId("held").textContent = !state || state.held === "none" ? "nothing" : state.held;
  byId("sim-time").textContent = formatSeconds(state?.t ?? 0);
}

function renderEvents() {
  byId("events").replaceChildren(
    ...page.feed.events
      .slice()
      .reverse()
      .map((e) => el("li", { dataset: { kind: e.kind } }, el("time", {}, formatSeconds(e.t)), " ", eventLabel(e.kind))),
  );
}

function renderAlerts(fresh) {
  const alerts = page.feed.alerts;
  byId("alerts").replaceChildren(
    ...alerts
      .slice()
      .reverse()
      .map((a) => el("li", {}, el("time", {}, clockTime(a.receivedAt)), " ", alertText(a))),
  );
  const banner = byId("alert-banner");
  if (fresh && alerts.length) {
    const latest = alerts[alerts.length - 1];
    banner.replaceChildren(
      el("strong", {}, "⚠ Careful! "),
      alertText(latest),
      el("time", {}, ` · ${clockTime(latest.receivedAt)}`),
    );
    banner.hidden = false;
  }
}

function renderScore() {
  const score = page.feed.state?.score;
  byId("score").textContent = formatScore(score);
  const bar = byId("score-bar");
  const threshold = page.feed.threshold;
  // Full bar at the alert threshold once it is known (from the first alert), else at 1.
  const fraction = score == null ? 0 : Math.min(1, Math.max(0, score / (threshold ?? 1)));
  bar.style.width = `${(fraction * 100).toFixed(1)}%`;
  bar.dataset.level = fraction > 0.8 ? "high" : fraction > 0.5 ? "mid" : "low";
}

function renderOutcome() {
  const outcome = page.feed.outcome;
  const summary = outcomeSummary(outcome);
  byId("outcome-headline").textContent = summary.headline;
  byId("outcome-score").textContent = String(outcome.score);
  byId("outcome-lines").replaceChildren(...summary.lines.map((line) => el("li", {}, line)));
  byId("outcome").dataset.good = String(summary.good);
  byId("outcome").hidden = false;
}

function renderTarget() {
  const t = page.target;
  byId("target").textContent = t.ready
    ? `${t.position.map((v) => v.toFixed(3)).join(", ")} m${t.clamped ? " (at the edge)" : ""}`
    : "–";
}

// --- inputs: one pose message every 1/60 s --------------------------------------------------------

function tick() {
  const now = performance.now() / 1000;
  const dt = page.lastTick === null ? 0 : now - page.lastTick;
  page.lastTick = now;
  const { keyboard, mouse, gamepad } = page.devices;
  const target = page.target;
  if (!target.ready || !page.connection?.open || page.replay.active) return;
  if (page.xr?.target) {
    target.place(page.xr.target);
  } else {
    target.advance(addTwists(keyboard.twist, gamepad.twist), dt);
    const { dp, dr } = mouse.take();
    target.nudge(dp, dr);
  }
  sendPose(Math.max(keyboard.grip, gamepad.grip, page.xr?.grip ?? 0));
}

function sendPose(grip) {
  page.connection.send(poseMessage(page.seq++, performance.now() / 1000, page.target.pose, grip));
  renderTarget();
}

async function setUpXR() {
  const mode = await xrMode();
  const button = byId("xr-start");
  if (!mode) return;
  page.xr = new XRDevice(
    () => page.target.pose,
    () => (button.textContent = "Enter VR / AR"),
  );
  button.hidden = false;
  button.addEventListener("click", async () => {
    if (page.xr.active) {
      page.xr.stop();
      return;
    }
    try {
      await page.xr.start(mode);
      button.textContent = "Leave VR / AR";
    } catch (err) {
      byId("input-status").textContent = `WebXR could not start: ${err.message}`;
    }
  });
}

function showHelp() {
  const keys = KEY_BINDINGS.filter((b) => !b.code.startsWith("Arrow"));
  fillMapping(byId("key-help"), "Keyboard (arrows move too; Shift: slow)", [
    ...keys,
    { label: "Shift", does: "hold for slow, precise moves" },
  ]);
  fillMapping(byId("mouse-help"), "Mouse, on the pad", MOUSE_BINDINGS);
  fillMapping(byId("gamepad-help"), "Gamepad", GAMEPAD_BINDINGS);
}

// --- start ----------------------------------------------------------------------------------------

async function main() {
  showHelp();
  try {
    page.config = await getJSON("/api/client-config");
  } catch (err) {
    showLobby(`The server does not answer: ${err.message}`);
    return;
  }
  page.target = new HandTarget({ lo: page.config.workspace_lo, hi: page.config.workspace_hi });
  const status = byId("input-status");
  page.devices = {
    keyboard: new KeyboardDevice(window),
    mouse: new MouseDevice(byId("pad")),
    gamepad: new GamepadDevice((id) => (status.textContent = id ? `gamepad: ${id}` : "keyboard and mouse ready")),
  };
  setInterval(tick, 1000 / page.config.pose_rate_hz);
  setUpXR();

  byId("lobby-form").addEventListener("submit", startSession);
  byId("play-again").addEventListener("click", () => {
    page.connection?.send(resetMessage());
    byId("outcome").hidden = true;
  });
  byId("reset").addEventListener("click", () => page.connection?.send(resetMessage()));
  byId("leave").addEventListener("click", async () => {
    const session = page.session;
    page.connection?.close();
    sessionStorage.removeItem(STORAGE_KEY);
    page.session = null;
    clearViewer(byId("viewer"), byId("viewer-note"));
    showLobby();
    try {
      await request("DELETE", `/api/sessions/${session.session_id}`, {
        headers: { Authorization: `Bearer ${session.token}` },
      });
    } catch (err) {
      console.warn(`ending the session: ${err.message}`);
    }
  });
  byId("alert-banner").addEventListener("click", () => (byId("alert-banner").hidden = true));

  page.session = storedSession();
  if (page.session?.token && page.session?.ws_url) enterGame();
  else showLobby();
}

main();
