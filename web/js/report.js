// The ROM report of one session (each extreme with its uncertainty, bars against the normal
// ranges, what was left out, TAM, change since the last session, phases, marks, notes, exports,
// print)
// and a patient's session history with progress across sessions as plots.
import { api, download, mayChange } from "./api.js";
import { errorBox, fmt, h, show, when } from "./dom.js";
import { estimateCard } from "./estimate.js";
import { pointsPlot } from "./plot.js";

const EXPORTS = [["csv", "CSV"], ["json", "JSON"], ["bvh", "BVH"], ["c3d", "C3D"], ["fhir", "FHIR"]];
const JOINTS = ["mcp", "pip", "dip"];
const NAMES = { mcp: "MCP", pip: "PIP", dip: "DIP (derived: 2/3 of PIP)", abd: "Ab/adduction" };
const K_SD = 2;  // ± on the page is two standard uncertainties (95 %), as the report's rule

// "±2.4°" (two sd), or "uncertainty unknown" when the estimate judged none.
const pm = (sd) => (typeof sd === "number" ? `±${fmt(K_SD * sd)}°` : "uncertainty unknown");
const withSd = (v, sd) => (v === null ? "—" : `${fmt(v)}° (${pm(sd)})`);
const signed = (v) => (v === null ? "—" : `${v >= 0 ? "+" : ""}${fmt(v)}°`);
const mmss = (s) => `${String(Math.floor(s / 60)).padStart(2, "0")}:${String(Math.floor(s % 60)).padStart(2, "0")}`;

// The reached range against the normal one, each end with its 95 % interval as a whisker.
function romBar(joint) {
  const n = joint.normal;
  const lo = -60, hi = 120, pc = (v) => `${(100 * (Math.min(Math.max(v, lo), hi) - lo)) / (hi - lo)}%`;
  const bar = h("div", { class: "bar", role: "img", "aria-label": `reached ${fmt(joint.min, 0)} to ${fmt(joint.max, 0)}°` });
  if (n) bar.append(h("div", { class: "normal", style: `left:${pc(n.extension)};width:calc(${pc(n.flexion)} - ${pc(n.extension)})`, title: "normal range" }));
  if (joint.min === null) return bar;
  bar.append(h("div", { class: "reached", style: `left:${pc(joint.min)};width:calc(${pc(joint.max)} - ${pc(joint.min)})` }));
  for (const [v, sd] of [[joint.min, joint.min_sd], [joint.max, joint.max_sd]]) {
    if (typeof sd === "number") bar.append(h("div", { class: "whisker", style: `left:${pc(v - K_SD * sd)};width:calc(${pc(v + K_SD * sd)} - ${pc(v - K_SD * sd)})`, title: `${fmt(v)}° ${pm(sd)}` }));
  }
  return bar;
}

function jointRow(finger, j, jt) {
  const said = j === "abd" ? jt.statement : `${jt.flexion_statement}; ${jt.statement}`;
  return h("tr", { "data-rom": `${finger}.${j}` }, h("th", {}, NAMES[j]),
    h("td", { class: "range" }, `${withSd(jt.min, jt.min_sd)} to ${withSd(jt.max, jt.max_sd)}`),
    h("td", { class: "arc" }, `arc ${withSd(jt.arc, jt.arc_sd)}`),
    h("td", { class: "straight" }, said), h("td", {}, romBar(jt)),
    h("td", { class: "muted" }, jt.normal ? `normal ${jt.normal.extension}° to ${jt.normal.flexion}°` : ""));
}

// The session as a strip: the left-out stretches in red, the marks as ticks.
function timeline(rep) {
  const span = Math.max(rep.duration_s, 1e-6), pc = (t) => `${Math.min(100, Math.max(0, (100 * t) / span))}%`;
  const strip = h("div", { class: "timeline", role: "img", "aria-label": rep.left_out.text });
  for (const iv of rep.left_out.intervals) strip.append(h("div", { class: `gone ${iv.kind}`, style: `left:${pc(iv.start)};width:calc(${pc(iv.end)} - ${pc(iv.start)})`, title: `${iv.what} ${iv.at}` }));
  for (const m of rep.marks || []) strip.append(h("div", { class: "tick", style: `left:${pc(m.t)}`, title: `${mmss(m.t)} ${m.label}` }));
  return h("div", {}, strip, h("div", { class: "row muted" }, h("span", {}, "00:00"), h("span", { style: "margin-left:auto" }, rep.duration)));
}

function leftOutCard(rep) {
  const gone = rep.left_out;
  return h("section", { class: "card", id: "left-out" }, h("h2", {}, "Left out of the range of motion"),
    h("p", { class: "summary" }, gone.text), timeline(rep),
    gone.intervals.length ? h("ul", {}, gone.intervals.map((iv) => h("li", { "data-kind": iv.kind }, `${iv.at}: ${iv.what}, ${fmt(iv.seconds)} s`))) : "");
}

function fingerCard(rep, f, fr) {
  const rows = ["mcp", "pip", "dip", "abd"].map((j) => jointRow(f, j, fr.joints[j]));
  const tam = fr.tam;
  return h("section", { class: "card", "data-finger": f }, h("h2", {}, `${f} finger`), h("table", {}, rows),
    h("p", { class: "tam" }, `TAM ${tam.value === null ? "—" : withSd(tam.value, tam.sd)} (${fmt(tam.percent_of_normal, 0)}% of ${tam.normal}°, DIP derived): `, h("strong", {}, tam.grade ?? "—")));
}

