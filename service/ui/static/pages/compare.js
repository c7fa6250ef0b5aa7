// Compare runs: pick them (by sequence or job), overlay their curves, diff their configs.
import { all, api, query } from "../api.js";
import { navigate } from "../shell.js";
import { h, replace } from "../dom.js";
import { lineChart, legend, smooth } from "../chart.js";
import { PALETTE } from "../panels/curves.js";

export async function render(page) {
  const params = new URLSearchParams(location.search);
  const picked = (params.get("runs") || "").split(",").filter((x) => /^\d+$/.test(x)).map(Number);
  const source = h("input", { type: "text", size: 10, placeholder: "sequence id", "aria-label": "sequence id",
    value: params.get("sequence_id") || "" });
  const list = h("div", {});
  const results = h("div", {});
  page.root.append(h("h1", {}, "Compare runs"),
    h("div", { class: "card" }, h("div", { class: "filters" }, "Runs of sequence ", source,
      h("button", { onclick: () => navigate(`/ui/compare${query({ sequence_id: source.value.trim(), runs: picked.join(",") })}`) }, "List")),
      list),
    results);
  if (/^\d+$/.test(source.value.trim())) {
    const runs = await all("/runs", { sequence_id: source.value.trim() });
    const chosen = new Set(picked);
    list.append(h("div", { class: "small" }, runs.map((run) => h("label", { style: { marginRight: "12px" } },
      h("input", { type: "checkbox", checked: chosen.has(run.id), onchange: (event) => {
        if (event.target.checked) chosen.add(run.id); else chosen.delete(run.id);
      } }), ` #${run.id} ${run.name} s${run.seed}`))),
    h("p", {}, h("button", { class: "primary", testid: "compare-runs", onclick: () =>
      navigate(`/ui/compare${query({ sequence_id: source.value.trim(), runs: [...chosen].join(",") })}`) }, "Compare")));
  }
  if (!picked.length) {
    results.append(h("p", { class: "muted" }, "Pick two or more runs (here, or from a job page)."));
    return;
  }
  const runs = await Promise.all(picked.map((id) => api(`/runs/${id}`)));
  const curves = await api("/curves" + query({ run_id: picked, max_points: 600 }));
  const chart = h("div", { class: "chart", testid: "learning-curve" });
  const smoothing = h("input", { type: "range", min: 0, max: 0.99, step: 0.01, value: 0 });
  const label = (run) => `#${run.id} ${run.name} seed ${run.seed}`;
  const draw = () => {
    const weight = Number(smoothing.value);
    lineChart(chart, { xLabel: "environment step", yLabel: "episode return", series: curves.lines.map((line, i) => ({
      label: label(runs.find((r) => r.id === line.run_id)), color: PALETTE[i % PALETTE.length], width: 1.6,
      x: line.points.map((p) => p.step), y: smooth(line.points.map((p) => p.value), weight) })) });
    chart.dataset.ready = "true";
  };
  smoothing.addEventListener("input", draw);
  results.append(h("div", { class: "card" }, h("h2", {}, "Curves"),
    h("div", { class: "controls" }, h("label", {}, "smoothing ", smoothing)), chart,
    legend(curves.lines.map((line, i) => ({ label: label(runs.find((r) => r.id === line.run_id)), color: PALETTE[i % PALETTE.length] }))),
    curves.missing.length ? h("p", { class: "muted small" }, `no episode_return points: runs ${curves.missing.join(", ")}`) : null),
  h("div", { class: "card" }, h("h2", {}, "Config and environment"), configDiff(runs)));
  draw();
}

/** Dotted keys → values of a nested object. */
export function flatten(value, prefix = "", out = {}) {
  if (value && typeof value === "object" && !Array.isArray(value)) {
    for (const [key, inner] of Object.entries(value)) flatten(inner, prefix ? `${prefix}.${key}` : key, out);
  } else {
    out[prefix] = JSON.stringify(value);
  }
  return out;
}

function configDiff(runs) {
  const flat = runs.map((run) => flatten({ name: run.name, seed: run.seed, config: run.config, info: run.info }));
  const keys = [...new Set(flat.flatMap(Object.keys))].sort();
  const differing = keys.filter((key) => new Set(flat.map((f) => f[key])).size > 1);
  const showAll = h("input", { type: "checkbox" });
  const body = h("tbody", {});
  const draw = () => {
    replace(body, ...(showAll.checked ? keys : differing).map((key) => {
      const differs = differing.includes(key);
      return h("tr", { testid: "config-diff-row", "data-key": key, class: differs ? "differs" : "" },
        h("td", { class: "small" }, key), flat.map((f) => h("td", { class: `wrap small${differs ? " differs" : ""}` }, f[key] ?? "—")));
    }));
  };
  showAll.addEventListener("change", draw);
  draw();
  return h("div", {}, h("p", { class: "small" }, `${differing.length} of ${keys.length} keys differ. `,
    h("label", {}, showAll, " show all keys")),
  h("table", { class: "diff" }, h("thead", {}, h("tr", {}, h("th", {}, "key"), runs.map((r) => h("th", {}, `#${r.id} ${r.name} s${r.seed}`)))), body));
}
