// The calibration wizards (figure-eight iron, MCP-90° gesture, tendon glide, environment
// check): start a take, poll it every 250 ms, finish, then accept or redo.
import { api, mayChange } from "./api.js";
import { deviceOption } from "./devices.js";
import { errorBox, fmt, h, onLeave, show, sleep } from "./dom.js";
import { Trace, tracePlot } from "./plot.js";
import { qualityRows } from "./quality.js";
import { CoverageSphere, spin } from "./sphere.js";
import { STATE } from "./states.js";

const TITLES = { iron: "Figure-eight iron calibration", gesture: "MCP-90° fitting gesture", glide: "Tendon glide", check: "Environment check" };
/** What the wearer must do before pressing Start (the take starts recording at once). */
const INTRO = {
  iron: ["Take the magnets off the fingertips: the figure-eight measures the bracket and the room without them.",
    "Press Start, then turn the hand slowly through a figure-eight in every direction until every sphere is green."],
  gesture: ["Put the magnets back on the fingertips (they were off for the figure-eight).",
    "Rest the forearm, hand open, fingers and PIP joints straight; keep the PIPs straight throughout.",
    "Press Start, hold still for 2 s, then bend the knuckles (MCP) to 90° and straighten them, twice."],
  glide: ["Magnets on the fingertips.",
    "Press Start, hold the hand straight for 2 s, then hook fist, straight, full fist, straight, tabletop, straight; hold each about 2 s; do it twice."],
  check: ["Magnets on, the glove in place, where the session will take place.",
    "Press Start and hold the hand still with the fingers straight for 2 s."],
};

/** Per sensor: a coverage sphere filling in, and its share against the required share. */
class CoverageView {
  constructor(el) { this.el = el; this.spheres = {}; this.labels = {}; }
  update(progress) {
    const need = progress.required_coverage ?? 0.5;
    for (const [sid, c] of Object.entries(progress.coverage || {})) {
      if (!this.spheres[sid]) {
        const canvas = h("canvas", { width: 120, height: 120, class: "sphere", "aria-label": `${sid} directions seen` });
        this.labels[sid] = h("div", { class: "track", role: "meter", "aria-label": `${sid} coverage`, "aria-valuemin": 0, "aria-valuemax": 1 });
        this.el.append(h("div", { class: "meter", "data-sensor": sid }, canvas, this.labels[sid]));
        this.spheres[sid] = new CoverageSphere(canvas, progress.direction_cells || 100);
      }
      this.spheres[sid].update((progress.directions || {})[sid]);
      const label = this.labels[sid];
      label.setAttribute("aria-valuenow", c);
      label.className = `track ${c >= need ? "ok" : ""}`;
      label.textContent = `${sid}: ${Math.round(100 * c)}% of ${Math.round(100 * need)}%`;
    }
  }
}

