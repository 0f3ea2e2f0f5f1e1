// What the stream says of the trust in its poses: a magnetic disturbance's banner while it lasts
// and the misfit warning. Used by the live page and the share view.
import { fmt, h } from "./dom.js";

/** A magnetic disturbance (a banner while it lasts) and the misfit warning, from the stream's
 *  `disturbance` and `misfit` events (docs/api.md §6); each start and end is logged in `log`
 *  (a list, or none). `take(msg)` is true for the messages it handles. */
export function trustAlerts(log = null) {
  const banner = h("div", { id: "disturbance", class: "banner", role: "alert", hidden: true });
  const misfit = h("div", { id: "misfit-warning", class: "banner", role: "alert", hidden: true });
  const note = (kind, text) => { if (log) log.append(h("li", { "data-event": kind }, text)); };
  const take = (msg) => {
    if (msg.event === "disturbance" && msg.state === "start") {
      banner.textContent = `Magnetic disturbance since ${fmt(msg.t)} s (steel, a phone or a magnet near the hand?): these poses are left out of the range of motion.`;
      banner.hidden = false;
      note("disturbance", `${fmt(msg.t)} s: magnetic disturbance`);
    } else if (msg.event === "disturbance") {
      banner.hidden = true;
      note("disturbance-end", `${fmt(msg.t)} s: magnetic disturbance ended (${fmt(msg.duration_s)} s left out)`);
    } else if (msg.event === "misfit" && msg.state !== "end") {
      misfit.textContent = `Warning: ${msg.message}`;
      misfit.dataset.culprit = msg.culprit || "";
      misfit.hidden = false;
      note("misfit", `${fmt(msg.t)} s: the calibration fits poorly`);
    } else if (msg.event === "misfit") {
      misfit.hidden = true;
      note("misfit-end", `${fmt(msg.t)} s: the calibration fits again`);
    } else return false;
    return true;
  };
  return { banner, misfit, take };
}
