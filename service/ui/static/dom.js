// Small DOM helpers: every text goes in as text (never as HTML).
const SVG_NS = "http://www.w3.org/2000/svg";

function fill(el, attrs, children, svg) {
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === null || value === undefined || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      el.addEventListener(key.slice(2), value);
    } else if (key === "style") {
      Object.assign(el.style, value); // CSSOM: the CSP refuses style attributes
    } else if (key === "class" && !svg) {
      el.className = value;
    } else if (key === "testid") {
      el.setAttribute("data-testid", value);
    } else {
      el.setAttribute(key, value === true ? "" : String(value));
    }
  }
  for (const child of children.flat(Infinity)) {
    if (child === null || child === undefined || child === false) continue;
    el.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return el;
}

/** An HTML element: h("a", {href: "/ui/"}, "text", child, ...). */
export function h(tag, attrs, ...children) {
  return fill(document.createElement(tag), attrs, children, false);
}

/** An SVG element. */
export function s(tag, attrs, ...children) {
  return fill(document.createElementNS(SVG_NS, tag), attrs, children, true);
}

export function fmt(value, digits = 3) {
  if (value === null || value === undefined || Number.isNaN(value)) return "—";
  if (typeof value !== "number") return String(value);
  if (Number.isInteger(value) && Math.abs(value) < 1e6) return value.toLocaleString("en");
  const magnitude = Math.abs(value);
  if (magnitude >= 1e5 || (magnitude > 0 && magnitude < 1e-3)) return value.toExponential(2);
  return value.toFixed(Math.max(0, digits - Math.max(0, Math.floor(Math.log10(magnitude || 1)))));
}

export function signed(value, digits = 3) {
  if (value === null || value === undefined) return "—";
  return (value > 0 ? "+" : "") + value.toFixed(digits);
}

export function bytes(count) {
  if (count === null || count === undefined) return "—";
  const units = ["B", "kB", "MB", "GB", "TB"];
  let value = count, unit = 0;
  while (value >= 1000 && unit < units.length - 1) { value /= 1000; unit += 1; }
  return `${unit ? value.toFixed(value < 10 ? 1 : 0) : value} ${units[unit]}`;
}

export function when(iso) {
  if (!iso) return "—";
  const date = new Date(iso);
  return date.toLocaleString("en-GB", { dateStyle: "short", timeStyle: "medium" });
}

export function ago(seconds) {
  if (seconds === null || seconds === undefined) return "—";
  if (seconds < 60) return `${Math.round(seconds)} s`;
  if (seconds < 3600) return `${Math.round(seconds / 60)} min`;
  return `${(seconds / 3600).toFixed(1)} h`;
}

export function statusBadge(status) {
  return h("span", { class: `status ${status}` }, status);
}

export function progressBar(fraction) {
  const percent = Math.round(Math.max(0, Math.min(1, fraction || 0)) * 100);
  return h("span", { class: "progress", title: `${percent}%` },
    h("span", { style: { width: `${percent}%` } }));
}

export function link(path, ...children) {
  return h("a", { href: path }, ...children);
}

export function table(headers, rows) {
  return h("table", {},
    h("thead", {}, h("tr", {}, headers.map((x) =>
      h("th", { class: x.endsWith(" ") ? "num" : "" }, x.trim())))),
    h("tbody", {}, rows));
}

export const FINISHED = new Set(["succeeded", "failed", "cancelled"]);

/** Replace `el`'s children (arrays flattened; null, undefined and false left out). */
export function replace(el, ...children) {
  el.replaceChildren();
  return fill(el, {}, children, false);
}

/**
 * Cursor pagination for a list that `load(cursor)` draws and whose next cursor it returns.
 * `pager.el` holds the buttons; `pager.reset()` goes back to the first page.
 */
export function cursorPager(load, [back, forward] = ["← Newer", "Older →"]) {
  const cursors = [null]; // cursors[i] opens page i
  let at = 0;
  const el = h("div", { class: "pager" });
  const pager = {
    el,
    async refresh() {
      cursors[at + 1] = await load(cursors[at]);
      replace(el,
        h("button", { disabled: at === 0, onclick: () => { at -= 1; pager.refresh(); } }, back),
        h("span", { class: "muted small" }, `page ${at + 1}`),
        h("button", { disabled: !cursors[at + 1], onclick: () => { at += 1; pager.refresh(); } }, forward));
    },
    reset() {
      cursors.length = 1;
      at = 0;
      return pager.refresh();
    },
  };
  return pager;
}
