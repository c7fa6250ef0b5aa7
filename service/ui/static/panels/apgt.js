// An APGT step's source selections (metrics.apgt): which stored critic each seed's PPO was
// biased by, how often, and how near its values were (Euclidean distance over the archive's
// mapped states: smaller is nearer). Entries APGT could not use are listed with the reason.
import { fmt, h, replace, table } from "../dom.js";

/** Per source: times chosen (over every seed's selections) and its mean distance. */
export function selectionCounts(record) {
  const counts = {};
  const distances = {};
  for (const source of record.sources || []) {
    counts[source] = 0;
    distances[source] = [];
  }
  for (const selection of record.selections || []) {
    counts[selection.chosen] = (counts[selection.chosen] || 0) + 1;
    for (const [entry, distance] of Object.entries(selection.distances || {})) {
      (distances[entry] ||= []).push(distance);
    }
  }
  const mean = (values) => (values.length ? values.reduce((a, b) => a + b, 0) / values.length : null);
  return Object.keys(counts).map((entry) => ({ entry, chosen: counts[entry], distance: mean(distances[entry] || []) }))
    .sort((a, b) => b.chosen - a.chosen);
}

/** Fill ``el`` with the selected step's APGT selections, or empty it for any other step. */
export function drawSelections(el, step, entryLabel) {
  const record = step?.metrics?.apgt;
  if (!record) {
    replace(el);
    el.hidden = true;
    return;
  }
  el.hidden = false;
  const total = (record.selections || []).length;
  const rows = selectionCounts(record).map((row) => h("tr", { testid: "apgt-source" },
    h("td", {}, entryLabel(Number(row.entry))),
    h("td", { class: "num" }, `${row.chosen} / ${total}`),
    h("td", { class: "num" }, total ? `${Math.round((100 * row.chosen) / total)} %` : "—"),
    h("td", { class: "num" }, fmt(row.distance))));
  const skipped = Object.entries(record.skipped || {});
  replace(el,
    h("h2", {}, `APGT source selections (step ${step.position})`),
    rows.length ? table(["source", "chosen ", "share ", "mean distance "], rows)
      : h("p", { class: "muted" }, "No source had a critic and a mapping: APGT ran as plain PPO."),
    skipped.length ? h("ul", { class: "small", testid: "apgt-skipped" },
      skipped.map(([entry, why]) => h("li", {}, `${entryLabel(Number(entry))}: ${why}`))) : null,
    h("p", { class: "muted small" }, "Distance: ‖V_source − V_target‖ over the archive's mapped states; "
      + "every selection picks the nearest."));
}
