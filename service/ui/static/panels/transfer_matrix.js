// A transfer-matrix job's result: similarity and realised transfer (Eq. 6.1 against scratch,
// each source forced) side by side, with each target's Spearman ρ and regret.
import { api, query } from "../api.js";
import { fmt, h, link, signed, table, replace } from "../dom.js";
import { heatmap } from "../heatmap.js";

/** Draw the newest succeeded transfer-matrix job over `knowledgeBaseId` into `el`, if any. */
export async function transferMatrixPanel(el, knowledgeBaseId) {
  const page = await api("/jobs" + query({ kind: "transfer-matrix", status: "succeeded", limit: 200 }));
  const jobs = page.items.filter((job) => job.spec?.knowledge_base_id === knowledgeBaseId && job.result);
  if (!jobs.length) {
    replace(el);
    return;
  }
  const job = jobs[jobs.length - 1];
  replace(el, h("div", { class: "card" },
    h("h2", {}, "Similarity against realised transfer (", link(`/ui/jobs/${job.id}`, `job ${job.id}`), ")"),
    transferMatrix(job.result)));
}

/**
 * Per target, the sources whose transferred policy beat a uniform-random and a constant policy
 * on at least one seed (the cells' skill checks); "—" for results from before the check.
 */
function skillCarried(row) {
  const checked = Object.entries(row.cells).filter(([, c]) => c.seeds_beating_trivial != null);
  if (!checked.length) return h("td", { class: "small muted", testid: "matrix-skill" }, "—");
  const carried = checked.filter(([, c]) => c.seeds_beating_trivial > 0).map(([s]) => s);
  const title = checked.map(([s, c]) => `${s}: ${c.seeds_beating_trivial} seed(s) > trivial` +
    (c.skill_ratio == null ? "" : `, skill ratio ${c.skill_ratio.toFixed(2)}`)).join("\n");
  return h("td", { class: "small", testid: "matrix-skill", title },
    `${carried.length} of ${checked.length} sources`);
}

/** Both matrices of a transfer-matrix result and its per-target table. */
export function transferMatrix(result) {
  const rows = result.rows || [];
  const sources = [...new Set(rows.flatMap((row) => Object.keys(row.cells)))];
  const grid = (key) => rows.map((row) => sources.map((s) => row.cells[s]?.[key] ?? null));
  const chosen = new Set();
  const best = new Set();
  rows.forEach((row, i) => {
    if (row.chosen) chosen.add(`${i},${sources.indexOf(row.chosen)}`);
    if (row.best) best.add(`${i},${sources.indexOf(row.best)}`);
  });
  const targets = rows.map((row) => row.target);
  return h("div", {},
    h("div", { class: "row" },
      h("div", {}, h("h2", {}, "Similarity"), heatmap({ testid: "transfer-similarity", rows: targets,
        columns: sources, values: grid("similarity"), chosen, corner: "target \\ source",
        caption: "outlined: the source SimKnoT would choose" })),
      h("div", {}, h("h2", {}, "Realised transfer (Eq. 6.1)"), heatmap({ testid: "transfer-realised",
        rows: targets, columns: sources, values: grid("realised"), chosen: best,
        format: (v) => signed(v, 2), corner: "target \\ source", caption: "outlined: the best realised source" }))),
    table(["target", "chosen", "best", "Spearman ρ ", "regret (a random choice's)", "skill carried"],
      rows.map((row) => h("tr", {},
        h("td", {}, row.target), h("td", {}, row.chosen || "—"), h("td", {}, row.best || "—"),
        h("td", { class: "num" }, fmt(row.spearman)),
        h("td", { class: "num", testid: "matrix-regret" },
          `${fmt(row.regret)} (${fmt(row.random_choice_regret)})`),
        skillCarried(row)))),
    h("p", { class: "small", testid: "matrix-summary" },
      `mean ρ ${fmt(result.mean_spearman)} (a random ranking's: 0) · mean regret ${fmt(result.mean_regret)}`,
      ` (a random choice's: ${fmt(result.mean_random_choice_regret)}) · `,
      `chosen = best for ${result.chosen_is_best ?? "?"} of ${result.targets ?? rows.length} targets`,
      ` (a random choice: ${fmt(result.random_choice_is_best)})`));
}
