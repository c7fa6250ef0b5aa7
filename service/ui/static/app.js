// The dashboard's router: the path names the page; links change it without a reload. It
// imports the routed pages; they share the shell's helpers through shell.js, never this file.
import { signOut, token, who } from "./api.js";
import { h, replace } from "./dom.js";
import * as compare from "./pages/compare.js";
import * as job from "./pages/job.js";
import * as jobs from "./pages/jobs.js";
import * as kb from "./pages/knowledge_base.js";
import * as kbs from "./pages/knowledge_bases.js";
import * as sequence from "./pages/sequence.js";
import * as sequences from "./pages/sequences.js";
import * as signIn from "./pages/sign_in.js";
import { banner, navigate } from "./shell.js";

const ROUTES = [
  [/^\/ui\/?$/, sequences, "sequences"],
  [/^\/ui\/sequences\/?$/, sequences, "sequences"],
  [/^\/ui\/sequences\/(\d+)\/?$/, sequence, "sequences"],
  [/^\/ui\/jobs\/?$/, jobs, "jobs"],
  [/^\/ui\/jobs\/(\d+)\/?$/, job, "jobs"],
  [/^\/ui\/knowledge-bases\/?$/, kbs, "knowledge-bases"],
  [/^\/ui\/knowledge-bases\/(\d+)\/?$/, kb, "knowledge-bases"],
  [/^\/ui\/compare\/?$/, compare, "compare"],
  [/^\/ui\/sign-in\/?$/, signIn, null],
];

let cleanup = null;

function header(section) {
  const nav = document.getElementById("nav");
  nav.hidden = !token();
  for (const a of nav.querySelectorAll("a")) {
    a.classList.toggle("active", a.dataset.section === section);
  }
  const whoEl = document.getElementById("who");
  replace(whoEl);
  if (token()) {
    whoEl.append(who() || "signed in", h("button", {
      testid: "sign-out",
      onclick: () => {
        signOut();
        navigate("/ui/sign-in");
      },
    }, "Sign out"));
  }
}

function render() {
  if (cleanup) cleanup();
  banner(null);
  const path = location.pathname;
  let [module, params, section] = [null, [], null];
  for (const [pattern, page, name] of ROUTES) {
    const match = path.match(pattern);
    if (match) {
      [module, params, section] = [page, match.slice(1), name];
      break;
    }
  }
  if (module !== signIn && !token()) {
    navigate(`/ui/sign-in?next=${encodeURIComponent(path + location.search)}`, true);
    return;
  }
  header(section);
  const root = document.getElementById("page");
  replace(root);
  const page = { stops: [], root };
  cleanup = () => page.stops.forEach((stop) => stop());
  if (!module) {
    root.append(h("h1", {}, "Not found"), h("p", {}, "No page is at ", path, "."));
    return;
  }
  module.render(page, ...params).catch((error) => banner(error.message));
}

document.addEventListener("click", (event) => {
  const a = event.target.closest("a");
  if (!a || event.defaultPrevented || event.button !== 0) return;
  if (event.metaKey || event.ctrlKey || event.shiftKey || a.target) return;
  const url = new URL(a.href, location.href);
  if (url.origin !== location.origin || !url.pathname.startsWith("/ui")) return;
  event.preventDefault();
  navigate(url.pathname + url.search);
});
window.addEventListener("popstate", render);
window.addEventListener("simknot:navigated", render);
window.addEventListener("simknot:signed-out", () => {
  if (!location.pathname.startsWith("/ui/sign-in")) navigate("/ui/sign-in");
});
render();