function sinceLast(prev) {
  const head = h("tr", {}, h("th", {}, "Finger"), h("th", {}, "TAM"), JOINTS.map((j) => h("th", {}, `${j.toUpperCase()} arc`)));
  const cell = (c) => h("td", { class: c.beyond_uncertainty ? "changed" : "" }, `${signed(c.change)}${typeof c.change_sd === "number" ? ` (${pm(c.change_sd)})` : ""}${c.beyond_uncertainty === false ? " within uncertainty" : ""}`);
  const rows = Object.entries(prev.fingers).map(([f, fr]) => h("tr", { "data-finger": f }, h("th", {}, f), cell(fr.tam), JOINTS.map((j) => cell(fr.joints[j].arc))));
  return h("section", { class: "card", id: "since-last" }, h("h2", {}, "Change since the last session"),
    h("p", { class: "muted" }, `Compared with the session of ${when(prev.started_at)} (`, h("a", { href: `#/report/${prev.session_id}` }, "its report"), ").",
      " Bold: a change beyond its uncertainty."), h("table", {}, head, rows));
}

function phasesCard(phases) {
  const fingers = Object.keys(phases.find((p) => p.fingers)?.fingers ?? {});
  const head = h("tr", {}, h("th", {}, "Phase"), h("th", {}, "Time"), fingers.map((f) => h("th", {}, `${f} MCP / PIP arc`)));
  const rows = phases.map((p) => h("tr", {}, h("td", {}, p.label), h("td", {}, `${p.at}${p.left_out_s ? `, ${fmt(p.left_out_s)} s left out` : ""}`),
    fingers.map((f) => h("td", {}, p.fingers ? `${withSd(p.fingers[f].joints.mcp.arc, p.fingers[f].joints.mcp.arc_sd)} / ${withSd(p.fingers[f].joints.pip.arc, p.fingers[f].joints.pip.arc_sd)}` : "—"))));
  return h("section", { class: "card", id: "phases" }, h("h2", {}, "Range of motion per marked phase"), h("table", {}, head, rows));
}

function notesCard(sessionId, notes) {
  const area = h("textarea", { id: "session-notes", rows: 3, cols: 70, "aria-label": "Session notes", readonly: !mayChange() });
  area.value = notes || "";
  const msg = h("span", { role: "status" });
  const save = mayChange() ? h("button", { type: "button", class: "no-print", onclick: async () => {
    try { await api(`/api/sessions/${sessionId}`, { method: "PATCH", body: { notes: area.value } }); msg.className = "ok"; msg.textContent = "Notes saved."; } catch (x) { msg.className = "error"; msg.textContent = x.message; }
  } }, "Save notes") : "";
  return h("section", { class: "card", id: "notes" }, h("h2", {}, "Session notes"), area, h("p", {}, save, " ", msg));
}

export async function reportPage(sessionId) {
  const err = errorBox();
  const rep = (await api(`/api/sessions/${sessionId}/report`)).data;
  const patient = (await api(`/api/patients/${rep.patient_id}`)).data;
  const uncertainty = rep.uncertainty === "unknown" ? "Uncertainty unknown: this estimate gave none." : `± is the 95 % range (${K_SD} standard uncertainties); a hyperextension or extension deficit is stated only beyond it.`;
  const page = location.hash;  // re-rendered with the final estimate only if still shown
  const status = await estimateCard(sessionId, rep, () => { if (location.hash === page) reportPage(sessionId); });
  const body = [status, h("p", { class: "muted", id: "session-facts" }, `Session of ${when(rep.started_at)}, duration ${rep.duration} (${fmt(rep.duration_s)} s), ${rep.n_frames} frames, ${rep.poses} poses, ${rep.hand} hand.`),
    h("p", { id: "sign-convention" }, `Signs: ${rep.sign_convention}.`), h("p", { class: "muted", id: "uncertainty" }, uncertainty),
    leftOutCard(rep)];
  for (const [f, fr] of Object.entries(rep.fingers)) body.push(fingerCard(rep, f, fr));
  body.push(rep.previous ? sinceLast(rep.previous) : h("section", { class: "card", id: "since-last" }, h("h2", {}, "Change since the last session"), h("p", { class: "muted" }, "This is the patient's first session with poses.")));
  if (rep.phases && rep.phases.length) body.push(phasesCard(rep.phases));
  if (rep.marks && rep.marks.length) {
    body.push(h("section", { class: "card" }, h("h2", {}, "Marked events"),
      h("ul", { id: "report-marks" }, rep.marks.map((m) => h("li", {}, `${mmss(m.t)} (${fmt(m.t)} s): ${m.label} (${m.created_by})`)))));
  }
  body.push(notesCard(sessionId, rep.notes));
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
  const tamCell = (fr, i) => {
    const v = fr.tam.value[i], d = fr.tam.change_since_last[i];
    if (v === null) return "—";
    return `${fmt(v, 0)}°${typeof fr.tam.sd[i] === "number" ? ` ${pm(fr.tam.sd[i])}` : ""}${d !== null ? ` (${d >= 0 ? "+" : ""}${fmt(d, 0)} since last)` : ""}`;
  };
  const history = h("table", { id: "history" }, h("tr", {}, h("th", {}, "Session"), h("th", {}, "Duration"), h("th", {}, "Left out"), fingers.map(([f]) => h("th", {}, `${f} TAM`)), h("th", {}, "")),
    prog.sessions.map((s, i) => h("tr", { "data-session": s.session_id }, h("td", {}, when(s.started_at)),
      h("td", {}, typeof s.duration_s === "number" ? mmss(s.duration_s) : "—"), h("td", {}, typeof s.left_out_s === "number" ? `${fmt(s.left_out_s)} s` : "—"),
      fingers.map(([, fr]) => h("td", {}, tamCell(fr, i))),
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
