"""A session through a link drop on the in-process server's simulated glove: does every export
last as long as the session?

    .venv/bin/python bench/gaps.py [--frames 8000] [--drop 0.3] [--speed 10]

The glove (100 Hz, its clock `--speed` × real time) records `--frames` frames, loses its link
for `--drop` s of wall time (`--drop` × `--speed` s of device time), records as many again and
stops; once the final estimate is done, prints the session's counters, its time span, the BVH's
and C3D's length, the gaps of the JSON export, and how long the BVH would have been with every
frame packed at the fixed rate (as before the timeline).
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
import time
from pathlib import Path

import c3d
from bvh import Bvh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.server.flow import live_session, new_patient, wait_until
from tests.server.in_process import InProcessServer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=8000)
    parser.add_argument("--drop", type=float, default=0.3)
    parser.add_argument("--speed", type=float, default=10.0)
    args = parser.parse_args()
    srv = InProcessServer(Path(tempfile.mkdtemp()), None, sim_speed=args.speed).start()
    try:
        with srv.client(srv.token()) as c:
            sid = live_session(c, new_patient(c, "Bench")["id"])

            def count() -> int:
                return int(c.get(f"/api/sessions/{sid}").json()["frame_count"])
            wait_until(lambda: count() > args.frames, every=0.05)
            c.post("/api/devices/sim/simulate", json={"drop_s": args.drop})
            time.sleep(args.drop)
            wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["state"] == "running",
                       every=0.02)
            after = count()
            wait_until(lambda: count() > after + args.frames, every=0.05)
            c.post(f"/api/sessions/{sid}/stop")
            wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["poses"] == "final")
            s = c.get(f"/api/sessions/{sid}").json()

            def export(fmt: str) -> bytes:
                return bytes(c.get(f"/api/sessions/{sid}/export", params={"format": fmt}).content)
            doc = c.get(f"/api/sessions/{sid}/export", params={"format": "json"}).json()
            motion = Bvh(export("bvh").decode())
            reader = c3d.Reader(io.BytesIO(export("c3d")))
    finally:
        srv.stop()
    t = [row[0] for row in doc["frames"]]
    print(f"frames {s['frame_count']}, device_gaps {s['device_gaps']}, live poses "
          f"{s['live_poses']}, live skipped {s['live_skipped']}")
    print(f"session t {t[0]:.2f} … {t[-1]:.2f} s; BVH {motion.nframes} frames × "
          f"{motion.frame_time} s = {(motion.nframes - 1) * motion.frame_time:.2f} s; C3D "
          f"{reader.last_frame - reader.first_frame + 1} frames at {reader.point_rate:g} Hz")
    print(f"packed at the fixed rate: {(s['frame_count'] - 1) * motion.frame_time:.2f} s")
    for gap in doc["gaps"]:
        print("gap", gap)


if __name__ == "__main__":
    main()
