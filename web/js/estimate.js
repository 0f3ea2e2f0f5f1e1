// Which poses a stopped session's report shows, and the final estimate's progress: while the
// offline estimate runs, a progress bar polls it (GET /api/sessions/{id}/estimates/{eid}); when
// it is done the caller re-renders with it, without a reload. Also says why the live poses are
// fewer than the session's frames (frames the live estimate skipped while it fell behind).
import { api } from "./api.js";
import { fmt, h, onLeave, sleep } from "./dom.js";

const PENDING = ["queued", "running"];
const NAME = (e) => (e.kind === "final" ? "final estimate" : "re-estimate");
const POLL_MS = 1000;

/** What the frame counts say: the session's frames, the live poses, skipped and lost frames. */
export function framesNote(session) {
  const parts = [`${session.frame_count} frames recorded`];
  if (session.device_gaps) parts.push(`${session.device_gaps} lost on the way from the glove (gaps in the timeline)`);
  if (session.live_skipped) {
    parts.push(`the live view posed ${session.live_poses} of them: ${session.live_skipped} were skipped while the live estimate fell behind; the final estimate covers every recorded frame`);
  }
  return parts.join("; ") + ".";
}

/** The offline estimate still to finish (the newest queued or running one), or null. */
function pending(session) {
  const open = session.estimates.filter((e) => e.kind !== "live" && PENDING.includes(e.state));
  return open.length ? open[open.length - 1] : null;
}

/**
 * The card above the report: which estimate it shows, the frame counts, and while an offline
 * estimate runs its progress; `onDone()` is called once it finishes (to show its poses).
 */
export async function estimateCard(sessionId, rep, onDone) {
  let session = (await api(`/api/sessions/${sessionId}`)).data;
  const shown = session.estimates.find((e) => e.id === rep.estimate_id);
  const which = shown && shown.kind !== "live" ? `the ${NAME(shown)} (offline, every frame)` : "the live poses";
  const card = h("section", { class: "card", id: "estimate-status" },
    h("p", {}, "This report shows ", h("strong", { "data-poses": rep.poses }, which), ". ", h("span", { class: "muted", id: "frames-note" }, framesNote(session))));
  let alive = true;
  onLeave(() => { alive = false; });
  const job = pending(session);
  if (job) follow(sessionId, card, job, onDone, () => alive);
  else if (rep.poses === "live" && session.state !== "running") {
    // The report was read before an offline estimate finished, or was queued: follow it
    // once it shows (for a short while; a server without final estimates queues none).
    (async () => {
      for (let i = 0; i < 15 && alive; i++) {
        if (session.poses === "final") { alive = false; onDone(); return; }
        const next = pending(session);
        if (next) { follow(sessionId, card, next, onDone, () => alive); return; }
        await sleep(POLL_MS);
        try { session = (await api(`/api/sessions/${sessionId}`)).data; } catch { /* next turn */ }
      }
    })();
  }
  return card;
}

/** A progress bar in `card` for the offline estimate `job`, polled until it ends. */
function follow(sessionId, card, job, onDone, alive) {
  const bar = h("progress", { id: "final-progress", max: "1", value: String(job.progress) });
  const label = h("span", { id: "final-progress-text" });
  const setLabel = (e) => { label.textContent = e.state === "queued" ? "queued" : `${fmt(100 * e.progress, 0)} %`; bar.value = e.progress; };
  setLabel(job);
  card.append(h("p", {}, `The ${NAME(job)} is being computed: `, bar, " ", label));
  (async () => {
    while (alive()) {
      await sleep(POLL_MS);
      if (!alive()) return;
      let e;
      try { e = (await api(`/api/sessions/${sessionId}/estimates/${job.id}`)).data; } catch { continue; }
      if (e.state === "done") { onDone(); return; }
      if (e.state === "failed") { label.textContent = `failed: ${e.message}`; label.className = "error"; return; }
      setLabel(e);
    }
  })();
}
