// Follows a session's WebSocket stream: feeds the finger plots, keeps the ROM reached so far,
// shows the device state (live, device lost, stopped) and draws event marks on the plots. Used by the live page and the share view.
import { streamUrl } from "./api.js";
import { h } from "./dom.js";
import { FingerPlots } from "./plot.js";
import { STATE } from "./states.js";

const JOINTS = ["mcp", "pip", "dip"];

/** Connects; returns {close()}. `plotsEl` gets the canvases, `stateEl` the state, `romEl` the ROM table. */
export function follow(sessionId, tok, { plotsEl, stateEl, romEl, onEvent = () => {} }) {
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
  ws.onmessage = (m) => {
    const msg = JSON.parse(m.data);
    if (msg.event === "mark") { if (plots) plots.mark(msg.t, msg.label); onEvent(msg); return; }
    if (msg.event === "disturbance" || msg.event === "misfit") { onEvent(msg); return; }  // not a device state
    if (msg.event) {
      if (msg.event === "subscribed") {
        plots = new FingerPlots(plotsEl, msg.fingers); setState(msg.state === STATE.DEVICE_LOST ? "device lost" : "live", msg.state === STATE.DEVICE_LOST ? "state-lost" : "state-live");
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
    if (!plots) plots = new FingerPlots(plotsEl, Object.keys(msg.fingers || {}));
    if (stateEl.dataset.state !== "live") setState("live", "state-live");
    plots.push(msg);
    handle.lastT = msg.t;
    if (typeof msg.seq === "number") shown = msg.seq;
    for (const [f, a] of Object.entries(msg.status === "disturbed" ? {} : msg.fingers || {})) {  // a disturbed pose is no range of motion
      rom[f] ??= {};
      for (const j of JOINTS) if (typeof a[j] === "number") {
        const r = (rom[f][j] ??= { min: a[j], max: a[j] });
        r.min = Math.min(r.min, a[j]); r.max = Math.max(r.max, a[j]);
      }
    }
    if (romEl && performance.now() - lastRom > 500) { lastRom = performance.now(); romEl.replaceChildren(romTable(rom)); }
  };
  ws.onclose = (e) => { clearInterval(ack); if (!closed) setState(e.code === 4401 ? "the share link ended" : "stream closed", "muted"); onEvent({ event: "closed", code: e.code }); };
  ws.onerror = () => {};
  const handle = { close() { closed = true; ws.close(); }, rom, lastT: null, mark: (t, label) => plots && plots.mark(t, label) };
  return handle;
}

function romTable(rom) {
  return h("table", { class: "rom" }, h("tr", {}, h("th", {}, "Finger"), JOINTS.map((j) => h("th", {}, `${j.toUpperCase()} min–max (arc)`))),
    Object.entries(rom).map(([f, joints]) => h("tr", {}, h("td", {}, f), JOINTS.map((j) => {
      const r = joints[j];
      return h("td", { "data-joint": `${f}.${j}` }, r ? `${r.min.toFixed(0)}–${r.max.toFixed(0)}° (${(r.max - r.min).toFixed(0)}°)` : "—");
    }))));
}
