// The watch page: every live session with its viewer, phase, live score, alerts and events, followed
// over a spectator WebSocket (hello without a token). The list is refreshed every few seconds.

import { getJSON } from "./api.js";
import { resolveWsUrl, SessionConnection } from "./connection.js";
import { byId, clockTime, el } from "./dom.js";
import { SessionFeed } from "./feed.js";
import { alertText, connectionText, eventLabel, formatScore, formatSeconds, instructions } from "./hud.js";
import { showViewer } from "./viewer.js";

/** Seconds between refreshes of the list of live sessions. */
const REFRESH_S = 3;
/** Events shown per card. */
const EVENTS_SHOWN = 6;

const cards = new Map(); // session_id -> {card, connection, feed, parts}

function createCard(info) {
  const parts = {
    title: el("h2", {}, info.nickname),
    meta: el("span", { class: "hint" }, `${info.device} · ${info.phase}`),
    connection: el("span", { class: "hint" }, "connecting…"),
    phase: el("p", { class: "status-line" }, "Waiting for the kitchen"),
    score: el("p", { class: "status-line" }, "Live score: –"),
    alerts: el("ul", { class: "alerts" }),
    events: el("ol", { class: "events", reversed: true }),
    viewer: el("iframe", { title: `${info.nickname}'s kitchen`, hidden: true }),
    viewerNote: el("p", { class: "hint", hidden: true }),
  };
  const card = el(
    "article",
    { class: "card session-card", dataset: { session: info.session_id } },
    el("header", {}, parts.title, parts.meta),
    parts.viewer,
    parts.viewerNote,
    parts.phase,
    parts.score,
    parts.alerts,
    parts.events,
    parts.connection,
  );
  showViewer(parts.viewer, parts.viewerNote, info.viewer_url);
  const feed = new SessionFeed();
  const connection = new SessionConnection(resolveWsUrl(info.ws_url, location.href), {
    device: "generic",
    onMessage: (message) => render(parts, feed, feed.apply(message)),
    onStatus: (status) => (parts.connection.textContent = connectionText(status)),
  });
  connection.connect();
  return { card, connection, feed, parts };
}

function render(parts, feed, changed) {
  const state = feed.state;
  const lists = changed.has("episode") || changed.has("history");
  if (lists || changed.has("state") || changed.has("event")) {
    const shown = instructions(state?.phase, feed.phaseSeen);
    const current = shown.steps.find((s) => s.current);
    parts.phase.textContent = `${shown.title}${current ? ` — ${current.text}` : ""} · ${formatSeconds(state?.t ?? 0)}`;
    const score = state?.score;
    parts.score.textContent = `Live score: ${formatScore(score)}`;
  }
  if (lists || changed.has("event")) {
    parts.events.replaceChildren(
      ...feed.events
        .slice(-EVENTS_SHOWN)
        .reverse()
        .map((e) => el("li", {}, el("time", {}, formatSeconds(e.t)), " ", eventLabel(e.kind))),
    );
  }
  if (lists || changed.has("alert")) {
    parts.alerts.replaceChildren(
      ...feed.alerts
        .slice()
        .reverse()
        .map((a) => el("li", {}, el("time", {}, clockTime(a.receivedAt)), " ", alertText(a))),
    );
  }
  if (changed.has("outcome")) {
    parts.phase.textContent = `Finished: ${feed.outcome.outcome} · score ${feed.outcome.score}`;
  }
}

async function refresh() {
  const status = byId("watch-status");
  let sessions;
  try {
    sessions = await getJSON("/api/sessions");
  } catch (err) {
    status.textContent = `Cannot list the games: ${err.message}`;
    return;
  }
  const live = new Set(sessions.map((s) => s.session_id));
  for (const [id, entry] of cards) {
    if (!live.has(id)) {
      entry.connection.close();
      entry.card.remove();
      cards.delete(id);
    }
  }
  for (const info of sessions) {
    if (!cards.has(info.session_id)) {
      const entry = createCard(info);
      cards.set(info.session_id, entry);
      byId("sessions").append(entry.card);
    }
  }
  status.textContent = sessions.length
    ? `${sessions.length} game${sessions.length === 1 ? "" : "s"} live`
    : "Nobody is cooking right now. Start a game on the Play page!";
}

refresh();
setInterval(refresh, REFRESH_S * 1000);
