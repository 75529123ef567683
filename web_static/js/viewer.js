// The session's 3D viewer (viser, served by the app at the session's viewer_url) in an iframe, or a
// note saying why it is not there (e.g. a server run with PANCAKE_VIEWER_ENABLED off).

import { errorDetail } from "./api.js";

/** Show the viewer at `url` in `frame` (an iframe), or `note`'s text when the server has none. */
export async function showViewer(frame, note, url) {
  frame.hidden = true;
  note.hidden = true;
  if (!url) return;
  let response;
  try {
    response = await fetch(url, { headers: { Accept: "text/html" } });
  } catch (err) {
    note.textContent = `The 3D view cannot be reached: ${err.message}`;
    note.hidden = false;
    return;
  }
  if (!response.ok) {
    let body = null;
    try {
      body = await response.json();
    } catch {
      body = null;
    }
    note.textContent = `No 3D view: ${errorDetail(body, response.status)}. The game goes on; follow it here.`;
    note.hidden = false;
    return;
  }
  if (frame.getAttribute("src") !== url) frame.src = url;
  frame.hidden = false;
}

/** Empty the viewer (leaving a game). */
export function clearViewer(frame, note) {
  frame.src = "about:blank";
  frame.hidden = true;
  note.hidden = true;
}
