// A "Full screen" button for the embedded 3D hand: the iframe alone fills the screen (Esc,
// or the button again, returns). Used by the live page and the share view.
import { h } from "./dom.js";

/** The button for `iframe`; its text follows the state (also when Esc leaves). */
export function fullscreenButton(iframe) {
  const button = h("button", { type: "button", class: "secondary fullscreen", "aria-pressed": "false" }, "Full screen");
  button.addEventListener("click", async () => {
    try {
      if (document.fullscreenElement) await document.exitFullscreen();
      else await iframe.requestFullscreen();
    } catch { /* refused (no user gesture, or not allowed here): the view stays as it is */ }
  });
  document.addEventListener("fullscreenchange", () => {
    const on = document.fullscreenElement === iframe;
    button.textContent = on ? "Leave full screen" : "Full screen";
    button.setAttribute("aria-pressed", String(on));
  });
  return button;
}
