// The clinician's single-page app: hash routes → page functions.
import { api, mayChange, setMe, setToken, token } from "./api.js";
import { errorBox, field, h, leave, show, when } from "./dom.js";
import { rigPage } from "./rig.js";
import { devicesPage } from "./devices.js";
import { wizardPage } from "./wizard.js";
import { livePage } from "./live.js";
import { passwordPage } from "./password.js";
import { qualityLine } from "./quality.js";
import { progressPage, reportPage } from "./report.js";
import { forgetAllRunning, stillRunning } from "./running.js";
import { LIVE_STATES } from "./states.js";

async function loginPage() {
  const user = field("Username", { name: "username", autocomplete: "username", required: true });
  const pass = field("Password", { name: "password", type: "password", autocomplete: "current-password", required: true });
  const err = errorBox();
  const form = h("form", { class: "card", onsubmit: async (e) => {
    e.preventDefault();
    err.textContent = "";
    try {
      const r = await api("/api/auth/token", { method: "POST", form: { username: user.input.value, password: pass.input.value } });
      setToken(r.data.access_token);
      currentUser = null;
      location.hash = "#/patients";
    } catch (x) { err.textContent = `Log in failed: ${x.message}`; }
  } }, user.label, pass.label, h("button", { type: "submit" }, "Log in"), err);
  show(h("h1", {}, "Log in"), h("section", { class: "card" }, form));
}

async function patientsPage() {
  const list = h("tbody");
  const err = errorBox();
  const name = field("Name", { name: "name", required: true });
  const birth = field("Birth date", { name: "birth_date", type: "date" });
  const hand = h("select", { name: "hand" }, h("option", { value: "right" }, "right"), h("option", { value: "left" }, "left"));
  const create = h("form", { onsubmit: async (e) => {
    e.preventDefault();
    err.textContent = "";
    try {
      const body = { name: name.input.value, hand: hand.value };
      if (birth.input.value) body.birth_date = birth.input.value;
      const r = await api("/api/patients", { method: "POST", body });
      location.hash = `#/patients/${r.data.id}`;
    } catch (x) { err.textContent = x.message; }
  } }, name.label, birth.label, h("label", {}, "Hand ", hand), h("button", { type: "submit" }, "Create patient"), err);
  show(h("h1", {}, "Patients"),
    h("section", { class: "card" }, h("table", {}, h("thead", {}, h("tr", {}, h("th", {}, "Name"), h("th", {}, "Hand"), h("th", {}, "Created"))), list)),
    mayChange() ? h("section", { class: "card" }, h("h2", {}, "New patient"), create) : "");
  const r = await api("/api/patients");
  list.replaceChildren(...r.data.map((p) => h("tr", {},
    h("td", {}, h("a", { href: `#/patients/${p.id}` }, p.name)), h("td", {}, p.hand), h("td", {}, p.created_at.slice(0, 10)))));
  if (!r.data.length) list.append(h("tr", {}, h("td", { colspan: 3, class: "muted" }, "No patients yet.")));
}

async function patientPage(id) {
  const [p, sessions] = await Promise.all([api(`/api/patients/${id}`), api(`/api/sessions?patient_id=${encodeURIComponent(id)}`)]);
  const pt = p.data;
  const rig = pt.rig;
  const rigInfo = rig
    ? h("p", {}, `Hand profile v${pt.profile.version}: ${Object.keys(rig.fingers).length} fingers, ${rig.sensors.length} sensors, magnets on ${rig.magnets_on.join(", ")}.`)
    : h("p", { class: "muted" }, "No hand profile yet: enter the caliper measurements first.");
  const cals = h("table", {}, h("tr", {}, h("th", {}, "Kind"), h("th", {}, "Created"), h("th", {}, "Quality")),
    pt.calibrations.map((c) => h("tr", {}, h("td", {}, c.kind), h("td", {}, when(c.created_at, true)),
      h("td", { class: "quality" }, qualityLine(c.kind, c.quality)))));
  const duration = (x) => x.stopped_at ? `${Math.round((Date.parse(x.stopped_at) - Date.parse(x.started_at)) / 1000)} s` : "—";
  const sess = h("table", { id: "sessions" }, h("tr", {}, h("th", {}, "Started"), h("th", {}, "State"), h("th", {}, "Length"), h("th", {}, "Frames"), h("th", {}, "")),
    sessions.data.map((x) => h("tr", { "data-session": x.id }, h("td", {}, when(x.started_at, true)), h("td", {}, x.state.replace("_", " ")),
      h("td", {}, duration(x)), h("td", {}, x.frame_count),
      h("td", {}, LIVE_STATES.includes(x.state) ? h("a", { href: `#/live/${x.id}` }, "Live view") : h("a", { href: `#/report/${x.id}` }, "Report")))));
  if (!sessions.data.length) sess.append(h("tr", {}, h("td", { colspan: 5, class: "muted" }, "No sessions yet.")));
  const a = (href, text) => h("a", { href, class: "button-link" }, h("button", { type: "button", tabindex: -1 }, text));
  const change = mayChange();
  show(h("h1", {}, pt.name), h("p", { class: "muted" }, `${pt.hand} hand${pt.birth_date ? `, born ${pt.birth_date}` : ""}`),
    h("section", { class: "card" }, h("h2", {}, "Hand profile (rig)"), rigInfo, change ? a(`#/patients/${id}/rig`, "Enter hand dimensions") : ""),
    h("section", { class: "card" }, h("h2", {}, "Calibrations"), cals, change ? h("div", { class: "row" },
      a(`#/patients/${id}/wizard/iron`, "Figure-eight iron calibration"), a(`#/patients/${id}/wizard/gesture`, "MCP-90° fitting gesture"), a(`#/patients/${id}/wizard/glide`, "Tendon glide"),
      a(`#/patients/${id}/wizard/check`, "Environment check")) : ""),
    h("section", { class: "card" }, h("h2", {}, "Sessions"), sess, change ? a(`#/patients/${id}/live`, "Start a live session") : "", " ",
      a(`#/patients/${id}/progress`, "Session history and progress")),
    change ? grantForm(id) : "");
}

