// The device page: every glove the server can use with its status, data rate and signal; a
// connection check; BLE gloves found by a scan and added; the environment check.
import { api, mayChange } from "./api.js";
import { errorBox, fmt, h, onLeave, show, sleep } from "./dom.js";

/** Signal strength in words and bars (advertisement RSSI, dBm). */
function signal(dbm) {
  if (typeof dbm !== "number") return h("span", { class: "muted" }, "—");
  const bars = dbm >= -60 ? 4 : dbm >= -70 ? 3 : dbm >= -80 ? 2 : 1;
  return h("span", { class: "signal", title: `${dbm} dBm`, "data-dbm": dbm },
    h("span", { class: "bars" }, [1, 2, 3, 4].map((i) => h("i", { class: i <= bars ? "on" : "" }))), ` ${dbm} dBm`);
}

/** What the device does now: a device a recording or take has is "recording" (its link
 *  status alone says "connected", or "disconnected" on a list read before the take began). */
export function deviceState(d) {
  if (!d.in_use_by) return d.status;
  return d.status === "lost" ? "link lost, recording" : "recording";
}

/** A device in a <select>: its name and what it does now. */
export function deviceOption(d) {
  return h("option", { value: d.id }, `${d.name} (${deviceState(d)})`);
}

function deviceRow(d, onCheck) {
  return h("tr", { "data-device": d.id }, h("td", {}, d.name), h("td", {}, d.kind), h("td", { class: "status" }, deviceState(d)),
    h("td", { class: "rate" }, typeof d.rate_hz === "number" ? `${fmt(d.rate_hz, 0)} Hz` : "—"), h("td", {}, signal(d.signal_dbm)),
    h("td", {}, d.sensor_ids.length ? d.sensor_ids.join(", ") : h("span", { class: "muted" }, "after a check")), h("td", {}, d.in_use_by || "—"),
    h("td", {}, mayChange() ? h("button", { type: "button", class: "secondary", onclick: () => onCheck(d) }, "Check connection") : ""));
}

export async function devicesPage() {
  const tbody = h("tbody");
  const checkOut = h("div", { id: "check-result", "aria-live": "polite" });
  const err = errorBox();
  let alive = true;
  onLeave(() => { alive = false; });
  const refresh = async () => {
    const list = (await api("/api/devices")).data;
    tbody.replaceChildren(...list.map((d) => deviceRow(d, check)));
    return list;
  };
  const check = async (d) => {
    checkOut.replaceChildren(h("p", { class: "fitting" }, `Checking ${d.name}: connecting and reading for 2 s…`));
    try {
      const r = (await api(`/api/devices/${d.id}/check`, { method: "POST", body: { seconds: 2 } })).data;
      checkOut.replaceChildren(h("p", { class: r.frames > 0 ? "ok" : "error", "data-check": d.id },
        `${d.name}: ${r.frames} frames, ${fmt(r.rate_hz, 1)} Hz, ${r.lost} lost, sensors ${r.sensor_ids.join(", ")}`,
        typeof r.signal_dbm === "number" ? `, signal ${r.signal_dbm} dBm` : "", r.message ? ` — ${r.message}` : ""));
    } catch (x) { checkOut.replaceChildren(h("p", { class: "error", role: "alert" }, `${d.name}: ${x.message}`)); }
    await refresh();
  };
  const found = h("tbody");
  const scanState = h("p", { class: "muted", id: "scan-state" }, "Press Scan to look for gloves nearby.");
  const scanBtn = h("button", { type: "button", onclick: async () => {
    scanBtn.disabled = true; err.textContent = "";
    const seconds = 4, t0 = performance.now();
    const ticker = setInterval(() => { scanState.textContent = `Scanning… ${Math.min(seconds, (performance.now() - t0) / 1000).toFixed(0)} of ${seconds} s`; }, 250);
    try {
      const r = (await api("/api/devices/scan", { method: "POST", body: { timeout_s: seconds } })).data;
      scanState.textContent = r.found.length ? `${r.found.length} glove${r.found.length > 1 ? "s" : ""} found.` : "No glove found: is it switched on and near?";
      found.replaceChildren(...r.found.map((g) => h("tr", { "data-found": g.address }, h("td", {}, g.name || "(no name)"), h("td", {}, g.address),
        h("td", {}, signal(g.rssi_dbm)), h("td", {}, g.legacy ? "thesis glove (RFduino)" : "MagHand v1"),
        h("td", {}, g.device_id ? `added as ${g.device_id}` : h("button", { type: "button", class: "secondary", onclick: async () => {
          try {
            await api("/api/devices", { method: "POST", body: { address: g.address, name: g.name, legacy: g.legacy } });
            await refresh();
            scanBtn.click();
          } catch (x) { err.textContent = x.message; }
        } }, "Add")))));
    } catch (x) {
      scanState.textContent = "";
      // the server's 503 says in words what is missing (no adapter, no Bluetooth service)
      err.textContent = x.status === 503 ? x.message : `Scan failed: ${x.message}`;
    } finally { clearInterval(ticker); scanBtn.disabled = false; }
  } }, "Scan for BLE gloves");

  const patients = (await api("/api/patients")).data;
  const pick = h("select", { name: "patient", "aria-label": "Patient" }, patients.map((p) => h("option", { value: p.id }, p.name)));
  show(h("h1", {}, "Devices"),
    h("section", { class: "card" }, h("table", { id: "devices" }, h("thead", {}, h("tr", {}, ["Device", "Kind", "Status", "Data rate", "Signal", "Sensors", "In use by", ""].map((t) => h("th", {}, t)))), tbody), checkOut),
    mayChange() ? h("section", { class: "card" }, h("h2", {}, "Bluetooth gloves"), scanBtn, scanState, err,
      h("table", { id: "found" }, h("thead", {}, h("tr", {}, ["Name", "Address", "Signal", "Kind", ""].map((t) => h("th", {}, t)))), found)) : "",
    h("section", { class: "card" }, h("h2", {}, "Environment check"),
      patients.length && mayChange() ? h("p", {}, "Hold the hand still with the glove on; the check compares the field with the calibrations. ", h("label", { class: "inline" }, "Patient ", pick),
        h("button", { type: "button", onclick: () => { location.hash = `#/patients/${pick.value}/wizard/check`; } }, "Run the environment check"))
        : h("p", { class: "muted" }, "Create a patient with a hand profile first.")));
  await refresh();
  while (alive) {  // status and data rate stay current while the page is open
    await sleep(2000);
    if (alive) await refresh().catch(() => {});
  }
}
