// Learning-curve charts in SVG: mean ± std bands, min–max envelopes, lines, phase lines.
import { fmt, h, s, replace } from "./dom.js";

const HEIGHT = 300;
const PAD = { left: 62, right: 16, top: 14, bottom: 40 };

/** About `count` round tick values covering [lo, hi]. */
export function ticks(lo, hi, count = 6) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / count;
  const power = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * power).find((m) => m >= raw) || raw;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(+v.toPrecision(12));
  return out;
}

/**
 * Exponential moving average with TensorBoard's debiasing: weight 0 leaves the values as
 * they are; 0.9 averages over about ten points.
 */
export function smooth(values, weight) {
  if (!weight) return values.slice();
  let last = 0;
  let norm = 0;
  return values.map((v) => {
    last = last * weight + (1 - weight) * v;
    norm = norm * weight + (1 - weight);
    return last / norm;
  });
}

function extent(numbers) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const v of numbers) {
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  return [lo, hi];
}

/**
 * Draw a chart into `container`.
 * @param {object} spec  {series: [{label, color, x: [], y: [], lo?: [], hi?: [], min?: [],
 *   max?: [], width?, dash?}], phases: [{step, label}], xLabel, yLabel, empty}
 */
export function lineChart(container, spec) {
  const series = spec.series.filter((one) => one.x.length);
  const xs = series.flatMap((one) => one.x);
  const ys = series.flatMap((one) => [...one.y, ...(one.lo || []), ...(one.hi || []),
    ...(one.min || []), ...(one.max || [])]).filter(Number.isFinite);
  // the container's own width: text keeps its pixel size however wide the card is
  const WIDTH = Math.max(Math.round(container.clientWidth || 760), 320);
  const svg = s("svg", { viewBox: `0 0 ${WIDTH} ${HEIGHT}`, role: "img",
    "aria-label": spec.yLabel || "chart" });
  replace(container, svg);
  if (!xs.length || !ys.length) {
    svg.append(s("text", { x: WIDTH / 2, y: HEIGHT / 2, "text-anchor": "middle",
      fill: "#98a2b3" }, spec.empty || "no points yet"));
    container.dataset.points = "0";
    return;
  }
  let [x0, x1] = extent(xs);
  for (const phase of spec.phases || []) [x0, x1] = [Math.min(x0, phase.step), Math.max(x1, phase.step)];
  let [y0, y1] = extent(ys);
  if (x1 === x0) x1 = x0 + 1;
  if (y1 === y0) [y0, y1] = [y0 - 1, y1 + 1];
  const margin = (y1 - y0) * 0.05;
  [y0, y1] = [y0 - margin, y1 + margin];
  const plotW = WIDTH - PAD.left - PAD.right;
  const plotH = HEIGHT - PAD.top - PAD.bottom;
  const X = (v) => PAD.left + ((v - x0) / (x1 - x0)) * plotW;
  const Y = (v) => PAD.top + (1 - (v - y0) / (y1 - y0)) * plotH;
  const axes = s("g", { class: "axes", "font-size": 11, fill: "#667085" });
  for (const t of ticks(y0, y1)) {
    axes.append(s("line", { x1: PAD.left, x2: WIDTH - PAD.right, y1: Y(t), y2: Y(t), stroke: "#eaecf0" }),
      s("text", { x: PAD.left - 6, y: Y(t) + 4, "text-anchor": "end" }, fmt(t)));
  }
  for (const t of ticks(x0, x1, 8)) {
    axes.append(s("line", { x1: X(t), x2: X(t), y1: PAD.top + plotH, y2: PAD.top + plotH + 4, stroke: "#98a2b3" }),
      s("text", { x: X(t), y: PAD.top + plotH + 16, "text-anchor": "middle" }, fmt(t)));
  }
  axes.append(
    s("rect", { x: PAD.left, y: PAD.top, width: plotW, height: plotH, fill: "none", stroke: "#d0d5dd" }),
    s("text", { x: PAD.left + plotW / 2, y: HEIGHT - 4, "text-anchor": "middle" }, spec.xLabel || "step"),
    s("text", { x: 12, y: PAD.top + plotH / 2, "text-anchor": "middle",
      transform: `rotate(-90 12 ${PAD.top + plotH / 2})` }, spec.yLabel || "value"));
  svg.append(axes);
  svg.append(phaseLines(spec.phases || [], X, PAD.top, plotH));
  for (const one of series) svg.append(drawSeries(one, X, Y));
  hover(svg, series, X, plotH, WIDTH);
  container.dataset.points = String(xs.length);
}

