// The live session page: start, the 3D hand, live joint-angle plots, ROM so far, stop, event
// marks (stored with the session), share links (made, listed, revoked) and the device state.
import { trustAlerts } from "./alerts.js";
import { api, mayChange, token } from "./api.js";
import { deviceOption } from "./devices.js";
import { errorBox, fmt, h, onLeave, show, when } from "./dom.js";
import { fullscreenButton } from "./fullscreen.js";
import { forgetRunning, rememberRunning } from "./running.js";
import { follow, markList } from "./stream.js";
import { LIVE_STATES, STATE } from "./states.js";

const EXPIRY = [["60", "1 hour"], ["1440", "1 day"], ["10080", "1 week"]];

async function newSessionPage(patientId) {
  const back = h("p", {}, h("a", { href: `#/patients/${patientId}` }, "← back to the patient"));
  if (!mayChange()) {  // a viewer reaching the page by URL: nothing to start (the server says 403)
    show(h("h1", {}, "New live session"), back, h("p", { class: "muted" }, "Read-only: a viewer cannot start a session."));
    return;
  }
  const err = errorBox();
  const devices = (await api("/api/devices")).data;
  const device = h("select", { name: "device" }, devices.map(deviceOption));
  const start = h("button", { type: "button", onclick: async () => {
    try {
      const r = await api("/api/sessions", { method: "POST", body: { patient_id: patientId, device_id: device.value } });
      rememberRunning(r.data.id);
      location.hash = `#/live/${r.data.id}`;
    } catch (x) { err.textContent = x.message; }
  } }, "Start session");
  show(h("h1", {}, "New live session"), back,
    h("section", { class: "card" }, h("label", { class: "inline" }, "Device ", device), start, err));
}

/** The share links of a session: make one (with its expiry), list them, revoke. */
function shareCard(sessionId, err) {
  const list = h("ul", { class: "shares" });
  const out = h("p");
  const expiry = h("select", { name: "expiry", "aria-label": "Link valid for" }, EXPIRY.map(([v, t]) => h("option", { value: v, selected: v === "1440" }, t)));
  const refresh = async () => {
    const shares = (await api(`/api/sessions/${sessionId}/shares`)).data;
    list.replaceChildren(...shares.map((s) => h("li", { "data-share": s.id },
      `${s.active ? "active" : s.revoked_at ? "revoked" : "expired"} · made ${when(s.created_at)} · until ${when(s.expires_at)} `,
      s.active ? h("button", { type: "button", class: "secondary", onclick: async () => {
        try { await api(`/api/shares/${s.id}`, { method: "DELETE" }); await refresh(); } catch (x) { err.textContent = x.message; }
      } }, "Revoke") : "")));
  };
  const make = h("button", { type: "button", class: "secondary", onclick: async () => {
    try {
      const r = await api(`/api/sessions/${sessionId}/share`, { method: "POST", body: { expires_in_minutes: Number(expiry.value) } });
      out.replaceChildren("Read-only link (shown once): ", h("a", { href: r.data.url, target: "_blank", id: "share-link" }, r.data.url));
      await refresh();
    } catch (x) { err.textContent = x.message; }
  } }, "Share a read-only link");
  refresh().catch((x) => { err.textContent = x.message; });
  return h("section", { class: "card no-print" }, h("h2", {}, "Share with a colleague"), h("label", { class: "inline" }, "Link valid for ", expiry), make, out, list);
}

export async function livePage(patientId, sessionId) {
  if (!sessionId) { await newSessionPage(patientId); return; }
  const err = errorBox();
  const s = (await api(`/api/sessions/${sessionId}`)).data;
  const state = h("span", { id: "live-state" });
  const plotsEl = h("div", { class: "row", id: "plots" });
  const romEl = h("div", { id: "rom" });
  const marksEl = h("ul", { id: "marks" });
  const events = h("ul", { id: "events" });
  // Device events and marks are both timed on the stream's clock (s since the session's
  // start). An event has no time of its own: a drop is logged at the last pose before it,
  // anything else (a resume) at the first pose after it.
  let untimed = [];
  const timeEvent = (li, name, t) => { li.dataset.t = String(t); li.textContent = `${fmt(t)} s: ${name}`; };
  const alerts = trustAlerts(events);
  const onEvent = (msg) => {
    if (msg.event === "mark") { marks.add(msg.t, msg.label); return; }
    if (alerts.take(msg)) return;
    if (msg.event === "subscribed" || msg.event === "closed") return;
    if (msg.event === STATE.STOPPED) forgetRunning(sessionId);
    const name = msg.event.replace("_", " "), li = h("li", { "data-event": msg.event }, `…: ${name}`);
    events.append(li);
    if (msg.event === STATE.DEVICE_LOST && typeof msg.lastT === "number") timeEvent(li, name, msg.lastT);
    else untimed.push((t) => timeEvent(li, name, t));
  };
  const onPose = (msg) => { if (untimed.length) { untimed.forEach((put) => put(msg.t)); untimed = []; } };
  const stream = follow(sessionId, token(), { plotsEl, stateEl: state, romEl, onEvent, onPose });
  const marks = markList(marksEl, (t, label) => stream.mark(t, label));
  onLeave(() => stream.close());
  if (mayChange() && LIVE_STATES.includes(s.state)) rememberRunning(sessionId);
  for (const m of (await api(`/api/sessions/${sessionId}/marks`)).data) marks.add(m.t, m.label);

  const note = h("input", { name: "note", placeholder: "what happened", "aria-label": "Event" });
  const mark = h("button", { type: "button", class: "secondary", onclick: async () => {
    try {
      const body = { label: note.value.trim() || "event" };
      if (typeof stream.lastT === "number") body.t = stream.lastT;
      await api(`/api/sessions/${sessionId}/marks`, { method: "POST", body });  // comes back on the stream
      note.value = "";
    } catch (x) { err.textContent = x.message; }
  } }, "Mark an event");
  const stop = h("button", { type: "button", onclick: async () => {
    try {
      await api(`/api/sessions/${sessionId}/stop`, { method: "POST" });
      forgetRunning(sessionId);
      stream.close();
      location.hash = `#/report/${sessionId}`;
    } catch (x) { err.textContent = x.message; }
  } }, "Stop session");
  const viewer = h("iframe", { class: "viewer", title: "3D hand", allow: "fullscreen", src: `/viewer/${sessionId}/?token=${encodeURIComponent(token())}` });
  const controls = mayChange() && s.state !== STATE.STOPPED
    ? h("section", { class: "card" }, stop, " ", note, " ", mark, err) : h("p", { class: "muted" }, "Read-only: you may watch this session.");
  show(h("h1", {}, "Live session ", state), h("p", {}, h("a", { href: `#/patients/${s.patient_id}` }, "← the patient"), ` · device ${s.device_id}`),
    alerts.banner, alerts.misfit, controls,
    h("div", { class: "row" }, h("section", { class: "card" }, h("h2", {}, "3D hand"), viewer, fullscreenButton(viewer)),
    h("section", { class: "card" }, h("h2", {}, "Joint angles (°)"), plotsEl)),
    h("section", { class: "card" }, h("h2", {}, "Range of motion so far"), romEl),
    h("div", { class: "row" }, h("section", { class: "card" }, h("h2", {}, "Marked events"), marksEl),
      h("section", { class: "card" }, h("h2", {}, "Device events"), events)),
    mayChange() ? shareCard(sessionId, err) : "");
}
