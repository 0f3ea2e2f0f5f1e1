// The states of a recording as the API gives them (server/states.py's RecordingState).
export const STATE = Object.freeze({
  RUNNING: "running",
  DEVICE_LOST: "device_lost",
  STOPPED: "stopped",
  RECORDING: "recording",
  FITTING: "fitting",
  REJECTED: "rejected",
});
// A session in these states is taking frames: it has a live view.
export const LIVE_STATES = Object.freeze([STATE.RUNNING, STATE.DEVICE_LOST]);
