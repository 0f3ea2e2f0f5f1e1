// Plots drawn on <canvas> without a library: a scrolling line plot for live angles and a
// small x–y plot for progress across sessions. Shared by the clinician pages and the share view.

const COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];
// more missing frames than this (or this many frame intervals of time) break a live line
const GAP_FRAMES = 3;

function setup(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const w = canvas.clientWidth || canvas.width, h = canvas.clientHeight || canvas.height;
  if (canvas.width !== Math.round(w * ratio)) { canvas.width = Math.round(w * ratio); canvas.height = Math.round(h * ratio); }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  ctx.clearRect(0, 0, w, h);
  return { ctx, w, h };
}

function frame(ctx, w, h, pad, yMin, yMax, unit) {
  ctx.strokeStyle = "#ccc"; ctx.fillStyle = "#555"; ctx.lineWidth = 1; ctx.font = "11px sans-serif";
  const step = niceStep((yMax - yMin) / 4);
  for (let v = Math.ceil(yMin / step) * step; v <= yMax; v += step) {
    const y = pad.t + (h - pad.t - pad.b) * (1 - (v - yMin) / (yMax - yMin));
    ctx.beginPath(); ctx.moveTo(pad.l, y); ctx.lineTo(w - pad.r, y); ctx.stroke();
    ctx.fillText(`${Math.round(v)}${unit}`, 2, y + 4);
  }
}

/** The stream's `t` (s since the session's start) as m:ss, or s below a minute. */
export function clock(t) {
  if (t < 60) return `${Math.round(t)} s`;
  const m = Math.floor(t / 60), s = Math.round(t - 60 * m);
  return s === 60 ? `${m + 1}:00` : `${m}:${String(s).padStart(2, "0")}`;
}

/** Ticks and labels of a time axis along `yAxis` from t0 to t1 (s, the session's clock);
 *  the labels drawn (for the tests and screen readers). */
function timeAxis(ctx, x, t0, t1, yAxis, w) {
  const step = niceStep((t1 - t0) / 5);
  ctx.strokeStyle = "#999"; ctx.fillStyle = "#555"; ctx.font = "10px sans-serif"; ctx.lineWidth = 1;
  const labels = [];
  for (let t = Math.ceil(Math.max(t0, 0) / step) * step; t <= t1 + 1e-9; t += step) {
    const px = x(t), text = clock(t), half = ctx.measureText(text).width / 2;
    ctx.beginPath(); ctx.moveTo(px, yAxis); ctx.lineTo(px, yAxis + 3); ctx.stroke();
    ctx.fillText(text, Math.min(Math.max(px - half, 0), w - 2 * half), yAxis + 13);
    labels.push(text);
  }
  return labels;
}

/** A mark's label beside its line at `px`, whole: right of the line when it fits before
 *  `right`, else left of it, shortened with "…" only where the plot is narrower than the
 *  label. Returns what was drawn and where ({label, x0, x1}). */
function markLabel(ctx, label, px, left, right, y) {
  ctx.font = "10px sans-serif"; ctx.fillStyle = "#b3472b";
  let text = label;
  while (text.length > 1 && ctx.measureText(text).width > right - left - 4) text = `${text.slice(0, -2)}…`;
  const width = ctx.measureText(text).width;
  const x0 = px + 2 + width <= right ? px + 2 : Math.max(left, px - 2 - width);
  ctx.fillText(text, x0, y);
  return { label: text, x0: Math.round(x0), x1: Math.round(x0 + width) };
}

