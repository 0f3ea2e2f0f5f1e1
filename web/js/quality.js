// A calibration's quality (server/wizards.py) in a clinician's words: each key labelled, with
// its unit and a sensible rounding, instead of the raw JSON (`residual_uT`, 16-digit floats).
// The wizards' result and the patient's list of calibrations both use it.

const pct = (v) => `${Math.round(100 * v)} %`;
const num = (v, d) => (typeof v === "number" && isFinite(v) ? v.toFixed(d) : "—");
const yes = (v) => (v ? "yes" : "no");

/** The entry of a per-sensor object with the largest (or, `low`, smallest) value. */
function extreme(obj, low = false) {
  const entries = Object.entries(obj || {}).filter(([, v]) => typeof v === "number");
  if (!entries.length) return null;
  return entries.reduce((a, b) => ((low ? b[1] < a[1] : b[1] > a[1]) ? b : a));
}

function perSensor(obj, format) {
  const entries = Object.entries(obj || {});
  return entries.length ? entries.map(([s, v]) => `${s} ${format(v)}`).join(", ") : "none";
}

/** key → [label, value formatter(value, the whole quality)] per calibration kind. */
const LABELS = {
  iron: {
    coverage: ["Field directions covered", (v, q) => {
      const low = extreme(v, true);
      return low ? `lowest ${pct(low[1])} (sensor ${low[0]}); ${pct(q.required_coverage ?? 0.5)} needed` : "—";
    }],
    spread: ["Field strength variation after correction", (v) => {
      const high = extreme(v);
      return high ? `at most ${num(100 * high[1], 1)} % (sensor ${high[0]}); 0 % is ideal` : "—";
    }],
    missing_sensors: ["Sensors left out", (v) => (v && v.length ? v.join(", ") : "none")],
    axes_turned_deg: ["Sensor axes realigned", (v) => perSensor(v, (d) => `${num(d, 0)}°`)],
    field_uT: ["Earth's field measured", (v) => `${num(v, 1)} µT`],
  },
  fit: {
    residual_uT: ["Fit residual (RMS per reading)", (v) => `${num(v, 2)} µT`],
    noise_uT: ["Sensor noise", (v) => `${num(v, 2)} µT`],
    gain: ["Magnet strength factor", (v) => `${num(v, 2)} (1.00 = as entered)`],
    with_glide: ["Tendon glide used in the fit", yes],
    barely_told_apart: ["Fingers hard to tell apart", String],
    note: ["Note", String],
  },
  glide: {
    duration_s: ["Duration", (v) => `${num(v, 1)} s`],
    holds: ["Bent poses held", (v) => `${v} of 6`],
    refit: ["Fit made again with the glide", yes],
    note: ["Note", String],
  },
  check: {
    ok: ["Result", (v) => (v
      ? "The room is fine: the field and its noise match the calibration."
      : "Disturbed: the field or its noise differs from the calibration (see below).")],
    deviation_uT: ["Largest field difference", (v) => {
      const high = extreme(v);
      return high ? `${num(high[1], 1)} µT (sensor ${high[0]}); up to 5 µT is fine` : "—";
    }],
    noise_uT: ["Noise now", (v, q) => `${num(v, 2)} µT` +
      (typeof q.reference_noise_uT === "number" ? ` (${num(q.reference_noise_uT, 2)} µT at calibration)` : "")],
    reference_noise_uT: null,  // shown with the noise
    against: ["Compared with", String],
  },
};
LABELS.gesture = LABELS.fit;
const UNITS = [["_uT", "µT"], ["_deg", "°"], ["_s", "s"], ["_mm", "mm"]];

/** A key the tables do not know: its words, and its unit from the suffix. */
function fallback(key, value) {
  let label = key, unit = "";
  for (const [suffix, u] of UNITS) if (key.endsWith(suffix)) { label = key.slice(0, -suffix.length); unit = ` ${u}`; }
  label = label.replace(/_/g, " ");
  const show = (v) => (typeof v === "number" ? `${Number(v.toPrecision(3))}${unit}` : typeof v === "boolean" ? yes(v)
    : Array.isArray(v) ? v.map(show).join(", ") || "none" : v && typeof v === "object" ? perSensor(v, show) : String(v));
  return [label.charAt(0).toUpperCase() + label.slice(1), show(value)];
}

/** [[label, text], ...] for a calibration of `kind` (iron, gesture or fit, glide, check). */
export function qualityRows(kind, quality) {
  const known = LABELS[kind] || {};
  const rows = [];
  for (const [key, value] of Object.entries(quality || {})) {
    if (key in known) {
      if (known[key]) rows.push([known[key][0], known[key][1](value, quality)]);
    } else rows.push(fallback(key, value));
  }
  return rows;
}

/** One line for a list: the first two rows, "label: text; label: text". */
export function qualityLine(kind, quality) {
  return qualityRows(kind, quality).slice(0, 2).map(([l, t]) => `${l}: ${t}`).join("; ");
}
