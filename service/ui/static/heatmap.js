// Heatmaps as tables: names on both axes, the value in each cell, viridis colours.
import { fmt, h } from "./dom.js";

const VIRIDIS = ["#440154", "#482878", "#3e4989", "#31688e", "#26828e", "#1f9e89",
  "#35b779", "#6ece58", "#b5de2b", "#fde725"];

function rgb(hex) {
  return [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16));
}

/** The viridis colour of t in [0, 1], and whether dark text reads on it. */
export function viridis(t) {
  const x = Math.max(0, Math.min(1, t)) * (VIRIDIS.length - 1);
  const i = Math.min(Math.floor(x), VIRIDIS.length - 2);
  const [a, b] = [rgb(VIRIDIS[i]), rgb(VIRIDIS[i + 1])];
  const c = a.map((v, k) => Math.round(v + (b[k] - v) * (x - i)));
  const light = 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2] > 150;
  return { color: `rgb(${c.join(",")})`, dark: light };
}

/**
 * A heatmap table.
 * @param {object} spec {rows: [label], columns: [label], values: [[number|null]],
 *   chosen?: Set of "i,j", title?: (i, j) => string, format?: (v) => string, testid?,
 *   rowHeader?, columnHeader?}
 */
export function heatmap(spec) {
  const finite = spec.values.flat().filter((v) => v !== null && Number.isFinite(v));
  const lo = Math.min(...finite);
  const hi = Math.max(...finite);
  const format = spec.format || ((v) => fmt(v, 3));
  const head = h("tr", {}, h("th", { class: "muted" }, spec.corner || ""),
    spec.columns.map((label) => h("th", { class: "col", title: label }, label)));
  const body = spec.rows.map((label, i) => h("tr", {},
    h("th", { title: label }, label),
    spec.columns.map((_, j) => {
      const v = spec.values[i]?.[j];
      if (v === null || v === undefined || !Number.isFinite(v)) {
        return h("td", { class: "cell empty", title: `${label} × ${spec.columns[j]}: not compared` }, "·");
      }
      const { color, dark } = viridis(hi > lo ? (v - lo) / (hi - lo) : 0.5);
      const chosen = spec.chosen?.has(`${i},${j}`);
      return h("td", {
        class: `cell${chosen ? " chosen" : ""}`,
        style: { background: color, color: dark ? "#111827" : "#fff" },
        title: spec.title ? spec.title(i, j) : `${label} × ${spec.columns[j]}: ${v}`,
      }, format(v));
    })));
  return h("table", { class: "heatmap", testid: spec.testid || null },
    h("caption", { class: "muted small" }, spec.caption || ""),
    h("thead", {}, head), h("tbody", {}, body));
}
