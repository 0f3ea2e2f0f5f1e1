// Tiny DOM helpers: build elements without innerHTML (no injection from stored names).

/** h("tag", {attr: value, onclick: fn}, ...children) → an element. */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
    else if (k === "text") el.textContent = v;
    else el.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) if (c !== null && c !== undefined && c !== false) el.append(c instanceof Node ? c : String(c));
  return el;
}

/** Replaces the page's content. */
export function show(...children) {
  const app = document.getElementById("app");
  app.replaceChildren(...children);
  return app;
}

/** A labelled input: the <label> wraps the text and the field so getByLabel finds it. */
export function field(label, attrs = {}) {
  const input = h("input", attrs);
  return { label: h("label", {}, label, " ", input), input };
}

/** An element that shows an error message (role=alert). */
export function errorBox() { return h("p", { class: "error", role: "alert" }); }

/** Pages that hold a socket or a timer register a cleanup; the router runs it on the next route. */
let cleanup = null;
export function onLeave(fn) { cleanup = fn; }
export function leave() { if (cleanup) { const c = cleanup; cleanup = null; c(); } }

export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
export const fmt = (v, d = 1) => (typeof v === "number" ? v.toFixed(d) : "—");
/** An API timestamp (ISO 8601, UTC) as "YYYY-MM-DD HH:MM", or with `seconds` ":SS" too. */
export const when = (iso, seconds = false) => iso.replace("T", " ").slice(0, seconds ? 19 : 16);
