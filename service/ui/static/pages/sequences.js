// The sequences: filter by name and status, page through them; the page refreshes itself.
import { api, query } from "../api.js";
import { poll } from "../shell.js";
import { cursorPager, h, link, progressBar, replace, signed, statusBadge, table, when } from "../dom.js";

const STATUSES = ["", "queued", "running", "succeeded", "failed", "cancelled"];
const PAGE = 25;

export async function render(page) {
  const params = new URLSearchParams(location.search);
  const name = h("input", { type: "text", placeholder: "name contains…", value: params.get("name") || "",
    "aria-label": "filter by name", testid: "sequence-filter" });
  const status = h("select", { "aria-label": "filter by status", testid: "sequence-status" },
    STATUSES.map((s) => h("option", { value: s, selected: s === (params.get("status") || "") }, s || "any status")));
  const body = h("div", {}, h("p", { class: "muted" }, "Loading…"));
  const pager = cursorPager(async (cursor) => {
    const data = await api("/sequences" + query({
      limit: PAGE, cursor, name: name.value.trim(), status: status.value,
    }));
    replace(body, data.items.length ? table(
      ["id ", "name", "status", "progress", "tasks", "Eq. 6.1 sum ", "method", "created"],
      data.items.map(row)) : h("p", { class: "muted" }, "No sequences match."));
    return data.next_cursor;
  });
  const refilter = () => {
    const search = query({ name: name.value.trim(), status: status.value });
    history.replaceState(null, "", `/ui/sequences${search}`);
    pager.reset();
  };
  name.addEventListener("input", debounce(refilter, 250));
  status.addEventListener("change", refilter);
  page.root.append(h("h1", {}, "Sequences"),
    h("div", { class: "filters" }, name, status,
      h("span", { class: "muted small" }, "Submit with ", h("code", {}, "simknot submit FILE.yaml"),
        " or POST /api/v1/sequences.")),
    body, pager.el);
  poll(() => pager.refresh(), 3000, page);
}

function row(item) {
  const names = item.task_names || [];
  const tasks = names.length > 4 ? `${names.slice(0, 4).join(", ")}, … (${names.length})` : names.join(", ");
  return h("tr", { testid: "sequence-row", "data-id": item.id },
    h("td", { class: "num" }, item.id),
    h("td", {}, link(`/ui/sequences/${item.id}`, item.name)),
    h("td", {}, statusBadge(item.status)),
    h("td", {}, progressBar(item.progress), " ",
      h("span", { class: "muted small" }, `${item.steps_done ?? "?"}/${item.n_tasks ?? "?"}`)),
    h("td", { class: "wrap small", title: names.join(", ") }, tasks),
    h("td", { class: "num" }, signed(item.total_reward_ratio_sum)),
    h("td", {}, item.method),
    h("td", { class: "small" }, when(item.created_at)));
}

export function debounce(fn, ms) {
  let timer = null;
  return (...args) => {
    clearTimeout(timer);
    timer = setTimeout(() => fn(...args), ms);
  };
}

