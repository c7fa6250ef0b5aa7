// One knowledge base: its entries (task, stored return, dataset size, forgetting history) and
// its lineage (which entry was transferred into which later step).
import { all, api } from "../api.js";
import { fmt, h, link, signed, table, when } from "../dom.js";

export async function render(page, id) {
  const [kb, entries, lineage] = await Promise.all([
    api(`/knowledge-bases/${id}`), all(`/knowledge-bases/${id}/entries`), api(`/knowledge-bases/${id}/lineage`)]);
  const names = Object.fromEntries(entries.map((e) => [e.id, `#${e.id} ${e.task_name}`]));
  page.root.append(
    h("h1", {}, `Knowledge base ${kb.id}: ${kb.name}`),
    kb.description ? h("p", { class: "muted" }, kb.description) : null,
    h("h2", {}, `Entries (${entries.length})`),
    entries.length ? table(["id ", "task", "kind", "stored return ", "dataset (transitions) ", "made by",
      "transferred into", "forgetting history", "created"], entries.map((e) => entryRow(e, names)))
      : h("p", { class: "muted" }, "No entries yet."),
    h("h2", {}, "Lineage"), lineageList(lineage, names));
}

function entryRow(entry, names) {
  const made = entry.made_by;
  return h("tr", { testid: "kb-entry-row", "data-id": entry.id },
    h("td", { class: "num" }, entry.id),
    h("td", {}, entry.task_name),
    h("td", { class: "small" }, entry.kind),
    h("td", { class: "num" }, fmt(entry.final_return)),
    h("td", { class: "num" }, fmt(entry.n_transitions)),
    h("td", { class: "small" }, made ? link(`/ui/sequences/${made.sequence_id}`, `sequence ${made.sequence_id}, step ${made.position}`) : "—",
      entry.metadata?.transferred_from ? ` (from ${names[entry.metadata.transferred_from] || `#${entry.metadata.transferred_from}`})` : ""),
    h("td", { class: "wrap small" }, entry.transferred_into?.length ? entry.transferred_into.map((t, i) => [i ? ", " : "",
      link(`/ui/sequences/${t.sequence_id}`, `seq ${t.sequence_id} step ${t.position} (${t.task_name})`),
      t.entry_id ? ` → #${t.entry_id}` : ""]) : "—"),
    h("td", { class: "wrap small", testid: "forgetting" }, entry.forgetting?.length ? entry.forgetting.map((f, i) => [i ? "; " : "",
      h("span", { title: `stored ${fmt(f.stored_return)}, now ${fmt(f.current_return)}` },
        `after seq ${f.sequence_id} step ${f.position}: ${signed(f.change, 1)}`)]) : "—"),
    h("td", { class: "small" }, when(entry.created_at)));
}

function lineageList(lineage, names) {
  if (!lineage.edges.length) return h("p", { class: "muted" }, "No transfers yet: every entry was learned from scratch.");
  return h("ul", { testid: "lineage" }, lineage.edges.map((edge) => h("li", {},
    names[edge.source_entry_id] || `#${edge.source_entry_id}`, " → ",
    link(`/ui/sequences/${edge.sequence_id}`, `sequence ${edge.sequence_id}, step ${edge.position}`),
    edge.entry_id ? [" → ", names[edge.entry_id] || `#${edge.entry_id}`] : "")));
}
