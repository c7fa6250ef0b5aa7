// The knowledge bases, with what each costs to keep (disk) and to use (a worker's RAM).
import { api, query } from "../api.js";
import { bytes, fmt, h, link, table, when } from "../dom.js";

export async function render(page) {
  const data = await api("/knowledge-bases" + query({ limit: 500 }));
  const headers = ["id ", "name", "description", "entries ", "stored transitions ", "disk ", "RAM ", "created"];
  page.root.append(h("h1", {}, "Knowledge bases"), data.items.length ? table(headers,
    data.items.map((kb) => h("tr", { testid: "kb-row" }, h("td", { class: "num" }, kb.id),
      h("td", {}, link(`/ui/knowledge-bases/${kb.id}`, kb.name)), h("td", { class: "wrap small" }, kb.description || ""),
      h("td", { class: "num" }, fmt(kb.n_entries)), h("td", { class: "num" }, fmt(kb.n_stored_transitions)),
      h("td", { class: "num", testid: "kb-disk" }, bytes(kb.disk_bytes)),
      h("td", { class: "num", testid: "kb-memory" }, bytes(kb.memory_bytes)),
      h("td", { class: "small" }, when(kb.created_at)))))
    : h("p", { class: "muted" }, "None yet: a sequence makes one."));
}
