// A learning-curve panel: groups of runs (e.g. transfer and scratch) as mean ± std bands
// over seeds, each seed on request, smoothing, phase lines. Points come downsampled by the
// server (GET /curves: each bucket's min and max survive), so a 1M-point run draws as fast
// as a short one.
import { api, query } from "../api.js";
import { h, replace } from "../dom.js";
import { legend, lineChart, smooth } from "../chart.js";

export const TRANSFER = "#2456c5";
export const SCRATCH = "#d9480f";
export const PALETTE = ["#2456c5", "#d9480f", "#12b76a", "#7a5af8", "#ee46bc", "#0e9384", "#b54708", "#475467"];
const MAX_POINTS = 600;

export function curvePanel({ testid = "learning-curve" } = {}) {
  const title = h("h2", {}, "Learning curves");
  const seeds = h("input", { type: "checkbox", testid: "show-seeds" });
  const smoothing = h("input", { type: "range", min: 0, max: 0.99, step: 0.01, value: 0, testid: "smoothing" });
  const smoothingLabel = h("span", { class: "small muted" }, "0");
  const chart = h("div", { class: "chart", testid });
  const legendBox = h("div", {});
  const note = h("p", { class: "muted small" });
  const root = h("div", {}, title,
    h("div", { class: "controls" },
      h("label", {}, seeds, " show each seed"),
      h("label", {}, "smoothing ", smoothing, " ", smoothingLabel)),
    chart, legendBox, note);
  const panel = { root, shown: null, data: null, spec: null };

  const draw = () => {
    if (!panel.spec) return;
    const weight = Number(smoothing.value);
    smoothingLabel.textContent = weight.toFixed(2);
    const series = [];
    const legendItems = [];
    for (const [g, group] of panel.spec.groups.entries()) {
      const data = panel.data[g];
      if (!data) continue;
      const band = data.band;
      const x = band.map((p) => p.step);
      const mean = smooth(band.map((p) => p.mean), weight);
      const std = band.map((p) => p.std);
      series.push({
        label: `${group.label} (mean of ${Math.max(0, ...band.map((p) => p.n))})`, color: group.color, x, y: mean,
        lo: mean.map((m, i) => m - std[i]), hi: mean.map((m, i) => m + std[i]),
        min: seeds.checked ? null : band.map((p) => p.min), max: seeds.checked ? null : band.map((p) => p.max),
      });
      legendItems.push({ label: `${group.label}: mean ± std over seeds${seeds.checked ? "" : " (faint: min–max)"}`, color: group.color });
      if (seeds.checked) {
        for (const line of data.lines) {
          series.push({
            label: `${group.label} seed ${line.seed}`, color: group.color, width: 1, opacity: 0.55, dash: "3 2",
            x: line.points.map((p) => p.step), y: smooth(line.points.map((p) => p.value), weight), hideInTip: false,
          });
        }
      }
    }
    lineChart(chart, { series, phases: panel.spec.phases, xLabel: "environment step", yLabel: "episode return",
      empty: "no points yet" });
    replace(legendBox, legend(legendItems));
    const buckets = Math.max(0, ...panel.data.map((d) => (d ? d.band.length : 0)));
    note.textContent = buckets ? `Band: ${buckets} buckets of equal step width, each the mean ± std over seeds of each seed's mean there; the faint envelope is the lowest and highest point of any seed, so peaks survive. Seeds: ≤ ${MAX_POINTS} points each (each bucket's min and max).` : "";
    chart.dataset.ready = "true";
    if (!performance.getEntriesByName("simknot:curves-drawn").length) performance.mark("simknot:curves-drawn");
  };

  panel.show = async (spec) => {
    title.textContent = spec.title ? `Learning curves — ${spec.title}` : "Learning curves";
    const data = await Promise.all(spec.groups.map((group) => group.runIds.length
      ? api("/curves" + query({ run_id: group.runIds, max_points: MAX_POINTS, key: spec.key || "episode_return",
        lines: seeds.checked }))
      : null));
    panel.spec = spec;
    panel.data = data;
    draw();
  };
  seeds.addEventListener("change", () => (panel.spec ? panel.show(panel.spec) : null)); // lines on request
  smoothing.addEventListener("input", draw);
  return panel;
}
