// The ROM report of one session (bars against the normal ranges, TAM, marks, exports, print)
// and a patient's session history with progress across sessions as plots.
import { api, download } from "./api.js";
import { errorBox, fmt, h, show, when } from "./dom.js";
import { estimateCard } from "./estimate.js";
import { pointsPlot } from "./plot.js";

const EXPORTS = [["csv", "CSV"], ["json", "JSON"], ["bvh", "BVH"], ["c3d", "C3D"], ["fhir", "FHIR"]];
const JOINTS = ["mcp", "pip", "dip"];

// What the joint lacks of straight, or how far it goes past it (extension is negative).
function straightness(joint) {
  if (joint.hyperextension > 0) return `hyperextends ${fmt(joint.hyperextension)}°`;
  if (joint.extension_deficit > 0) return `extension deficit ${fmt(joint.extension_deficit)}°`;
  return joint.min === null ? "" : "reaches straight";
}

function romBar(joint) {
  const n = joint.normal;
  const lo = -60, hi = 120, pc = (v) => `${(100 * (Math.min(Math.max(v, lo), hi) - lo)) / (hi - lo)}%`;
  const bar = h("div", { class: "bar", role: "img", "aria-label": `reached ${fmt(joint.min, 0)} to ${fmt(joint.max, 0)}°` });
  if (n) bar.append(h("div", { class: "normal", style: `left:${pc(n.extension)};width:calc(${pc(n.flexion)} - ${pc(n.extension)})`, title: "normal range" }));
  bar.append(h("div", { class: "reached", style: `left:${pc(joint.min)};width:calc(${pc(joint.max)} - ${pc(joint.min)})` }));
  return bar;
}

export async function reportPage(sessionId) {
  const err = errorBox();
  const rep = (await api(`/api/sessions/${sessionId}/report`)).data;
  const patient = (await api(`/api/patients/${rep.patient_id}`)).data;
  const page = location.hash;  // re-rendered with the final estimate only if still shown
  const status = await estimateCard(sessionId, rep, () => { if (location.hash === page) reportPage(sessionId); });
  const body = [status, h("p", { class: "muted" }, `Session of ${when(rep.started_at)}, ${rep.n_frames} frames, ${rep.poses} poses. ${rep.sign_convention}.`)];
  for (const [f, fr] of Object.entries(rep.fingers)) {
    const rows = Object.entries(fr.joints).filter(([j]) => j !== "abd").map(([j, jt]) => h("tr", { "data-rom": `${f}.${j}` },
      h("th", {}, j.toUpperCase()), h("td", {}, `${fmt(jt.min)}° to ${fmt(jt.max)}°`), h("td", {}, `arc ${fmt(jt.arc)}°`),
      h("td", { class: "straight" }, straightness(jt)),
      h("td", {}, romBar(jt)), h("td", { class: "muted" }, jt.normal ? `normal ${jt.normal.extension}° to ${jt.normal.flexion}°` : "")));
    const tam = fr.tam;
    body.push(h("section", { class: "card" }, h("h2", {}, `${f} finger`), h("table", {}, rows),
      tam ? h("p", { class: "tam" }, `TAM ${fmt(tam.value)}° (${fmt(tam.percent_of_normal, 0)}% of ${tam.normal}°): `, h("strong", {}, tam.grade)) : ""));
  }
  if (rep.marks && rep.marks.length) {
    body.push(h("section", { class: "card" }, h("h2", {}, "Marked events"),
      h("ul", { id: "report-marks" }, rep.marks.map((m) => h("li", {}, `${fmt(m.t)} s: ${m.label} (${m.created_by})`)))));
  }
  body.push(h("section", { class: "card no-print" }, h("h2", {}, "Export"), EXPORTS.map(([name, label]) => h("button", { type: "button", class: "secondary", onclick: async () => {
    try { await download(`/api/sessions/${sessionId}/export?format=${name}`, `session-${sessionId}.${name}`); } catch (x) { err.textContent = x.message; }
  } }, `Export ${label}`)), " ", h("button", { type: "button", onclick: () => window.print() }, "Print"), err));
  show(h("h1", {}, "Range of motion report", ` — ${patient.name}`),
    h("p", { class: "no-print" }, h("a", { href: `#/patients/${rep.patient_id}` }, "← back to the patient"), " · ",
      h("a", { href: `#/patients/${rep.patient_id}/progress` }, "session history and progress")), ...body);
}

export async function progressPage(patientId) {
  const patient = (await api(`/api/patients/${patientId}`)).data;
  let prog;
  try { prog = (await api(`/api/patients/${patientId}/progress`)).data; } catch (x) {
    if (x.status !== 409) throw x;
    show(h("h1", {}, `Session history — ${patient.name}`), h("p", { class: "muted" }, x.message));
    return;
  }
  const labels = prog.sessions.map((s) => when(s.started_at).slice(5));
  const fingers = Object.entries(prog.fingers);
  const history = h("table", { id: "history" }, h("tr", {}, h("th", {}, "Session"), fingers.map(([f]) => h("th", {}, `${f} TAM`)), h("th", {}, "")),
    prog.sessions.map((s, i) => h("tr", { "data-session": s.session_id }, h("td", {}, when(s.started_at)),
      fingers.map(([, fr]) => h("td", {}, fr.tam.value[i] === null ? "—" : `${fmt(fr.tam.value[i], 0)}°${i && fr.tam.change[i] !== null ? ` (${fr.tam.change[i] >= 0 ? "+" : ""}${fmt(fr.tam.change[i], 0)})` : ""}`)),
      h("td", {}, h("a", { href: `#/report/${s.session_id}` }, "Report")))));
  const plots = [];
  const section = h("section", { class: "card" }, h("h2", {}, "Progress across sessions"));
  for (const [f, fr] of fingers) {
    const tam = h("canvas", { class: "small", "data-progress": f, "aria-label": `${f} TAM across sessions` });
    const arcs = h("canvas", { class: "small", "data-arcs": f, "aria-label": `${f} joint arcs across sessions` });
    section.append(h("div", { class: "row" }, tam, arcs));
    plots.push(() => pointsPlot(tam, labels, [["tam", fr.tam.value]], { title: `${f}: TAM (°)`, bands: [[260, "normal 260°"]] }));
    plots.push(() => pointsPlot(arcs, labels, JOINTS.map((j) => [j, fr.joints[j].arc]), { title: `${f}: arc per joint (°)` }));
  }
  show(h("h1", {}, `Session history — ${patient.name}`),
    h("p", { class: "no-print" }, h("a", { href: `#/patients/${patientId}` }, "← back to the patient"), " · ", h("button", { type: "button", onclick: () => window.print() }, "Print")),
    h("section", { class: "card" }, h("h2", {}, "Sessions"), history), section);
  for (const draw of plots) draw();
}
