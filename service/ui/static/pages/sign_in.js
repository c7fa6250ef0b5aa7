// Sign in with an API token (the user token of `simknot serve`: <data-dir>/api-token).
import { api, signIn } from "../api.js";
import { navigate } from "../shell.js";
import { h } from "../dom.js";

export async function render(page) {
  const input = h("input", {
    type: "password", name: "token", autocomplete: "current-password", size: 48,
    placeholder: "API token", required: true, "aria-label": "API token",
  });
  const message = h("p", { class: "muted", role: "status" });
  const form = h("form", { testid: "sign-in", class: "card" },
    h("h1", {}, "Sign in"),
    h("p", { class: "muted" },
      "Paste a user token: ", h("code", {}, "simknot serve"), " writes one to ",
      h("code", {}, "<data-dir>/api-token"), "."),
    h("p", {}, input, " ", h("button", { class: "primary", type: "submit" }, "Sign in")),
    message);
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const secret = input.value.trim();
    message.textContent = "Checking…";
    try {
      const me = await api("/me", { secret });
      if (me.role !== "user") {
        message.textContent = "That is a worker token: sign in with a user token.";
        return;
      }
      signIn(secret, me.name);
      const next = new URLSearchParams(location.search).get("next");
      navigate(next && next.startsWith("/ui/") && !next.startsWith("/ui/sign-in") ? next : "/ui/");
    } catch (error) {
      message.textContent = error.status === 401 ? "Unknown token." : error.message;
    }
  });
  page.root.append(form);
  input.focus();
}
