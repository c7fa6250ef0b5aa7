// One job: its state, spec, events, children, runs (pick some to compare) and result.
import { all, api, query } from "../api.js";
import { banner, poll } from "../shell.js";
import { FINISHED, ago, h, link, progressBar, statusBadge, table, when, replace } from "../dom.js";
import { transferMatrix } from "../panels/transfer_matrix.js";

export async function render(page, id) {
  const head = h("div", {});
  const events = h("div", { class: "card" });
  const children = h("div", { class: "card" });
  const runs = h("div", { class: "card" });
  const spec = h("div", { class: "card" });
  const result = h("div", {});
  page.root.append(head, h("div", { class: "row" }, spec, events), children, runs, result);
  let ticks = 0;
  poll(async () => {
    const job = await api(`/jobs/${id}`);
    drawHead(head, job);
    if (ticks === 0) replace(spec, h("h2", {}, "Spec"), h("pre", { testid: "job-spec" }, JSON.stringify(job.spec, null, 2)));
    const [eventList, childList, runList] = await Promise.all([
      all(`/jobs/${id}/events`), all("/jobs", { parent_id: id }), all("/runs", { job_id: id })]);
    drawEvents(events, eventList);
    drawChildren(children, childList);
    if (ticks === 0 || String(runList.length) !== runs.dataset.count) drawRuns(runs, runList);
    drawResult(result, job);
    ticks += 1;
    return !FINISHED.has(job.status) || ticks < 2;
  }, 2000, page);
}

function drawHead(head, job) {
  const cancel = h("button", { class: "danger", testid: "cancel-job", disabled: FINISHED.has(job.status),
    onclick: async () => {
      cancel.disabled = true;
      try {
        await api(`/jobs/${job.id}/cancel`, { method: "POST" });
      } catch (error) {
        banner(error.message);
      }
    } }, "Cancel job");
  replace(head, 
    h("h1", {}, `Job ${job.id}: ${job.kind} `, statusBadge(job.status),
      job.stale ? h("span", { class: "badge bad" }, "stale") : null),
    h("div", { class: "card" }, h("dl", { class: "facts" },
      h("dt", {}, "progress"), h("dd", {}, progressBar(job.progress), ` ${Math.round(job.progress * 100)}% `, job.phase || ""),
      h("dt", {}, "worker"), h("dd", {}, job.worker || "—"),
      h("dt", {}, "heartbeat"), h("dd", {}, job.heartbeat_at ? [job.heartbeat_age_seconds == null ? "" : `${ago(job.heartbeat_age_seconds)} ago, `, when(job.heartbeat_at)] : "—"),
      h("dt", {}, "attempts"), h("dd", {}, job.attempts),
      h("dt", {}, "queue"), h("dd", {}, job.queue),
      h("dt", {}, "parent"), h("dd", {}, job.parent_id ? link(`/ui/jobs/${job.parent_id}`, `#${job.parent_id}`) : "—"),
      h("dt", {}, "sequence"), h("dd", {}, job.sequence_id ? link(`/ui/sequences/${job.sequence_id}`, `#${job.sequence_id}`) : "—"),
      h("dt", {}, "created"), h("dd", {}, when(job.created_at)),
      h("dt", {}, "started"), h("dd", {}, when(job.started_at)),
      h("dt", {}, "finished"), h("dd", {}, when(job.finished_at)),
      job.error ? [h("dt", {}, "error"), h("dd", { class: "wrap" }, job.error)] : null),
    h("p", {}, cancel)));
}

function drawEvents(el, events) {
  replace(el, h("h2", {}, "Events"), events.length ? table(["when", "event", "detail"],
    events.map((e) => h("tr", { testid: "job-event" }, h("td", { class: "small" }, when(e.at)), h("td", {}, e.event),
      h("td", { class: "wrap small" }, Object.entries(e.detail || {}).map(([k, v]) => `${k}: ${typeof v === "object" ? JSON.stringify(v) : v}`).join(" · ")))))
    : h("p", { class: "muted" }, "No events."));
}

function drawChildren(el, children) {
  replace(el, h("h2", {}, `Children (${children.length})`), children.length ? table(
    ["id ", "kind", "status", "progress", "phase", "worker"],
    children.map((c) => h("tr", {}, h("td", { class: "num" }, link(`/ui/jobs/${c.id}`, c.id)), h("td", {}, c.kind),
      h("td", {}, statusBadge(c.status), c.stale ? h("span", { class: "badge bad" }, "stale") : null),
      h("td", {}, progressBar(c.progress)), h("td", { class: "small" }, c.phase || ""), h("td", { class: "small" }, c.worker || "—"))))
    : h("p", { class: "muted" }, "None."));
}

function drawRuns(el, runs) {
  el.dataset.count = runs.length;
  const picked = new Set();
  const compare = h("a", { class: "small", href: "/ui/compare", testid: "compare-selected" }, "Compare the selected runs");
  const update = () => compare.setAttribute("href", `/ui/compare${query({ runs: [...picked].join(",") })}`);
  replace(el, h("h2", {}, `Runs (${runs.length})`), runs.length ? [table(
    ["", "id ", "name", "seed ", "metric keys", "git", "created"],
    runs.map((r) => h("tr", {},
      h("td", {}, h("input", { type: "checkbox", "aria-label": `pick run ${r.id}`, onchange: (event) => {
        if (event.target.checked) picked.add(r.id); else picked.delete(r.id);
        update();
      } })),
      h("td", { class: "num" }, r.id), h("td", {}, r.name), h("td", { class: "num" }, r.seed),
      h("td", { class: "small" }, r.metric_keys.join(", ")),
      h("td", { class: "small" }, (r.info?.git?.commit || "").slice(0, 10) + (r.info?.git?.dirty ? " (dirty)" : "")),
      h("td", { class: "small" }, when(r.created_at))))), h("p", {}, compare)]
    : h("p", { class: "muted" }, "None."));
}

function drawResult(el, job) {
  if (!job.result) {
    replace(el);
    return;
  }
  replace(el, 
    job.kind === "transfer-matrix" ? h("div", { class: "card" }, h("h2", {}, "Realised-transfer matrix"), transferMatrix(job.result)) : null,
    h("div", { class: "card" }, h("h2", {}, "Result"), h("pre", { testid: "job-result" }, JSON.stringify(job.result, null, 2))));
}
