// The read-only share view (/view/<token>): one session's live plots, 3D hand (an iframe the
// server page holds), ROM so far and marks; nothing else.
import { trustAlerts } from "./alerts.js";
import { h } from "./dom.js";
import { follow } from "./stream.js";

const root = document.getElementById("share");
const marks = document.getElementById("marks");
const alerts = trustAlerts();
root.querySelector("h1").after(alerts.banner, alerts.misfit);
follow(root.dataset.session, root.dataset.token, {
  plotsEl: document.getElementById("plots"), stateEl: document.getElementById("state"), romEl: document.getElementById("rom"),
  onEvent: (msg) => {
    if (alerts.take(msg)) return;
    if (msg.event === "mark") marks.append(h("li", { "data-mark": msg.label }, `${msg.t.toFixed(1)} s: ${msg.label}`));
    if (msg.event === "closed" && msg.code === 4401) {  // revoked or expired: nothing stays on screen
      document.querySelectorAll("iframe.viewer").forEach((f) => f.replaceWith(h("p", { class: "muted" }, "The share link has ended.")));
      document.getElementById("plots").replaceChildren();
    }
  },
});
