// What a client knows of a session from the server's messages: the episode, the latest state, the
// events and alerts of this episode, and the outcome. Shared by the play and watch pages; no DOM.

/** Events and alerts kept per episode (the oldest go first). */
export const MAX_ITEMS = 200;

export class SessionFeed {
  constructor() {
    this.sessionId = null;
    this.role = null;
    this.viewerUrl = null;
    this.episodeId = null;
    this.clear();
  }

  /** Forget the episode's events, alerts, state and outcome (a new episode began). */
  clear() {
    this.state = null;
    this.events = [];
    this.seen = new Set(); // event kinds of this episode
    this.phaseSeen = new Set(); // event kinds since the task entered its current phase
    this.alerts = [];
    this.outcome = null;
    this.threshold = null;
  }

  /** Take one server message; returns what changed: a Set of "episode", "history", "state", "event",
   * "alert", "outcome", "error" (the page redraws just those). After every welcome the server sends
   * the episode's events, alerts and outcome so far, so a welcome starts the lists afresh ("history");
   * it is a new episode ("episode") when it names another one, or at an episode_started event. */
  apply(message, receivedAt = new Date()) {
    const changed = new Set();
    switch (message.type) {
      case "welcome":
        this.sessionId = message.session_id;
        this.role = message.role;
        this.viewerUrl = message.viewer_url;
        this.clear();
        changed.add("history");
        if (message.episode_id !== this.episodeId) {
          this.episodeId = message.episode_id;
          changed.add("episode");
        }
        break;
      case "state":
        // A phase the task enters (again: a spatula put down unused is to be taken again) starts its
        // steps afresh. The first state after a welcome keeps what the history told.
        if (this.state !== null && message.phase !== this.state.phase) this.phaseSeen = new Set();
        this.state = message;
        changed.add("state");
        break;
      case "event":
        if (message.kind === "episode_started" && (this.events.length || this.outcome)) {
          this.clear();
          changed.add("episode");
        }
        this.events.push({ ...message, receivedAt });
        this.events = this.events.slice(-MAX_ITEMS);
        this.seen.add(message.kind);
        this.phaseSeen.add(message.kind);
        changed.add("event");
        break;
      case "alert":
        this.alerts.push({ ...message, receivedAt });
        this.alerts = this.alerts.slice(-MAX_ITEMS);
        this.threshold = message.threshold;
        changed.add("alert");
        break;
      case "outcome":
        this.outcome = message;
        this.episodeId = message.episode_id;
        changed.add("outcome");
        break;
      case "error":
        changed.add("error");
        break;
      default:
        break;
    }
    return changed;
  }
}
