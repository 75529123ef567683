// The server's REST API as the pages use it: JSON in and out, errors as Error objects whose message
// is the server's own explanation (FastAPI's "detail").

/** Text of a FastAPI error body: a string detail, or the first validation error with its field. */
export function errorDetail(body, status) {
  const detail = body?.detail;
  if (typeof detail === "string") return detail;
  if (Array.isArray(detail) && detail.length) {
    const first = detail[0];
    const where = (first.loc ?? []).filter((p) => p !== "body" && p !== "query").join(".");
    return where ? `${where}: ${first.msg}` : first.msg;
  }
  return `the server answered ${status}`;
}

/** `method` `path` with an optional JSON `body` and headers; the parsed JSON answer, or a thrown Error. */
export async function request(method, path, { body, headers = {} } = {}) {
  const init = { method, headers: { Accept: "application/json", ...headers } };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch (err) {
    throw new Error(`cannot reach the server (${err.message}); check your connection and try again`);
  }
  const text = await response.text();
  let data = null;
  try {
    data = text ? JSON.parse(text) : null;
  } catch {
    data = null;
  }
  if (!response.ok) {
    const error = new Error(errorDetail(data, response.status));
    error.status = response.status;
    error.retryAfter = Number(response.headers.get("Retry-After")) || null;
    throw error;
  }
  return data;
}

export const getJSON = (path) => request("GET", path);

/** A query string of the params that are set ("" and null left out). */
export function query(params) {
  const search = new URLSearchParams();
  for (const [key, value] of Object.entries(params)) {
    if (value !== null && value !== undefined && value !== "") search.set(key, String(value));
  }
  const text = search.toString();
  return text ? `?${text}` : "";
}
