// The data page: the leaderboard, the datasets, and the episodes with outcome filters and downloads
// (Parquet, re-importable). Only named datasets are listed: episodes of players who did not consent
// belong to none.

import { getJSON, query } from "./api.js";
import { byId, el } from "./dom.js";

const SHARED_DATASET = "contributed";
const EPISODES_SHOWN = 500;

function cell(value, cls = null) {
  return el("td", { class: cls }, value);
}

function result(episode, phase) {
  const r = (episode.results ?? []).find((x) => x.phase === phase);
  if (!r) return cell("–");
  const text = r.outcome === "failed" && r.failure ? r.failure.replaceAll("_", " ") : r.outcome.replaceAll("_", " ");
  return cell(text, `outcome-${r.outcome}`);
}

async function loadLeaderboard() {
  const rows = await getJSON(`/api/leaderboard${query({ dataset: SHARED_DATASET })}`);
  byId("leaderboard").tBodies[0].replaceChildren(
    ...rows.map((r) =>
      el(
        "tr",
        {},
        cell(r.rank, "num"),
        cell(r.player),
        cell(r.pancakes, "num"),
        cell(r.perfect, "num"),
        cell(r.pours, "num"),
        cell(r.games, "num"),
        cell(`${Math.round(r.success_rate * 100)} %`, "num"),
      ),
    ),
  );
  byId("leaderboard-empty").hidden = rows.length > 0;
}

async function loadDatasets() {
  const rows = await getJSON("/api/datasets");
  byId("datasets").tBodies[0].replaceChildren(
    ...rows.map((d) =>
      el(
        "tr",
        {},
        cell(d.dataset),
        cell(d.complete, "num"),
        cell(d.aborted, "num"),
        cell(d.in_progress, "num"),
        cell(d.ok, "num"),
        cell(d.failed, "num"),
      ),
    ),
  );
  const select = byId("f-dataset");
  const names = new Set([SHARED_DATASET, ...rows.map((d) => d.dataset)]);
  const chosen = select.value;
  select.replaceChildren(...[...names].map((name) => el("option", { value: name }, name)));
  select.value = chosen;
}

async function loadEpisodes(event) {
  event?.preventDefault();
  const error = byId("episodes-error");
  const params = {
    dataset: byId("f-dataset").value,
    outcome: byId("f-outcome").value,
    status: byId("f-status").value,
    device: byId("f-device").value.trim(),
    player: byId("f-player").value.trim(),
    limit: EPISODES_SHOWN,
  };
  let episodes;
  try {
    episodes = await getJSON(`/api/episodes${query(params)}`);
    error.hidden = true;
  } catch (err) {
    error.textContent = `Cannot list episodes: ${err.message}`;
    error.hidden = false;
    return;
  }
  byId("episodes").tBodies[0].replaceChildren(
    ...episodes
      .slice()
      .reverse()
      .map((e) =>
        el(
          "tr",
          { dataset: { episode: e.episode_id } },
          cell(e.started_at.replace("T", " ").slice(0, 19)),
          cell(e.player),
          cell(e.device),
          cell(e.status.replaceAll("_", " ")),
          cell(e.outcome.replaceAll("_", " "), `outcome-${e.outcome}`),
          result(e, "pour"),
          result(e, "flip"),
          cell(e.n_frames, "num"),
          el(
            "td",
            {},
            el("a", { href: `/api/episodes/${encodeURIComponent(e.episode_id)}/parquet`, download: `${e.episode_id}.parquet` }, "Parquet"),
          ),
        ),
      ),
  );
  byId("episodes-empty").hidden = episodes.length > 0;
}

async function main() {
  byId("filters").addEventListener("submit", loadEpisodes);
  await Promise.all([
    loadLeaderboard().catch((err) => {
      byId("leaderboard-empty").textContent = `Cannot load the leaderboard: ${err.message}`;
      byId("leaderboard-empty").hidden = false;
    }),
    loadDatasets().catch((err) => console.warn(`datasets: ${err.message}`)),
  ]);
  await loadEpisodes();
  document.body.dataset.loaded = "true";
}

main();
