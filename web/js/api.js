// The server's API from the browser: the bearer token (kept in sessionStorage), JSON calls
// with readable errors, and downloads of exports as Blobs.

const KEY = "maghand.token";

export function token() { return sessionStorage.getItem(KEY); }
export function setToken(t) { if (t) sessionStorage.setItem(KEY, t); else sessionStorage.removeItem(KEY); if (!t) user = null; }

let user = null;
/** The logged-in user ({username, role}) once the router has read it, else null. */
export function me() { return user; }
export function setMe(u) { user = u; }
/** Whether the user may change things (clinicians and admins; viewers only read). */
export function mayChange() { return !!user && user.role !== "viewer"; }

/** An API error: the HTTP status and the server's `detail` line. */
export class ApiError extends Error {
  constructor(status, detail) {
    super(typeof detail === "string" ? detail : JSON.stringify(detail));
    this.status = status;
    this.detail = detail;
  }
}

/** Calls the API; JSON in and out. A 401 drops the token and goes to the login page. */
export async function api(path, { method = "GET", body, form, raw = false } = {}) {
  const headers = {};
  const t = token();
  if (t) headers.Authorization = `Bearer ${t}`;
  let payload;
  if (form) payload = new URLSearchParams(form);
  else if (body !== undefined) { headers["Content-Type"] = "application/json"; payload = JSON.stringify(body); }
  const r = await fetch(path, { method, headers, body: payload });
  if (raw && r.ok) return r;
  const text = await r.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch { data = text; }
  if (!r.ok) {
    if (r.status === 401 && !form) { setToken(null); if (location.hash !== "#/login") location.hash = "#/login"; }
    throw new ApiError(r.status, (data && data.detail) || `${r.status} ${r.statusText}`);
  }
  return { status: r.status, data };
}

/** Fetches a file with the bearer token and saves it under the server's file name. */
export async function download(path, fallbackName) {
  const r = await api(path, { raw: true });
  const blob = await r.blob();
  const cd = r.headers.get("content-disposition") || "";
  const m = /filename="?([^";]+)"?/.exec(cd);
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = m ? m[1] : fallbackName;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}

/** The WebSocket URL of a session's live stream (the token goes in the query). */
export function streamUrl(sessionId, tok) {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  return `${proto}://${location.host}/api/sessions/${encodeURIComponent(sessionId)}/stream?token=${encodeURIComponent(tok)}`;
}