function niceStep(raw) {
  const p = 10 ** Math.floor(Math.log10(Math.max(raw, 1e-9)));
  for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

/** A live line plot of a few named series over the last `windowS` seconds (t in s, y in °). */
export class LinePlot {
  constructor(canvas, names, { windowS = 10, yMin = -20, yMax = 110, unit = "°", title = "" } = {}) {
    Object.assign(this, { canvas, names, windowS, yMin, yMax, unit, title });
    this.data = names.map(() => []);
    this.marks = [];
    this.spans = [];  // [t0, t1] stretches shaded as disturbed (magnetic disturbance)
    this.open = false;
    this.pending = false;
    this.draw();
  }

  /** Adds one sample: `t` seconds, `values` an object name → number (null/undefined = gap).
   *  `seq` (the stream's frame number), when given, tells missed frames: a jump of more than
   *  GAP_FRAMES frames in `seq`, or in `t` of more than GAP_FRAMES frame intervals, breaks the
   *  lines there instead of joining the two sides with a straight line that looks like motion. */
  push(t, values, seq) {
    const gap = this.last !== undefined && this.gapBefore(t, seq);
    if (gap) {
      this.breaks = (this.breaks || 0) + 1;
      this.canvas.dataset.breaks = String(this.breaks);
      this.data.forEach((d) => d.push([t, null]));
    }
    if (typeof seq === "number") {  // the frame interval: consecutive frames' spacing, smoothed
      const dt = t - this.last;
      if (!gap && seq - this.lastSeq === 1 && dt > 0) this.frameS = this.frameS ? 0.95 * this.frameS + 0.05 * dt : dt;
      this.lastSeq = seq;
    }
    this.names.forEach((n, i) => {
      const v = values[n];
      this.data[i].push([t, typeof v === "number" && isFinite(v) ? v : null]);
      const cut = t - this.windowS;
      while (this.data[i].length && this.data[i][0][0] < cut) this.data[i].shift();
    });
    this.last = t;
    this.redraw();
  }

  /** Whether frames are missing between the last sample and one at `t` (frame `seq`). */
  gapBefore(t, seq) {
    if (typeof seq === "number" && typeof this.lastSeq === "number" && seq - this.lastSeq > GAP_FRAMES) return true;
    return !!this.frameS && t - this.last > GAP_FRAMES * this.frameS;
  }

  /** A dashed vertical line at `t` with its label (an event mark). */
  mark(t, label) { this.marks.push([t, label]); this.redraw(); }

  /** The sample at `t` is disturbed (`on`) or not: disturbed samples are shaded as one stretch. */
  shade(t, on) {
    if (on && this.open) this.spans[this.spans.length - 1][1] = t;
    else if (on) this.spans.push([t, t]);
    this.open = on;
    while (this.spans.length && this.spans[0][1] < t - this.windowS) this.spans.shift();
  }

  redraw() {
    if (!this.pending) { this.pending = true; requestAnimationFrame(() => { this.pending = false; this.draw(); }); }
  }

  draw() {
    const { ctx, w, h } = setup(this.canvas);
    const pad = { l: 34, r: 8, t: 16, b: 20 };
    frame(ctx, w, h, pad, this.yMin, this.yMax, this.unit);
    ctx.fillStyle = "#222"; ctx.font = "bold 12px sans-serif"; ctx.fillText(this.title, pad.l, 12);
    const t1 = Math.max(this.last ?? this.windowS, this.windowS), t0 = t1 - this.windowS;
    const x = (t) => pad.l + (w - pad.l - pad.r) * (t - t0) / this.windowS;
    const y = (v) => pad.t + (h - pad.t - pad.b) * (1 - (Math.min(Math.max(v, this.yMin), this.yMax) - this.yMin) / (this.yMax - this.yMin));
    let shaded = 0;
    for (const [a, b] of this.spans) {  // disturbed stretches, under the lines
      if (b < t0 || a > t1) continue;
      shaded += 1;
      ctx.fillStyle = "rgba(231, 111, 81, 0.18)";
      ctx.fillRect(x(Math.max(a, t0)), pad.t, Math.max(2, x(Math.min(b, t1)) - x(Math.max(a, t0))), h - pad.t - pad.b);
    }
    this.canvas.dataset.disturbed = String(shaded);  // stretches shaded in view (the tests read it)
    this.canvas.dataset.axis = timeAxis(ctx, x, t0, t1, h - pad.b, w).join(" ");
    const drawn = [];
    for (const [t, label] of this.marks) {
      if (t < t0 || t > t1) continue;
      ctx.strokeStyle = "#e76f51"; ctx.lineWidth = 1; ctx.setLineDash([3, 3]); ctx.beginPath();
      ctx.moveTo(x(t), pad.t); ctx.lineTo(x(t), h - pad.b); ctx.stroke(); ctx.setLineDash([]);
      drawn.push(markLabel(ctx, label, x(t), pad.l, w - pad.r, pad.t + 10 + 11 * (drawn.length % 3)));
    }
    this.canvas.dataset.marks = JSON.stringify(drawn);
    this.names.forEach((n, i) => {
      ctx.strokeStyle = COLOURS[i % COLOURS.length]; ctx.lineWidth = 2; ctx.beginPath();
      let drawing = false;
      for (const [t, v] of this.data[i]) {
        if (v === null) { drawing = false; continue; }
        if (drawing) ctx.lineTo(x(t), y(v)); else ctx.moveTo(x(t), y(v));
        drawing = true;
      }
      ctx.stroke();
    });
    ctx.font = "11px sans-serif";
    let right = w - pad.r;
    for (let i = this.names.length - 1; i >= 0; i--) {  // legend, right-aligned
      const label = this.names[i].toUpperCase().replace("_", " ");
      right -= ctx.measureText(label).width + 8;
      ctx.fillStyle = COLOURS[i % COLOURS.length];
      ctx.fillText(label, right, 12);
    }
  }
}

/** A trace of one value over time (e.g. a wizard's peak change in µT); y range grows to fit. */
export class Trace extends LinePlot {
  constructor(canvas, name, opts = {}) { super(canvas, [name], { windowS: 30, yMin: 0, yMax: 10, unit: "", ...opts }); }
  push(t, values) {
    const v = values[this.names[0]];
    if (typeof v === "number" && v > this.yMax) this.yMax = niceStep(v) * Math.ceil(v / niceStep(v) + 0.01);
    super.push(t, values);
  }
}

/** A small plot across sessions: labels (x) and named series of values (null = not
 *  measured), joined by lines, with dashed reference bands [[value, label]]. */
export function pointsPlot(canvas, labels, series, { unit = "°", title = "", bands = [] } = {}) {
  const { ctx, w, h } = setup(canvas);
  const pad = { l: 40, r: 10, t: 18, b: 18 };
  const values = series.flatMap(([, vs]) => vs).filter((v) => typeof v === "number");
  const yMax = Math.max(10, ...values, ...bands.map((b) => b[0])) * 1.1, yMin = Math.min(0, ...values);
  frame(ctx, w, h, pad, yMin, yMax, unit);
  const y = (v) => pad.t + (h - pad.t - pad.b) * (1 - (v - yMin) / (yMax - yMin));
  for (const [v, label] of bands) {
    ctx.strokeStyle = "#e0a000"; ctx.setLineDash([4, 3]); ctx.beginPath();
    ctx.moveTo(pad.l, y(v)); ctx.lineTo(w - pad.r, y(v)); ctx.stroke(); ctx.setLineDash([]);
    ctx.fillStyle = "#a07000"; ctx.fillText(label, w - pad.r - 60, y(v) - 3);
  }
  ctx.fillStyle = "#222"; ctx.font = "bold 12px sans-serif"; ctx.fillText(title, pad.l, 12);
  const n = labels.length;
  const x = (i) => pad.l + (w - pad.l - pad.r) * (n > 1 ? i / (n - 1) : 0.5);
  let right = w - pad.r;
  series.forEach(([name, vs], k) => {
    const colour = COLOURS[k % COLOURS.length];
    ctx.strokeStyle = colour; ctx.fillStyle = colour; ctx.lineWidth = 2; ctx.beginPath();
    let drawing = false;
    vs.forEach((v, i) => {
      if (typeof v !== "number") { drawing = false; return; }
      if (drawing) ctx.lineTo(x(i), y(v)); else ctx.moveTo(x(i), y(v));
      drawing = true;
    });
    ctx.stroke();
    vs.forEach((v, i) => { if (typeof v === "number") { ctx.beginPath(); ctx.arc(x(i), y(v), 3, 0, 2 * Math.PI); ctx.fill(); } });
    if (series.length > 1) {  // legend, right-aligned
      ctx.font = "11px sans-serif";
      const label = name.toUpperCase();
      right -= ctx.measureText(label).width + 8;
      ctx.fillText(label, right, 12);
    }
  });
  ctx.fillStyle = "#555"; ctx.font = "10px sans-serif";
  labels.forEach((label, i) => ctx.fillText(label, Math.min(x(i) - 10, w - 60), h - 4));
}

/** Live angle plots, one canvas per finger (MCP and PIP), fed by stream messages. */
export class FingerPlots {
  constructor(container, fingers) {
    container.replaceChildren();
    this.plots = {};
    for (const f of fingers) {
      const c = document.createElement("canvas");
      c.className = "plot"; c.dataset.finger = f; c.setAttribute("aria-label", `${f} MCP and PIP angles`);
      container.appendChild(c);
      this.plots[f] = new LinePlot(c, ["mcp", "pip"], { title: f });
    }
  }
  /** One docs/api.md stream message with `seq` and `fingers`. */
  push(msg) {
    for (const [f, plot] of Object.entries(this.plots)) {
      plot.shade(msg.t, msg.status === "disturbed");
      plot.push(msg.t, (msg.fingers || {})[f] || {}, msg.seq);
    }
  }
  mark(t, label) { for (const plot of Object.values(this.plots)) plot.mark(t, label); }
}

/** A whole trace t (s) → value on a fixed y range, with a dashed target line (the wizard's
 *  knuckle angle against 90°). */
export function tracePlot(canvas, t, values, { title = "", target = null, yMin = -20, yMax = 120, unit = "°" } = {}) {
  const { ctx, w, h } = setup(canvas);
  const pad = { l: 34, r: 8, t: 16, b: 20 };
  frame(ctx, w, h, pad, yMin, yMax, unit);
  const t1 = Math.max(10, t.length ? t[t.length - 1] : 0);
  const x = (s) => pad.l + (w - pad.l - pad.r) * s / t1;
  canvas.dataset.axis = timeAxis(ctx, x, 0, t1, h - pad.b, w).join(" ");
  const y = (v) => pad.t + (h - pad.t - pad.b) * (1 - (Math.min(Math.max(v, yMin), yMax) - yMin) / (yMax - yMin));
  if (target !== null) {
    ctx.strokeStyle = "#e0a000"; ctx.setLineDash([5, 4]); ctx.beginPath();
    ctx.moveTo(pad.l, y(target)); ctx.lineTo(w - pad.r, y(target)); ctx.stroke(); ctx.setLineDash([]);
    ctx.fillStyle = "#a07000"; ctx.fillText(`target ${target}${unit}`, w - pad.r - 70, y(target) - 3);
  }
  ctx.fillStyle = "#222"; ctx.font = "bold 12px sans-serif"; ctx.fillText(title, pad.l, 12);
  ctx.strokeStyle = COLOURS[0]; ctx.lineWidth = 2; ctx.beginPath();
  let drawing = false;
  t.forEach((s, i) => {
    const v = values[i];
    if (typeof v !== "number") { drawing = false; return; }
    if (drawing) ctx.lineTo(x(s), y(v)); else ctx.moveTo(x(s), y(v));
    drawing = true;
  });
  ctx.stroke();
}
