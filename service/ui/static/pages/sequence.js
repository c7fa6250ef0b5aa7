// One sequence: its steps as a timeline, the similarity heatmap (and the realised-transfer
// matrix where one was measured), and the selected step's learning curves. Refreshes itself.
import { all, api } from "../api.js";
import { banner, poll } from "../shell.js";
import { FINISHED, fmt, h, link, progressBar, signed, statusBadge, table, when, replace } from "../dom.js";
import { heatmap } from "../heatmap.js";
import { drawSelections } from "../panels/apgt.js";
import { SCRATCH, TRANSFER, curvePanel } from "../panels/curves.js";
import { transferMatrixPanel } from "../panels/transfer_matrix.js";

export async function render(page, id) {
  const state = { sequence: null, matrix: null, cellsSeen: -1, selected: null, runs: [] };
  const head = h("div", {});
  const steps = h("div", { class: "card" });
  const similarity = h("div", { class: "card" });
  const realised = h("div", {});
  const selections = h("div", { class: "card", testid: "apgt-selections", hidden: true });
  const curves = curvePanel();
  page.root.append(head, h("h2", {}, "Steps"), steps, selections,
    h("div", { class: "row" }, similarity, h("div", { class: "card" }, curves.root)), realised);
  state.drawSelections = () => drawSelections(selections,
    state.sequence.steps.find((s) => s.position === state.selected), (id) => entryLabel(state, id));

  const select = async (position) => {
    state.selected = position;
    drawSteps(steps, state, select);
    try {
      state.runs = await runsOf(state, id);
      await showCurves(state, curves, true);
    } catch (error) {
      banner(error.message);
    }
  };
  let ticks = 0;
  poll(async () => {
    const first = ticks === 0;
    const sequence = await api(`/sequences/${id}`);
    state.sequence = sequence;
    // what the page needs next, at once: the matrix and the selected step's runs
    const matrix = drawSimilarity(similarity, state);
    const running = sequence.steps.find((step) => step.status === "running");
    if (state.selected === null) state.selected = (running || lastDone(sequence) || sequence.steps[0]).position;
    const wantCurves = ticks % 3 === 0 || FINISHED.has(sequence.status);
    const runs = wantCurves ? runsOf(state, id) : null;
    drawHead(head, sequence);
    drawSteps(steps, state, select);
    const work = [matrix.then(() => {
      drawSteps(steps, state, select); // the sources' labels come with the matrix
      if (first) performance.mark("simknot:steps-drawn");
    })];
    if (runs) {
      work.push(runs.then((found) => {
        state.runs = found;
        return showCurves(state, curves, first);
      }));
    }
    await Promise.all(work);
    if (first) transferMatrixPanel(realised, sequence.knowledge_base_id).catch((e) => banner(e.message));
    ticks += 1;
    return !FINISHED.has(sequence.status) || ticks < 2; // one more pass after the end
  }, 2000, page);
}

function lastDone(sequence) {
  return [...sequence.steps].reverse().find((step) => step.status === "succeeded");
}

/**
 * The selected step's runs as [{id, name}]: a finished step names them in its metrics; a
 * running one is looked up among the sequence's runs.
 */
async function runsOf(state, sequenceId) {
  const step = state.sequence.steps.find((s) => s.position === state.selected);
  const m = step?.metrics || {};
  if (m.transfer_run_ids?.length || m.baseline_run_ids?.length) {
    const prefix = `step-${step.position}:`;
    return [...(m.transfer_run_ids || []).map((id) => ({ id, name: `${prefix}transfer` })),
      ...(m.baseline_run_ids || []).map((id) => ({ id, name: `${prefix}baseline` }))];
  }
  return all("/runs", { sequence_id: sequenceId });
}

function taskName(state, taskId) {
  const step = state.sequence.steps.find((s) => s.task_id === taskId);
  return step?.task_name || `task ${taskId}`;
}

