// Follows a session's WebSocket stream: feeds the finger plots, keeps the ROM reached so far,
// shows the device state (live, device lost, stopped) and draws event marks on the plots. Used by the live page and the share view.
import { streamUrl } from "./api.js";
import { fmt, h } from "./dom.js";
import { FingerPlots } from "./plot.js";
import { STATE } from "./states.js";

const JOINTS = ["mcp", "pip", "dip"];

/** The marks of a session in a <ul>, each once: the ones stored before the page opened
 *  (loaded) and the ones the stream brings may overlap. `t` is the stream's clock. */
export function markList(ul, onAdd = () => {}) {
  const seen = new Set();
  return {
    add(t, label) {
      const key = `${Number(t).toFixed(3)}|${label}`;
      if (seen.has(key)) return;
      seen.add(key);
      ul.append(h("li", { "data-mark": label, "data-t": t }, `${fmt(t)} s: ${label}`));
      onAdd(t, label);
    },
    clear() { seen.clear(); ul.replaceChildren(); },
  };
}

/** Connects; returns {close(), lastT, mark()}. `plotsEl` gets the canvases, `stateEl` the
 *  state, `romEl` the ROM table; `onEvent(msg)` gets every event message with `lastT`, the
 *  stream time of the last pose before it (null before any), and `onPose(msg)` every pose. */
export function follow(sessionId, tok, { plotsEl, stateEl, romEl, onEvent = () => {}, onPose = () => {} }) {
  let plots = null, closed = false;
  const rom = {};
  let lastRom = 0;
  const setState = (text, cls) => { stateEl.textContent = text; stateEl.className = cls; stateEl.dataset.state = text; };
  setState("connecting…", "muted");
  const ws = new WebSocket(streamUrl(sessionId, tok));
  // tell the server what has been shown, so a busy browser is sent no more than it can take
  // and a device event never waits behind seconds of poses (server/live/fanout.py, IN_FLIGHT)
  let shown = null, acked = null;
  const ack = setInterval(() => {
    if (shown !== null && shown !== acked && ws.readyState === WebSocket.OPEN) { acked = shown; ws.send(JSON.stringify({ ack: shown })); }
  }, 100);
  const marks = [];  // every mark drawn so far: plots made later draw them too
  const newPlots = (fingers) => {
    plots = new FingerPlots(plotsEl, fingers);
    for (const [t, label] of marks) plots.mark(t, label);
  };
  ws.onmessage = (m) => {
    const msg = JSON.parse(m.data);
    if (msg.event) msg.lastT = handle.lastT;
    if (msg.event === "mark") { onEvent(msg); return; }  // the page's markList draws it (once)
    if (msg.event === "disturbance" || msg.event === "misfit") { onEvent(msg); return; }  // not a device state
    if (msg.event) {
      if (msg.event === "subscribed") {
        newPlots(msg.fingers); setState(msg.state === STATE.DEVICE_LOST ? "device lost" : "live", msg.state === STATE.DEVICE_LOST ? "state-lost" : "state-live");
        // joined while a disturbance or a misfit warning stands: as if its start had come
        if (typeof msg.disturbed_since === "number") onEvent({ event: "disturbance", state: "start", t: msg.disturbed_since });
        if (msg.misfit) onEvent(msg.misfit);
      }
      else if (msg.event === STATE.DEVICE_LOST) setState("device lost", "state-lost");
      else if (msg.event === "device_resumed") setState("live", "state-live");
      else setState(msg.event.replace("_", " "), "muted");
      onEvent(msg);
      return;
    }
    if (!plots) newPlots(Object.keys(msg.fingers || {}));
    if (stateEl.dataset.state !== "live") setState("live", "state-live");
    plots.push(msg);
    handle.lastT = msg.t;
    if (typeof msg.seq === "number") shown = msg.seq;
    onPose(msg);
    for (const [f, a] of Object.entries(msg.status === "disturbed" ? {} : msg.fingers || {})) {  // a disturbed pose is no range of motion
      rom[f] ??= {};
      for (const j of JOINTS) if (typeof a[j] === "number") {
        const r = (rom[f][j] ??= { min: a[j], max: a[j] });
        r.min = Math.min(r.min, a[j]); r.max = Math.max(r.max, a[j]);
      }
    }
    if (romEl && performance.now() - lastRom > 500) { lastRom = performance.now(); romEl.replaceChildren(romTable(rom)); }
  };
  /** Forgets everything shown of the patient (a share that ended): plots, ROM, state. */
  const forget = () => {
    for (const k of Object.keys(rom)) delete rom[k];
    plots = null;
    marks.length = 0;
    plotsEl.replaceChildren();
    if (romEl) romEl.replaceChildren();
  };
  ws.onclose = (e) => {
    clearInterval(ack);
    if (e.code === 4401) forget();  // revoked or expired: nothing of the patient stays
    if (!closed) setState(e.code === 4401 ? "the share link ended" : "stream closed", "muted");
    onEvent({ event: "closed", code: e.code });
  };
  ws.onerror = () => {};
  const mark = (t, label) => { marks.push([t, label]); if (plots) plots.mark(t, label); };
  const handle = { close() { closed = true; ws.close(); }, rom, lastT: null, mark };
  return handle;
}

function romTable(rom) {
  return h("table", { class: "rom" }, h("tr", {}, h("th", {}, "Finger"), JOINTS.map((j) => h("th", {}, `${j.toUpperCase()} min–max (arc)`))),
    Object.entries(rom).map(([f, joints]) => h("tr", {}, h("td", {}, f), JOINTS.map((j) => {
      const r = joints[j];
      return h("td", { "data-joint": `${f}.${j}` }, r ? `${r.min.toFixed(0)}–${r.max.toFixed(0)}° (${(r.max - r.min).toFixed(0)}°)` : "—");
    }))));
}
