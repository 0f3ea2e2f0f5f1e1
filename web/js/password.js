// Changing one's own password (POST /api/users/me/password). Every token the user had ends,
// this tab's too: the answer's new token replaces it, so this tab stays logged in while the
// user's other browsers and scripts must log in again.
import { api, setToken } from "./api.js";
import { errorBox, field, h, show } from "./dom.js";

export async function passwordPage() {
  const current = field("Current password", { name: "current-password", type: "password", autocomplete: "current-password", required: true });
  const fresh = field("New password", { name: "new-password", type: "password", autocomplete: "new-password", required: true, minlength: 8 });
  const again = field("New password again", { name: "new-password-again", type: "password", autocomplete: "new-password", required: true });
  const msg = errorBox();
  const form = h("form", { onsubmit: async (e) => {
    e.preventDefault();
    msg.className = "error"; msg.textContent = "";
    if (fresh.input.value !== again.input.value) { msg.textContent = "The two new passwords differ."; return; }
    if (fresh.input.value.length < 8) { msg.textContent = "The new password needs at least 8 characters."; return; }
    try {
      const r = await api("/api/users/me/password", { method: "POST", body: { current_password: current.input.value, new_password: fresh.input.value } });
      setToken(r.data.access_token);
      form.reset();
      msg.className = "ok";
      msg.textContent = "Password changed. Other browsers and scripts logged in as you must log in again.";
    } catch (x) { msg.textContent = x.status === 403 ? "The current password is wrong." : x.message; }
  } }, current.label, fresh.label, again.label, h("button", { type: "submit" }, "Change password"), msg);
  show(h("h1", {}, "Change password"), h("section", { class: "card" }, form));
}
