"""A live recording on a BLE glove (bleak's real API over the fake backend) into a real
SQLite database: every frame the bracket notified is stored, in order, across a link drop
(state device_lost, then running again), and stopping writes the rest."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
from sqlalchemy import select

from server.devices.ble import BleGlove
from server.live.fanout import Hub
from server.live.session import LiveRecording
from server.storage import models
from server.storage.db import Database, migrate
from server.storage.frames import load_recording
from tests.server.devices.fake_bleak import FakeBracket, fake_backends


def test_ble_glove_session_keeps_every_notified_frame_across_a_drop(tmp_path: Path) -> None:
    db = Database(f"sqlite:///{tmp_path / 'ble.sqlite3'}")
    migrate(db.engine)
    bracket = FakeBracket("AA:00:00:00:00:09", "MagHand-Z")
    glove = BleGlove("ble-z", local_name="MagHand-Z", backend=fake_backends(bracket),
                     backoff_base=0.05, backoff_max=0.1)
    states: list[str] = []

    async def body() -> None:
        hub = Hub()
        viewer = hub.subscribe("rec")
        await glove.connect()
        with db.session() as s:
            user = models.User(username="u", password_hash="x", role="clinician")
            s.add(user)
            s.flush()
            patient = models.Patient(name="P", created_by=user.id)
            s.add(patient)
            s.flush()
            s.add(models.Recording(id="rec", kind="iron", patient_id=patient.id,
                                   device_id=glove.id, sensor_ids=glove.sensor_ids,
                                   created_by=user.id))
        live = LiveRecording(db, "rec", glove, hub, estimator=None, estimate_id=None,
                             flush_interval_s=0.1, max_lag=50)
        await live.start()
        await asyncio.sleep(0.3)
        states.append(live.state)
        bracket.drop_link(down_for=0.3)
        for _ in range(200):  # the watcher reports the drop, then the return
            await asyncio.sleep(0.02)
            if states[-1] != live.state:
                states.append(live.state)
            if states[-1] == "running" and "device_lost" in states:
                break
        await asyncio.sleep(0.3)
        await live.stop()
        events = []
        while not viewer.queue.empty():
            message = viewer.queue.get_nowait()
            assert isinstance(message, dict)  # no estimator: events only
            events.append(message.get("event"))
        assert "device_lost" in events and "device_resumed" in events and "stopped" in events

    asyncio.run(asyncio.wait_for(body(), 30.0))
    assert states[0] == "running" and "device_lost" in states and states[-1] == "running"
    with db.session() as s:
        rec = s.scalars(select(models.Recording)).one()
        stored = load_recording(s, rec)
        device_seqs = list(s.scalars(select(models.RawFrame.device_seq)
                                     .order_by(models.RawFrame.seq)))
    sent = bracket.sent
    assert rec.state == "stopped" and rec.frame_count == stored.n_frames == len(sent)
    assert device_seqs == [seq for seq, _ in sent]  # every notified frame, in order
    assert rec.device_gaps > 0  # the frames sampled while the link was down
    np.testing.assert_allclose(stored.raw, np.stack([raw for _, raw in sent]), atol=1e-4)
    assert np.all(np.diff(stored.t) > 0)
    db.close()