function drawHead(head, sequence) {
  const cancel = h("button", {
    class: "danger", testid: "cancel-sequence", disabled: FINISHED.has(sequence.status),
    onclick: async () => {
      cancel.disabled = true;
      try {
        await api(`/sequences/${sequence.id}/cancel`, { method: "POST" });
      } catch (error) {
        banner(error.message);
      }
    },
  }, "Cancel sequence");
  const done = sequence.steps.filter((step) => step.status === "succeeded").length;
  replace(head, 
    h("h1", {}, `Sequence ${sequence.id}: ${sequence.name} `, statusBadge(sequence.status)),
    h("div", { class: "card" }, h("dl", { class: "facts" },
      h("dt", {}, "progress"), h("dd", { testid: "sequence-progress" },
        progressBar(done / Math.max(sequence.steps.length, 1)), ` ${done}/${sequence.steps.length} steps`),
      h("dt", {}, "method"), h("dd", {}, sequence.method),
      h("dt", {}, "budget"), h("dd", {}, typeof sequence.budget === "string" ? sequence.budget : JSON.stringify(sequence.budget)),
      h("dt", {}, "transfer mode"), h("dd", { testid: "sequence-transfer-mode" }, budgetMode(sequence.budget)),
      h("dt", {}, "seeds"), h("dd", {}, sequence.seeds.join(", ")),
      h("dt", {}, "knowledge base"), h("dd", {}, link(`/ui/knowledge-bases/${sequence.knowledge_base_id}`, `#${sequence.knowledge_base_id}`)),
      h("dt", {}, "job"), h("dd", {}, sequence.job_id ? link(`/ui/jobs/${sequence.job_id}`, `#${sequence.job_id}`) : "—"),
      h("dt", {}, "created"), h("dd", {}, when(sequence.created_at)),
      h("dt", {}, "finished"), h("dd", {}, when(sequence.finished_at)),
      sequence.error ? [h("dt", {}, "error"), h("dd", { class: "wrap" }, sequence.error)] : null),
    h("p", {}, cancel)));
}

const PHASE_CLASSES = new Set(["sampling", "judging", "transfer", "fbo", "training", "done"]);

function phaseBar(step) {
  const phases = step.metrics?.phases || [];
  const total = Math.max(...phases.map((p) => p.end_step), 1);
  const bar = h("span", { class: "phasebar", title: phases.map((p) =>
    `${p.name}: steps ${p.start_step}–${p.end_step}${p.updates ? `, ${p.updates} updates` : ""}`).join("\n") });
  for (const phase of phases) {
    const width = ((phase.end_step - phase.start_step) / total) * 100;
    const name = PHASE_CLASSES.has(phase.name) ? phase.name : "other";
    bar.append(h("span", { class: `phase-${name}`, style: { width: `${Math.max(width, phase.updates ? 1.5 : 0)}%` } }));
  }
  if (!phases.length && step.status === "running") {
    bar.append(h("span", { class: `phase-${PHASE_CLASSES.has(step.phase) ? step.phase : "other"}`, style: { width: "100%" } }));
  }
  return h("span", {}, bar, " ", h("span", { class: "muted small" }, step.phase || ""));
}

/** The budget's transfer mode (its default where the budget names none). */
function budgetMode(budget) {
  return (budget && typeof budget === "object" && budget.transfer_mode) || "warm-start (default)";
}

/**
 * The step's transfer slot: its mode, and what the judge saw (every candidate's Eq. 5.12
 * score beside the return it reached on the target, against the target's own policy).
 */
function transferCell(m) {
  const mode = m.transfer_mode || "—";
  const verdicts = m.judge || [];
  if (!verdicts.length) {
    return h("td", { class: "small", testid: "step-transfer-mode" }, mode);
  }
  const kept = verdicts.filter((v) => !v.refused).length;
  const title = verdicts.map((v, seed) => [`seed ${seed}: own policy ${fmt(v.own_return)}`,
    ...v.candidates.map((c, i) => `  ${i === v.chosen ? "▶" : " "} entry ${c.entry_id} (${c.mapping}): ` +
      `score ${fmt(c.score)}, return ${fmt(c.episode_return)}` +
      (c.skill_ratio == null ? "" : `, skill ratio ${fmt(c.skill_ratio)}`))].join("\n")).join("\n");
  return h("td", { class: "small", testid: "step-transfer-mode", title },
    `${mode} · judge kept ${kept}/${verdicts.length}`,
    kept ? null : h("span", { class: "badge" }, "refused"), skillRatioText(m.skill_ratios));
}

