// The calibration wizards (figure-eight iron, MCP-90° gesture, tendon glide, environment
// check): start a take, poll it every 250 ms, finish, then accept or redo.
import { api } from "./api.js";
import { errorBox, fmt, h, onLeave, show, sleep } from "./dom.js";
import { Trace, tracePlot } from "./plot.js";
import { CoverageSphere, spin } from "./sphere.js";
import { STATE } from "./states.js";

const TITLES = { iron: "Figure-eight iron calibration", gesture: "MCP-90° fitting gesture", glide: "Tendon glide", check: "Environment check" };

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
  const device = h("select", { name: "device" }, devices.map((d) => h("option", { value: d.id }, `${d.name} (${d.status})`)));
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
      live.replaceChildren(h("p", {}, `rest spread ${fmt(p.checks.rest_spread_uT, 2)} µT, readings moved up to ${fmt(p.checks.peak_change_uT)} µT`,
        p.checks.rest_still === false ? h("span", { class: "error" }, " — hold the hand still at rest") : ""));
    }
    finishBtn.disabled = !(p.complete && (kind !== "iron" || p.ready));
  };

  const poll = async () => {
    polling = true;
    while (polling) {
      const r = await api(`/api/calibrations/${takeId}`);
      if (r.data.state !== STATE.RECORDING) break;
      render(r.data);
      await sleep(250);
    }
  };

  const outcome = (take, reason) => {
    finishBtn.disabled = true; cancelBtn.disabled = true;
    const redo = h("button", { type: "button", class: "secondary", onclick: () => wizardPage(patientId, kind) }, "Redo");
    const accept = h("button", { type: "button", onclick: () => { location.hash = `#/patients/${patientId}`; } }, "Accept");
    if (reason) result.replaceChildren(h("p", { class: "error", role: "alert" }, `Rejected: ${reason}`), redo);
    else result.replaceChildren(h("p", { class: "ok" }, "Accepted: the calibration is stored."),
      h("table", { class: "quality" }, Object.entries(take.quality || {}).map(([k, v]) => h("tr", {}, h("th", {}, k), h("td", {}, typeof v === "object" ? JSON.stringify(v) : String(v))))),
      accept, " ", redo);
  };

  startBtn.addEventListener("click", async () => {
    err.textContent = ""; result.replaceChildren();
    try {
      const r = await api("/api/calibrations", { method: "POST", body: { kind, patient_id: patientId, device_id: device.value } });
      takeId = r.data.id; startBtn.disabled = true; cancelBtn.disabled = false;
      render(r.data);
      poll().catch((x) => { err.textContent = x.message; });
    } catch (x) { err.textContent = x.message; }
  });
  cancelBtn.addEventListener("click", async () => {
    polling = false;
    try { await api(`/api/calibrations/${takeId}/cancel`, { method: "POST" }); result.replaceChildren(h("p", {}, "Cancelled.")); startBtn.disabled = false; } catch (x) { err.textContent = x.message; }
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

  show(h("h1", {}, TITLES[kind]), h("p", {}, h("a", { href: `#/patients/${patientId}` }, "← back to the patient")),
    h("section", { class: "card" }, h("label", { class: "inline" }, "Device ", device), startBtn, " ", finishBtn, " ", cancelBtn, err),
    h("section", { class: "card" }, h("h2", {}, "Steps"), steps, instruction, live, kind !== "iron" ? canvas : ""),
    h("section", { class: "card" }, h("h2", {}, "Result"), result));
}
