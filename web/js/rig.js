// Caliper hand-dimension entry: a form per finger, the sensors and the magnet, prefilled from
// the patient's rig or the simulated glove's suggestion; the server's 422 marks the fields.
import { api, mayChange } from "./api.js";
import { errorBox, h, show } from "./dom.js";

const FINGERS = ["index", "middle", "ring", "pinky"];
const BONES = ["proximal", "intermediate", "distal (DIP to magnet centre)"];

/** An inline SVG of the back of a right hand: what the caliper measures. */
function handDiagram() {
  const ns = "http://www.w3.org/2000/svg";
  const el = (tag, attrs, text) => {
    const e = document.createElementNS(ns, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (text) e.textContent = text;
    return e;
  };
  const svg = el("svg", { class: "hand", viewBox: "0 0 380 260", width: 380, height: 260, role: "img", "aria-label": "Hand diagram: what to measure" });
  svg.append(el("rect", { x: 40, y: 150, width: 150, height: 90, rx: 20, fill: "#f1d9c5", stroke: "#a67" }));
  svg.append(el("rect", { x: 70, y: 185, width: 90, height: 20, fill: "#888" }), el("text", { x: 78, y: 220 }, "sensor bracket (origin)"));
  const xs = [55, 90, 125, 160];
  const lengths = [[45, 26, 18], [50, 30, 20], [47, 29, 20], [37, 21, 18]];
  FINGERS.forEach((f, i) => {
    let y = 150;
    lengths[i].forEach((len, b) => {
      const y2 = y - len * 0.9;
      svg.append(el("line", { x1: xs[i] + 10, y1: y, x2: xs[i] + 10, y2, stroke: ["#1d3557", "#457b9d", "#a8dadc"][b], "stroke-width": 12, "stroke-linecap": "round" }));
      svg.append(el("circle", { cx: xs[i] + 10, cy: y, r: 3, fill: "#e63946" }));
      y = y2;
    });
    svg.append(el("circle", { cx: xs[i] + 10, cy: y, r: 5, fill: "#222" }));
  });
  svg.append(el("text", { x: 200, y: 40 }, "● magnet (fingertip)"), el("text", { x: 200, y: 60 }, "bones: proximal,"),
    el("text", { x: 200, y: 74 }, "intermediate, distal"), el("text", { x: 200, y: 150, fill: "#e63946" }, "● MCP centre: x, y, z"),
    el("text", { x: 200, y: 166 }, "from the bracket, mm"));
  return svg;
}

/** A measurement as a caliper reads it: mm to 0.1 (a remanence in T to 0.01), not the
 *  float a simulated glove's suggestion carries. */
export function rounded(value, digits = 1) {
  return typeof value === "number" && isFinite(value) ? String(Number(value.toFixed(digits))) : value ?? "";
}

function num(path, value, label, { digits = 1, ...attrs } = {}) {
  const input = h("input", { type: "number", step: "any", required: true, "data-path": path, value: rounded(value, digits), ...attrs });
  return h("label", { class: "inline" }, label, " ", input, h("span", { class: "field-error", "data-error-for": path }));
}

function fingerSet(name, finger) {
  const f = finger || { mcp_mm: ["", "", ""], bones_mm: ["", "", ""] };
  return h("fieldset", { "data-finger": name }, h("legend", {}, `${name} finger`),
    h("div", {}, ["x", "y", "z"].map((a, i) => num(`fingers.${name}.mcp_mm[${i}]`, f.mcp_mm[i], `${name} MCP ${a} (mm)`))),
    h("div", {}, BONES.map((b, i) => num(`fingers.${name}.bones_mm[${i}]`, f.bones_mm[i], `${name} ${b} (mm)`))));
}

/** The rig the form describes (docs/formats.md); extra sensor keys (rotation, range) are kept. */
function collect(form, base, hand) {
  const v = (path) => { const e = form.querySelector(`[data-path="${path}"]`); return e.value === "" ? NaN : Number(e.value); };
  const fingers = {};
  for (const f of FINGERS) {
    if (!form.querySelector(`[data-finger="${f}"] input`)) continue;
    fingers[f] = { mcp_mm: [0, 1, 2].map((i) => v(`fingers.${f}.mcp_mm[${i}]`)), bones_mm: [0, 1, 2].map((i) => v(`fingers.${f}.bones_mm[${i}]`)) };
  }
  const sensors = base.sensors.map((s) => ({ ...s, position_mm: [0, 1, 2].map((i) => v(`sensors.${s.id}.position_mm[${i}]`)) }));
  const magnet = { ...base.magnet };
  for (const k of ["length_mm", "diameter_mm", "remanence_T"]) magnet[k] = v(`magnet.${k}`);
  const magnets_on = [...form.querySelectorAll("[data-magnet]:checked")].map((e) => e.dataset.magnet);
  return { hand, fingers, sensors, magnet, magnets_on };
}

/** Takes every mark of an earlier 422 off the form (its messages and red outlines). */
function clearErrors(form) {
  form.querySelectorAll(".field-error").forEach((e) => { e.textContent = ""; });
  form.querySelectorAll("input.invalid").forEach((e) => { e.classList.remove("invalid"); e.removeAttribute("aria-invalid"); });
}

/** Puts each `path: message` of a 422 detail next to its field (also the readers' own
 * `key 'path': message` and `key 'path' must ...`); the rest in `general`. */
export function markErrors(form, detail, general) {
  clearErrors(form);
  const rest = [];
  for (const part of String(detail).split("; ")) {
    const m = /^key '([\w.[\]-]+)':? (.*)$/.exec(part) || /^([\w.[\]-]+): (.*)$/.exec(part);
    const inputs = m ? [...form.querySelectorAll("[data-path]")].filter((e) => e.dataset.path === m[1] || e.dataset.path.startsWith(`${m[1]}[`)) : [];
    if (!inputs.length) { rest.push(part); continue; }
    inputs.forEach((e) => { e.classList.add("invalid"); e.setAttribute("aria-invalid", "true"); });
    form.querySelector(`[data-error-for="${inputs[0].dataset.path}"]`).textContent = m[2];
  }
  general.textContent = rest.length ? rest.join("; ") : "Please correct the marked fields.";
}

export async function rigPage(patientId) {
  const [p, devices] = await Promise.all([api(`/api/patients/${patientId}`), api("/api/devices")]);
  let base = p.data.rig, source = "the patient's hand profile";
  if (!base) {
    const sim = devices.data.find((d) => d.kind === "simulated");
    if (sim) { base = (await api(`/api/devices/${sim.id}`)).data.suggested_rig; source = "the simulated glove's suggestion"; }
  }
  if (!base) base = { fingers: {}, sensors: [], magnet: { length_mm: 15, diameter_mm: 5, remanence_T: 1.29, polarity: 1 }, magnets_on: [] };
  const err = errorBox();
  const form = h("form", { novalidate: true },
    FINGERS.map((f) => fingerSet(f, base.fingers[f])),
    h("fieldset", {}, h("legend", {}, "Sensors (position on the bracket)"),
      base.sensors.map((s) => h("div", {}, ["x", "y", "z"].map((a, i) => num(`sensors.${s.id}.position_mm[${i}]`, s.position_mm[i], `${s.id} ${a} (mm)`))))),
    h("fieldset", {}, h("legend", {}, "Magnet"),
      num("magnet.length_mm", base.magnet.length_mm, "Magnet length (mm)"), num("magnet.diameter_mm", base.magnet.diameter_mm, "Magnet diameter (mm)"),
      num("magnet.remanence_T", base.magnet.remanence_T, "Remanence (T)", { digits: 2 }),
      h("div", { "data-path": "magnets_on" }, "Fingers wearing a magnet: ", FINGERS.map((f) => h("label", { class: "inline" },
        h("input", { type: "checkbox", "data-magnet": f, checked: base.magnets_on.includes(f) }), ` ${f}`)))),
    mayChange() ? h("button", { type: "submit" }, "Save hand profile") : h("p", { class: "muted" }, "Read-only: a viewer cannot change the hand profile."), err);
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    err.className = "error"; err.textContent = "";
    try {
      const r = await api(`/api/patients/${patientId}/rig`, { method: "PUT", body: collect(form, base, p.data.hand) });
      err.className = "ok"; err.textContent = `Saved: hand profile v${r.data.version}.`;
      clearErrors(form);
    } catch (x) {
      if (x.status === 422) markErrors(form, x.message, err); else err.textContent = x.message;
    }
  });
  show(h("h1", {}, `Hand dimensions — ${p.data.name}`), h("p", {}, h("a", { href: `#/patients/${patientId}` }, "← back to the patient")),
    h("p", { class: "muted" }, `Prefilled from ${source}. All lengths in mm, positions in the bracket's frame.`),
    h("div", { class: "row" }, h("section", { class: "card" }, form), h("section", { class: "card" }, handDiagram())));
}
