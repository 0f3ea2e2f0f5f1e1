// The sessions this browser tab started or watched while they recorded (sessionStorage), so
// that logging out can warn while one still records: the session goes on without anyone
// watching, until someone stops it.
import { api } from "./api.js";
import { LIVE_STATES } from "./states.js";

const KEY = "maghand.running";
const read = () => { try { return JSON.parse(sessionStorage.getItem(KEY) || "[]"); } catch { return []; } };
const write = (ids) => { if (ids.length) sessionStorage.setItem(KEY, JSON.stringify(ids)); else sessionStorage.removeItem(KEY); };

export function rememberRunning(id) { const ids = read(); if (!ids.includes(id)) write([...ids, id]); }
export function forgetRunning(id) { write(read().filter((x) => x !== id)); }
export function forgetAllRunning() { write([]); }

/** The remembered sessions that still record now (asked of the server; the rest are forgotten). */
export async function stillRunning() {
  const running = [];
  for (const id of read()) {
    try {
      const s = (await api(`/api/sessions/${encodeURIComponent(id)}`)).data;
      if (LIVE_STATES.includes(s.state)) running.push(s); else forgetRunning(id);
    } catch { forgetRunning(id); }
  }
  return running;
}
