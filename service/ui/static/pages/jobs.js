// The jobs: a live table (status, kind, worker, heartbeat age, progress), stale jobs marked,
// filters, cancel.
import { api, query } from "../api.js";
import { banner, poll } from "../shell.js";
import { FINISHED, ago, cursorPager, h, link, progressBar, replace, statusBadge, table, when } from "../dom.js";

const STATUSES = ["", "queued", "running", "succeeded", "failed", "cancelled"];
const KINDS = ["", "sequence", "train", "align", "transfer", "transfer-matrix", "probe"];
const PAGE = 50;

export async function render(page) {
  const params = new URLSearchParams(location.search);
  const select = (label, values, key) => h("select", { "aria-label": label, testid: `job-${key}` },
    values.map((v) => h("option", { value: v, selected: v === (params.get(key) || "") }, v || `any ${key}`)));
  const status = select("filter by status", STATUSES, "status");
  const kind = select("filter by kind", KINDS, "kind");
  const sequence = h("input", { type: "text", size: 8, placeholder: "sequence id", value: params.get("sequence_id") || "",
    "aria-label": "filter by sequence" });
  const body = h("div", {}, h("p", { class: "muted" }, "Loading…"));
  const filters = () => ({ status: status.value, kind: kind.value,
    sequence_id: /^\d+$/.test(sequence.value.trim()) ? sequence.value.trim() : null });
  const pager = cursorPager(async (cursor) => {
    const data = await api("/jobs" + query({ ...filters(), limit: PAGE, cursor }));
    replace(body, data.items.length ? table(
      ["id ", "kind", "status", "phase", "progress", "worker", "heartbeat ", "sequence ", "created", ""],
      data.items.map((job) => row(job, () => pager.refresh()))) : h("p", { class: "muted" }, "No jobs match."));
    return data.next_cursor;
  }, ["← Previous", "Next →"]);
  const refilter = () => {
    history.replaceState(null, "", `/ui/jobs${query(filters())}`);
    pager.reset();
  };
  for (const el of [status, kind]) el.addEventListener("change", refilter);
  sequence.addEventListener("change", refilter);
  page.root.append(h("h1", {}, "Jobs"), h("div", { class: "filters" }, status, kind, sequence,
    h("span", { class: "muted small" }, "Stale: running, but no heartbeat for longer than the reaper allows.")), body, pager.el);
  poll(() => pager.refresh(), 2000, page);
}

function row(job, reload) {
  const cancel = h("button", {
    class: "danger", testid: "cancel-job", disabled: FINISHED.has(job.status),
    onclick: async () => {
      cancel.disabled = true;
      try {
        await api(`/jobs/${job.id}/cancel`, { method: "POST" });
        await reload();
      } catch (error) {
        banner(error.message);
      }
    },
  }, "Cancel");
  return h("tr", { testid: "job-row", "data-id": job.id, "data-status": job.status, "data-stale": job.stale ? "true" : "false" },
    h("td", { class: "num" }, link(`/ui/jobs/${job.id}`, job.id)),
    h("td", {}, job.kind),
    h("td", {}, statusBadge(job.status), job.stale ? h("span", { class: "badge bad", testid: "stale", title:
      "no heartbeat for longer than the timeout: the reaper will re-queue or fail it" }, "stale") : null,
      job.cancel_requested && !FINISHED.has(job.status) ? h("span", { class: "badge" }, "cancelling") : null),
    h("td", { class: "small" }, job.phase || ""),
    h("td", {}, progressBar(job.progress), h("span", { class: "small muted" }, ` ${Math.round((job.progress || 0) * 100)}%`)),
    h("td", { class: "small" }, job.worker || "—"),
    h("td", { class: "num small" }, ago(job.heartbeat_age_seconds)),
    h("td", { class: "num" }, job.sequence_id ? link(`/ui/sequences/${job.sequence_id}`, job.sequence_id) : "—"),
    h("td", { class: "small" }, when(job.created_at)),
    h("td", {}, cancel));
}