function pathOf(xs, ys, X, Y) {
  let d = "";
  for (let i = 0; i < xs.length; i++) {
    if (!Number.isFinite(ys[i])) continue;
    d += `${d ? "L" : "M"}${X(xs[i]).toFixed(1)},${Y(ys[i]).toFixed(1)}`;
  }
  return d;
}

function areaOf(xs, lo, hi, X, Y) {
  if (!xs.length) return "";
  const top = xs.map((x, i) => `${X(x).toFixed(1)},${Y(hi[i]).toFixed(1)}`);
  const bottom = xs.map((x, i) => `${X(x).toFixed(1)},${Y(lo[i]).toFixed(1)}`).reverse();
  return `M${top.join("L")}L${bottom.join("L")}Z`;
}

function drawSeries(one, X, Y) {
  const g = s("g", { class: "series" });
  if (one.min && one.max) {
    g.append(s("path", { d: areaOf(one.x, one.min, one.max, X, Y), fill: one.color,
      "fill-opacity": 0.08, stroke: "none" }));
  }
  if (one.lo && one.hi) {
    g.append(s("path", { d: areaOf(one.x, one.lo, one.hi, X, Y), fill: one.color,
      "fill-opacity": 0.22, stroke: "none" }));
  }
  g.append(s("path", { d: pathOf(one.x, one.y, X, Y), fill: "none", stroke: one.color,
    "stroke-width": one.width || 2, "stroke-dasharray": one.dash || null,
    "stroke-opacity": one.opacity || 1 }));
  return g;
}

function phaseLines(phases, X, top, plotH) {
  const g = s("g", { class: "phases", "font-size": 10, fill: "#475467" });
  const placed = [];
  for (const phase of phases) {
    const x = X(phase.step);
    const previous = placed.find((p) => Math.abs(p.x - x) < 1);
    if (previous) { // phases that start together share one line and one label
      previous.text.textContent += ` → ${phase.label}`;
      continue;
    }
    const row = placed.filter((p) => Math.abs(p.x - x) < 70).length % 3; // close: stagger
    const text = s("text", { x: x + 3, y: top + 11 + row * 11 }, phase.label);
    g.append(s("line", { x1: x, x2: x, y1: top, y2: top + plotH, stroke: "#98a2b3",
      "stroke-dasharray": "4 3" }), text);
    placed.push({ x, text });
  }
  return g;
}

function hover(svg, series, X, plotH, WIDTH) {
  const marker = s("line", { y1: PAD.top, y2: PAD.top + plotH, stroke: "#475467", visibility: "hidden" });
  const tip = s("text", { class: "tip", x: PAD.left + 6, y: PAD.top + plotH - 6, fill: "#1d2330",
    "font-size": 11 });
  svg.append(marker, tip);
  svg.addEventListener("mousemove", (event) => {
    const box = svg.getBoundingClientRect();
    const px = ((event.clientX - box.left) / box.width) * WIDTH;
    const parts = [];
    let at = null;
    for (const one of series) {
      let best = 0;
      for (let i = 1; i < one.x.length; i++) {
        if (Math.abs(X(one.x[i]) - px) < Math.abs(X(one.x[best]) - px)) best = i;
      }
      at = at ?? one.x[best];
      if (!one.hideInTip) parts.push(`${one.label}: ${fmt(one.y[best])}`);
    }
    marker.setAttribute("x1", px);
    marker.setAttribute("x2", px);
    marker.setAttribute("visibility", "visible");
    tip.textContent = `step ${fmt(at)} · ${parts.join(" · ")}`;
  });
  svg.addEventListener("mouseleave", () => {
    marker.setAttribute("visibility", "hidden");
    tip.textContent = "";
  });
}

/** A legend: [{label, color}]. */
export function legend(items) {
  return h("div", { class: "legend" }, items.map((item) =>
    h("span", {}, h("i", { style: { background: item.color } }), item.label)));
}