function grantForm(patientId) {
  const user = field("Give this patient to user", { name: "grant" });
  const msg = errorBox();
  return h("section", { class: "card" }, h("h2", {}, "Access"), h("form", { onsubmit: async (e) => {
    e.preventDefault();
    try {
      await api(`/api/patients/${patientId}/access`, { method: "POST", body: { username: user.input.value } });
      msg.className = "ok"; msg.textContent = `${user.input.value} may now see this patient.`;
    } catch (x) { msg.className = "error"; msg.textContent = x.message; }
  } }, user.label, h("button", { type: "submit" }, "Give access"), msg));
}

async function usersPage() {
  const list = h("tbody");
  const name = field("New username", { name: "new-username", required: true });
  const pass = field("New password", { name: "new-password", type: "password", required: true });
  const role = h("select", { name: "role" }, ["clinician", "viewer", "admin"].map((r) => h("option", { value: r }, r)));
  const msg = errorBox();
  const refresh = async () => {
    const r = await api("/api/users");
    list.replaceChildren(...r.data.map((u) => h("tr", {}, h("td", {}, u.username), h("td", {}, u.role))));
  };
  show(h("h1", {}, "Users"), h("section", { class: "card" }, h("table", {}, h("tr", {}, h("th", {}, "User"), h("th", {}, "Role")), list)),
    h("section", { class: "card" }, h("h2", {}, "Create a user"), h("form", { onsubmit: async (e) => {
      e.preventDefault();
      try {
        await api("/api/users", { method: "POST", body: { username: name.input.value, password: pass.input.value, role: role.value } });
        msg.className = "ok"; msg.textContent = `Created ${name.input.value}.`;
        await refresh();
      } catch (x) { msg.className = "error"; msg.textContent = x.message; }
    } }, name.label, pass.label, h("label", {}, "Role ", role), h("button", { type: "submit" }, "Create user"), msg)));
  await refresh();
}

const ROUTES = [
  [/^#\/login$/, loginPage],
  [/^#\/account$/, passwordPage],
  [/^#\/patients$/, patientsPage],
  [/^#\/patients\/([^/]+)$/, patientPage],
  [/^#\/patients\/([^/]+)\/rig$/, rigPage],
  [/^#\/patients\/([^/]+)\/wizard\/(iron|gesture|glide|check)$/, wizardPage],
  [/^#\/patients\/([^/]+)\/live$/, (id) => livePage(id, null)],
  [/^#\/live\/([^/]+)$/, (sid) => livePage(null, sid)],
  [/^#\/patients\/([^/]+)\/progress$/, progressPage],
  [/^#\/report\/([^/]+)$/, reportPage],
  [/^#\/devices$/, devicesPage],
  [/^#\/users$/, usersPage],
];

async function route() {
  leave();
  const hash = location.hash || "#/patients";
  if (!token() && hash !== "#/login") { location.hash = "#/login"; return; }
  document.getElementById("nav").hidden = !token();
  if (token() && !currentUser) {
    try { currentUser = (await api("/api/users/me")).data; } catch { return; }
    setMe(currentUser);
    document.getElementById("who").textContent = `${currentUser.username} (${currentUser.role})`;
    document.getElementById("nav-users").hidden = currentUser.role !== "admin";
  }
  for (const [re, page] of ROUTES) {
    const m = re.exec(hash);
    if (m) {
      try { await page(...m.slice(1).map(decodeURIComponent)); } catch (x) {
        if (x.status !== 401) show(h("h1", {}, "Something went wrong"), h("p", { class: "error", role: "alert" }, x.message));
      }
      return;
    }
  }
  show(h("h1", {}, "Not found"), h("p", {}, h("a", { href: "#/patients" }, "Patients")));
}

let currentUser = null;
document.getElementById("logout").addEventListener("click", async () => {
  const running = await stillRunning().catch(() => []);
  if (running.length && !window.confirm(`${running.length === 1 ? "A session is" : `${running.length} sessions are`} still recording `
    + `(started ${running.map((x) => when(x.started_at)).join(", ")} UTC). It goes on recording after you log out, until someone stops it. Log out anyway?`)) return;
  forgetAllRunning();
  setToken(null); currentUser = null;
  document.getElementById("who").textContent = "";  // the next user's name, not this one's
  location.hash = "#/login";
});
window.addEventListener("hashchange", route);
route();