export async function wizardPage(patientId, kind) {
  const devices = (await api("/api/devices")).data;
  const device = h("select", { name: "device" }, devices.map(deviceOption));
  const intro = h("div", { class: "intro", role: "note" }, h("h2", {}, "Before you start"), INTRO[kind].map((t) => h("p", {}, t)));
  const steps = h("ol", { class: "steps" });
  const instruction = h("p", { class: "instruction", "aria-live": "polite" });
  const live = h("div", { class: "live" });
  const result = h("div", { class: "result", "aria-live": "polite" });
  const err = errorBox();
  const canvas = h("canvas", { class: "small", "aria-label": kind === "gesture" ? "live trace of the knuckle angle" : "live trace of the readings" });
  const hint = h("p");
  const startBtn = h("button", { type: "button" }, "Start");
  const finishBtn = h("button", { type: "button", disabled: true }, "Finish");
  const cancelBtn = h("button", { type: "button", class: "secondary", disabled: true }, "Cancel");
  let takeId = null, polling = false;
  const trace = kind === "check" ? new Trace(canvas, "rest_spread", { title: "rest spread (µT)" }) : null;
  const refreshDevices = async () => {  // the list says what the device does now (recording)
    const now = (await api("/api/devices")).data, picked = device.value;
    device.replaceChildren(...now.map(deviceOption));
    device.value = picked;
  };
  const coverage = new CoverageView(h("div", { class: "coverage" }));
  const spinner = kind === "iron" ? spin(() => Object.values(coverage.spheres)) : null;
  onLeave(() => { polling = false; if (spinner) spinner.stop(); });

  const render = (take) => {
    const p = take.progress;
    if (!p) return;
    steps.replaceChildren(...p.steps.map((s, i) => h("li", { class: s.done ? "done" : i === p.current_step ? "current" : "" }, `${s.instruction} (${s.seconds} s)`)));
    instruction.textContent = p.complete ? "All steps done: press Finish." : `Now: ${p.steps[p.current_step].instruction}`;
    if (kind === "iron") {
      coverage.update(p);
      if (!live.contains(coverage.el)) live.replaceChildren(coverage.el, hint);
      hint.textContent = p.ready ? "Coverage is enough on every sensor." : "Keep turning the hand through a figure-eight.";
    } else if (p.checks) {
      if (trace) trace.push(p.elapsed_s, { rest_spread: p.checks.rest_spread_uT });
      if (p.knuckle) {
        const vals = p.knuckle.mcp_deg.filter((v) => typeof v === "number");
        const now = vals.length ? vals[vals.length - 1] : null;
        canvas.dataset.knuckle = now === null ? "" : String(now);
        if (vals.length) canvas.dataset.knuckleMax = String(Math.max(...vals));
        tracePlot(canvas, p.knuckle.t, p.knuckle.mcp_deg, { title: `knuckle angle now ${fmt(now, 0)}°`, target: p.knuckle.target_deg });
      }
      if (p.motion) {  // the glide: how far the readings moved from rest, holds flat
        const top = Math.max(10, ...p.motion.change_uT.filter((v) => typeof v === "number"));
        canvas.dataset.points = String(p.motion.t.length);
        tracePlot(canvas, p.motion.t, p.motion.change_uT, { title: "field change from rest (µT): flat while a pose is held", yMin: 0, yMax: Math.ceil(top / 10) * 10, unit: "" });
      }
      live.replaceChildren(h("p", {}, `rest spread ${fmt(p.checks.rest_spread_uT, 2)} µT, readings moved up to ${fmt(p.checks.peak_change_uT)} µT`,
        p.checks.rest_still === false ? h("span", { class: "error" }, " — hold the hand still at rest") : ""));
    }
    finishBtn.disabled = !(p.complete && (kind !== "iron" || p.ready));
  };

  const poll = async () => {
    polling = true;
    let n = 0;
    while (polling) {
      const r = await api(`/api/calibrations/${takeId}`);
      if (r.data.state !== STATE.RECORDING) break;
      render(r.data);
      if (n++ % 8 === 0) await refreshDevices().catch(() => {});
      await sleep(250);
    }
  };

  // A rejected take offers Redo. An accepted one is stored the moment it is accepted (the
  // server stores it on Finish): no second Accept, and no Redo, which would store a second
  // calibration beside it; a new take is started from the patient's page on purpose.
  const outcome = (take, reason) => {
    finishBtn.disabled = true; cancelBtn.disabled = true;
    refreshDevices().catch(() => {});
    const back = h("button", { type: "button", onclick: () => { location.hash = `#/patients/${patientId}`; } }, "Back to the patient");
    if (reason) {
      const redo = h("button", { type: "button", class: "secondary", onclick: () => wizardPage(patientId, kind) }, "Redo");
      result.replaceChildren(h("p", { class: "error", role: "alert" }, `Rejected: ${reason}`), redo);
      return;
    }
    result.replaceChildren(h("p", { class: "ok" }, "Accepted: the calibration is stored."),
      h("table", { class: "quality" }, qualityRows(kind, take.quality).map(([label, text]) => h("tr", {}, h("th", {}, label), h("td", {}, text)))),
      h("p", { class: "muted" }, "Sessions use the newest calibration; a new take from the patient's page replaces this one."), back);
  };

  startBtn.addEventListener("click", async () => {
    err.textContent = ""; result.replaceChildren();
    try {
      const r = await api("/api/calibrations", { method: "POST", body: { kind, patient_id: patientId, device_id: device.value } });
      takeId = r.data.id; startBtn.disabled = true; cancelBtn.disabled = false;
      intro.hidden = true;
      render(r.data);
      poll().catch((x) => { err.textContent = x.message; });
    } catch (x) { err.textContent = x.message; }
  });
  cancelBtn.addEventListener("click", async () => {
    polling = false;
    try {
      await api(`/api/calibrations/${takeId}/cancel`, { method: "POST" });
      result.replaceChildren(h("p", {}, "Cancelled.")); startBtn.disabled = false; intro.hidden = false;
      refreshDevices().catch(() => {});
    } catch (x) { err.textContent = x.message; }
    finishBtn.disabled = true; cancelBtn.disabled = true;
  });
  finishBtn.addEventListener("click", async () => {
    polling = false; finishBtn.disabled = true;
    try {
      const r = await api(`/api/calibrations/${takeId}/finish`, { method: "POST" });
      if (r.status === 202) {
        result.replaceChildren(h("p", { class: "fitting" }, "Fitting the calibration…"));
        let t = r.data;
        while (t.state === STATE.FITTING) {
          await sleep(500);
          t = (await api(`/api/calibrations/${takeId}`)).data;
          result.replaceChildren(h("p", { class: "fitting" }, `Fitting the calibration… ${fmt(t.fitting_s)} s`));
        }
        outcome(t, t.state === STATE.REJECTED ? t.message : null);
      } else outcome(r.data, null);
    } catch (x) {
      if (x.status === 422) outcome(null, x.message); else err.textContent = x.message;
    }
  });

  const back = h("p", {}, h("a", { href: `#/patients/${patientId}` }, "← back to the patient"));
  if (!mayChange()) {  // a viewer reaching the wizard by URL: nothing to press (the server says 403)
    show(h("h1", {}, TITLES[kind]), back, h("p", { class: "muted" }, "Read-only: a viewer cannot record calibrations."));
    return;
  }
  show(h("h1", {}, TITLES[kind]), back, intro,
    h("section", { class: "card" }, h("label", { class: "inline" }, "Device ", device), startBtn, " ", finishBtn, " ", cancelBtn, err),
    h("section", { class: "card" }, h("h2", {}, "Steps"), steps, instruction, live, kind !== "iron" ? canvas : ""),
    h("section", { class: "card" }, h("h2", {}, "Result"), result));
}
