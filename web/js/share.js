// The read-only share view (/view/<token>): one session's live plots, 3D hand (an iframe the
// server page holds), ROM so far and marks (the ones made before the page opened too);
// nothing else. Once the link is revoked or expires, nothing of the patient stays on screen.
// The share token is used only for this session's stream and GET /api/sessions/{id}, never
// kept in the browser's storage.
import { trustAlerts } from "./alerts.js";
import { h } from "./dom.js";
import { fullscreenButton } from "./fullscreen.js";
import { follow, markList } from "./stream.js";

const root = document.getElementById("share");
const { session, token } = root.dataset;
const marks = markList(document.getElementById("marks"), (t, label) => stream.mark(t, label));
const iframe = document.querySelector("iframe.viewer");
if (iframe) iframe.after(fullscreenButton(iframe));
const alerts = trustAlerts();
root.querySelector("h1").after(alerts.banner, alerts.misfit);

const stream = follow(session, token, {
  plotsEl: document.getElementById("plots"), stateEl: document.getElementById("state"), romEl: document.getElementById("rom"),
  onEvent: (msg) => {
    if (alerts.take(msg)) return;
    if (msg.event === "mark") marks.add(msg.t, msg.label);
    if (msg.event === "closed" && msg.code === 4401) {  // revoked or expired: nothing stays on screen
      document.querySelectorAll("iframe.viewer, button.fullscreen").forEach((f) => f.remove());
      document.querySelectorAll(".viewer-slot").forEach((s) => s.replaceChildren(h("p", { class: "muted" }, "The share link has ended.")));
      marks.clear();
    }
  },
});

// the marks made before this page opened (after subscribing, so none falls in between)
fetch(`/api/sessions/${encodeURIComponent(session)}`, { headers: { Authorization: `Bearer ${token}` } })
  .then((r) => (r.ok ? r.json() : { marks: [] }))
  .then((s) => { for (const m of s.marks || []) marks.add(m.t, m.label); })
  .catch(() => {});
