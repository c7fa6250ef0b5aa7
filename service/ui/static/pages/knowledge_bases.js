// The knowledge bases.
import { api, query } from "../api.js";
import { h, link, table, when } from "../dom.js";

export async function render(page) {
  const data = await api("/knowledge-bases" + query({ limit: 500 }));
  page.root.append(h("h1", {}, "Knowledge bases"), data.items.length ? table(["id ", "name", "description", "created"],
    data.items.map((kb) => h("tr", { testid: "kb-row" }, h("td", { class: "num" }, kb.id),
      h("td", {}, link(`/ui/knowledge-bases/${kb.id}`, kb.name)), h("td", { class: "wrap small" }, kb.description || ""),
      h("td", { class: "small" }, when(kb.created_at)))))
    : h("p", { class: "muted" }, "None yet: a sequence makes one."));
}