/** The kept sources' skill ratios through their maps (1: acts as on its own task; 0: random). */
function skillRatioText(ratios) {
  const measured = (ratios || []).filter((r) => r && r.ratio != null);
  if (!measured.length) return null;
  const mean = measured.reduce((sum, r) => sum + r.ratio, 0) / measured.length;
  const title = measured.map((r) => `through its maps ${fmt(r.mapped)}, random ${fmt(r.random)}, ` +
    `its own ${fmt(r.source)}`).join("\n");
  return h("div", { class: "small", testid: "step-skill-ratio", title }, `skill ratio ${fmt(mean)}`);
}

function guardText(guard) {
  if (!guard) return "off";
  return guard.fired ? `scratch (best ${fmt(guard.best_score)} ≤ null ${fmt(guard.null_score)})`
    : `transfer (${fmt(guard.best_score)} > null ${fmt(guard.null_score)})`;
}

/** The transferred policy's transfer-period episodes against trivial policies' (random, constant). */
function skillCell(check) {
  if (!check) return h("td", { class: "small muted", testid: "step-skill" }, "—");
  const references = Object.entries(check.references)
    .map(([name, r]) => `${name} ${fmt(r.mean)}`).join(", ");
  const means = check.mean_returns.map((m) => (m === null ? "—" : fmt(m))).join(", ");
  const title = check.warning || `episode returns ${means}; ${references}`;
  if (!check.seeds_measured) {
    return h("td", { class: "small muted", testid: "step-skill", title }, "too few episodes");
  }
  const text = `${check.seeds_beating_trivial}/${check.seeds_measured} seeds > trivial`;
  return h("td", { class: "small", testid: "step-skill", title },
    text, check.warning ? h("span", { class: "badge bad" }, "no skill carried") : null);
}

function forgettingText(records) {
  if (!records || !records.length) return "—";
  const mean = records.reduce((sum, r) => sum + r.change, 0) / records.length;
  return `${signed(mean, 1)} (${records.length})`;
}

function entryLabel(state, entryId) {
  const column = state.matrix?.columns.find((c) => c.entry_id === entryId);
  return column ? column.label : `entry ${entryId}`;
}

function drawSteps(el, state, select) {
  const sequence = state.sequence;
  state.drawSelections?.();
  const rows = sequence.steps.map((step) => {
    const m = step.metrics || {};
    return h("tr", {
      testid: "step-row", class: `clickable${state.selected === step.position ? " selected" : ""}`,
      "data-position": step.position, "data-status": step.status, onclick: () => select(step.position),
    },
      h("td", { class: "num" }, step.position),
      h("td", {}, taskName(state, step.task_id)),
      h("td", {}, statusBadge(step.status)),
      h("td", {}, phaseBar(step)),
      h("td", {}, step.source_entry_id ? link(`/ui/knowledge-bases/${sequence.knowledge_base_id}`, entryLabel(state, step.source_entry_id))
        : h("span", { class: "muted" }, m.transferred === false ? "scratch" : "—")),
      h("td", { class: "small" }, guardText(m.guard)),
      transferCell(m),
      skillCell(m.skill_check),
      h("td", { class: "num", testid: "step-eq61" }, signed(step.total_reward_ratio)),
      h("td", { class: "num", title: `scratch: ${fmt(m.scratch_jumpstart)}` }, fmt(m.jumpstart)),
      h("td", { class: "num", title: (m.forgetting || []).map((r) =>
        `entry ${r.entry_id}: ${fmt(r.stored_return)} → ${fmt(r.current_return)}`).join("\n") }, forgettingText(m.forgetting)),
      h("td", { class: "small" }, step.finished_at ? when(step.finished_at) : step.started_at ? `since ${when(step.started_at)}` : ""),
      step.error ? h("td", { class: "wrap small" }, step.error) : null);
  });
  replace(el, table(["# ", "task", "status", "phases (env steps)", "source", "guard",
    "transfer (mode, judge)", "transfer period", "Eq. 6.1 ", "jumpstart ", "forgetting ", "when"], rows),
    h("p", { class: "muted small" }, "Click a step for its learning curves. Phases: ",
      ["sampling", "judging", "transfer", "fbo", "training"].map((p) => [h("span", { class: `phasebar phase-${p}`,
        style: { width: "10px", display: "inline-block" } }), ` ${p} `])));
}

