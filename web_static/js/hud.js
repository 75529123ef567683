// What the heads-up display says: step-by-step instructions from the session's phase and the events
// seen so far, and readable labels of events, outcomes and alerts. Pure functions, no DOM.
//
// Phases are State.phase values (server/protocol.py): grasp_cup, pour, cook, grasp_spatula, flip, done.
// Events are sim.episode.EventKind values.

/** Per phase: a title and its steps; a step is done once one of its `doneBy` events has been seen. */
export const PHASE_GUIDE = Object.freeze({
  grasp_cup: {
    title: "Grasp the cup",
    steps: [
      { text: "Move the open hand beside the cup of batter (front of the counter, −y)", doneBy: ["cup_grasped"] },
      { text: "Close the hand round it (Space, G, trigger or pinch)", doneBy: ["cup_grasped"] },
    ],
  },
  pour: {
    title: "Pour the batter",
    steps: [
      { text: "Lift the cup over the middle of the griddle", doneBy: ["pour_started"] },
      { text: "Tilt the cup to pour, low and slowly", doneBy: ["pour_started"] },
      { text: "Set the cup upright once the batter is out", doneBy: ["pour_stopped"] },
      { text: "Put the cup down beside the griddle and open the hand", doneBy: ["cup_released"] },
    ],
  },
  cook: {
    title: "Let it cook",
    steps: [{ text: "Wait until the pancake forms", doneBy: ["pancake_formed"] }],
  },
  grasp_spatula: {
    title: "Take the spatula",
    steps: [
      { text: "Turn the hand so the fingers cross the handle (behind the griddle, +y, left)", doneBy: ["spatula_grasped"] },
      { text: "Lower the open hand onto the handle and close it", doneBy: ["spatula_grasped"] },
    ],
  },
  flip: {
    title: "Flip the pancake",
    steps: [
      { text: "Lower the blade flat onto the griddle", doneBy: ["spatula_touches_griddle", "blade_under_pancake"] },
      { text: "Slide the blade under the pancake", doneBy: ["blade_under_pancake"] },
      { text: "Lift the pancake", doneBy: ["pancake_lifted"] },
      { text: "Turn it over onto the griddle", doneBy: ["pancake_turned", "pancake_landed"] },
    ],
  },
  done: {
    title: "Done",
    steps: [{ text: "See your result, then play again", doneBy: [] }],
  },
});

/** The instructions for `phase` given the Set of event kinds seen this episode:
 * {title, steps: [{text, done, current}]}; the first step not done is the current one. */
export function instructions(phase, seen) {
  const guide = PHASE_GUIDE[phase] ?? { title: phase ? `Phase: ${phase}` : "Waiting for the kitchen", steps: [] };
  let current = false;
  const steps = guide.steps.map((step) => {
    const done = step.doneBy.some((kind) => seen.has(kind));
    const isCurrent = !done && !current;
    if (isCurrent) current = true;
    return { text: step.text, done, current: isCurrent };
  });
  return { title: guide.title, steps };
}

/** An event kind as words: "cup_grasped" -> "cup grasped". */
export function eventLabel(kind) {
  return String(kind).replaceAll("_", " ");
}

/** Simulated time (s) as text: "12.3 s". */
export function formatSeconds(t) {
  return `${Number(t).toFixed(1)} s`;
}

/** A detector score as text with three significant digits (eq. 10's scores are often small). */
export function formatScore(x) {
  if (x === null || x === undefined || !Number.isFinite(x)) return "–";
  if (x === 0) return "0";
  return Math.abs(x) >= 0.001 ? String(Number(x.toPrecision(3))) : x.toExponential(2);
}

/** An alert's headline: which segment is predicted to fail, when, and by how much. */
export function alertText(alert) {
  return (
    `${alert.segment} predicted to fail at ${formatSeconds(alert.t)} ` +
    `(score ${formatScore(alert.score)} > ${formatScore(alert.threshold)})`
  );
}

/** The outcome as a headline and one line per phase ({headline, lines}). */
export function outcomeSummary(outcome) {
  const good = outcome.outcome === "ok";
  const headline = good ? "Well done!" : outcome.status === "aborted" ? "Episode aborted" : "Not this time";
  const lines = Object.entries(outcome.results ?? {}).map(([phase, result]) => `${phase}: ${eventLabel(result)}`);
  if (outcome.reason) lines.push(`reason: ${outcome.reason}`);
  return { headline, lines, good };
}

/** Connection state and latency as text: "connected · 12 ms". */
export function connectionText({ state, latency = null, delay = null }) {
  if (state === "open") return latency === null ? "connected" : `connected · ${Math.round(latency * 1000)} ms`;
  if (state === "waiting") return `reconnecting in ${delay?.toFixed(1) ?? "?"} s`;
  if (state === "connecting") return "connecting…";
  return "disconnected";
}
