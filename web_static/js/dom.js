// Small DOM helpers shared by the pages.

/** The element with id `id`; throws if the page lacks it (a page and its script out of step). */
export function byId(id) {
  const el = document.getElementById(id);
  if (!el) throw new Error(`the page has no element #${id}`);
  return el;
}

/** A new element: `el("li", {class: "x"}, "text", child)`. Text is set as text, never as HTML. */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value === null || value === undefined || value === false) continue;
    if (key === "class") node.className = value;
    else if (key === "dataset") Object.assign(node.dataset, value);
    else node.setAttribute(key, value === true ? "" : String(value));
  }
  for (const child of children) {
    if (child === null || child === undefined) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

/** The local wall-clock time of now as HH:MM:SS. */
export function clockTime(date = new Date()) {
  return date.toLocaleTimeString([], { hour12: false });
}

/** Rows of a two-column mapping table (label, what it does). */
export function fillMapping(table, caption, rows) {
  table.replaceChildren(
    el("caption", {}, caption),
    ...rows.map((r) => el("tr", {}, el("th", { scope: "row" }, el("kbd", {}, r.label)), el("td", {}, r.does))),
  );
}