async function drawSimilarity(el, state) {
  const sequence = state.sequence;
  const cells = sequence.steps.reduce((n, step) => n + Object.keys(step.similarity).length, 0);
  if (!sequence.similarity_matrix_id || cells === state.cellsSeen) return;
  state.cellsSeen = cells;
  const matrix = await api(`/similarity-matrices/${sequence.similarity_matrix_id}`);
  state.matrix = matrix;
  const chosen = new Set();
  sequence.steps.forEach((step, i) => {
    const j = matrix.columns.findIndex((c) => c.entry_id === step.source_entry_id);
    if (j >= 0) chosen.add(`${i},${j}`);
  });
  const title = (i, j) => {
    const detail = matrix.details?.[i]?.[j];
    const lines = [`${matrix.rows[i].label} × ${matrix.columns[j].label}: ${matrix.values[i][j]}`];
    if (detail) {
      lines.push(`± ${fmt(detail.score_std)} over ${detail.seeds} seeds`, `margin over collapse: ${signed(detail.margin)}`);
      if (detail.identity_seeds) lines.push(`an identity map scored higher for ${detail.identity_seeds} of ${detail.seeds} seeds`);
      if (detail.dynamics_seeds) lines.push(`the dynamics-consistent map won for ${detail.dynamics_seeds} of ${detail.seeds} seeds`);
      if (detail.hand_written_seeds) lines.push(`the hand-written map of the two bodies won for ${detail.hand_written_seeds} of ${detail.seeds} seeds`);
      for (const [space, d] of Object.entries(detail.diagnostics || {})) {
        if (d?.collapsed) lines.push(`${space}: alignment collapsed${detail.collapsed ? "" : " (not acted through)"}`);
      }
    }
    return lines.join("\n");
  };
  replace(el, h("h2", {}, "Similarity (Eq. 5.12)"),
    matrix.columns.length ? heatmap({
      testid: "similarity-heatmap", rows: matrix.rows.map((r) => r.label),
      columns: matrix.columns.map((c) => c.label), values: matrix.values, chosen, title,
      corner: "target \\ entry", caption: "outlined: the source each step chose",
    }) : h("div", { testid: "similarity-heatmap", class: "muted" }, "No scores yet: the first step learns from scratch."),
    h("p", { class: "small" },
      h("a", { href: `/api/v1/similarity-matrices/${sequence.similarity_matrix_id}`, testid: "matrix-json" }, "JSON (needs the token)")));
}

async function showCurves(state, curves, force) {
  const step = state.sequence.steps.find((s) => s.position === state.selected);
  if (!step) return;
  if (!force && FINISHED.has(step.status) && curves.shown === `${step.position}:${step.status}`) return;
  const prefix = `step-${step.position}:`;
  const groups = {};
  for (const run of state.runs.filter((r) => r.name.startsWith(prefix))) {
    const name = run.name.slice(prefix.length);
    (groups[name] ||= []).push(run.id);
  }
  const phases = (step.metrics?.phases || []).map((p) => ({ step: p.start_step, label: p.name }));
  await curves.show({
    title: `Step ${step.position}: ${taskName(state, step.task_id)}`,
    groups: Object.entries(groups).map(([name, runIds]) => ({
      label: name === "baseline" ? "scratch (SAC)" : name, runIds,
      color: name === "baseline" ? SCRATCH : TRANSFER,
    })),
    phases,
  });
  curves.shown = `${step.position}:${step.status}`;
}
