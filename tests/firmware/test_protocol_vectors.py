"""The bracket firmware (C) and the server's decoder (Python) agree on docs/protocol.md: frames
the C packer makes decode in Python, commands Python encodes get the replies the protocol
names from the C control handler, both from the committed vectors and live."""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from server.devices import protocol as p
from tests.firmware.conftest import FIRMWARE, LIS3MDL_LSB_PER_GAUSS, VectorTool
from tests.tiers import examples

VECTORS = json.loads((FIRMWARE / "vectors" / "protocol-v1.json").read_text(encoding="utf-8"))


def f32(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


@dataclass(frozen=True)
class FrameSpec:
    """What the vector tool's `frame` line packs (tests/vector_tool.c)."""

    seq: int
    t_us: int
    code: int
    scale: float
    start: bool
    quat_kind: int  # 0 none, 1 Q14, 2 float32
    counts: np.ndarray  # (N, 3) int
    quat: list[float] | None

    @classmethod
    def parse(cls, text: str) -> FrameSpec:
        """SEQ T_US CODE SCALE START QUAT N counts... [quaternion]"""
        w = text.split()
        n = int(w[6])
        counts = np.array([int(c) for c in w[7:7 + 3 * n]]).reshape(n, 3)
        return cls(int(w[0]), int(w[1]), int(w[2]), float(w[3]), w[4] == "1", int(w[5]), counts,
                   [float(q) for q in w[7 + 3 * n:]] or None)

    def line(self) -> str:
        words = [self.seq, self.t_us, self.code, repr(self.scale), int(self.start),
                 self.quat_kind, len(self.counts), *self.counts.ravel().tolist()]
        if self.quat_kind:
            words += [repr(q) for q in self.quat or []]
        return "frame " + " ".join(str(x) for x in words)

    def raw(self) -> np.ndarray:
        """The readings (µT) the frame stands for: counts × float32 scale, NaN = no reading."""
        return np.where(self.counts == p.NO_READING, np.nan, self.counts * f32(self.scale))


def check_decoded(packet: bytes, spec: FrameSpec) -> None:
    frame = p.FrameDecoder().feed(packet)
    assert frame is not None, f"the decoder dropped {packet.hex()}"
    assert frame.seq == spec.seq and frame.t == pytest.approx(spec.t_us * 1e-6)
    np.testing.assert_array_equal(frame.raw, spec.raw())
    if spec.quat_kind == 0:
        assert frame.quaternion is None
        return
    assert frame.quaternion is not None
    q = np.asarray(spec.quat, dtype=np.float64)
    tol = 0.5 / p.Q14 if spec.quat_kind == 1 else 1e-7
    np.testing.assert_allclose(frame.quaternion, q, atol=tol)


@pytest.mark.parametrize("vector", VECTORS["frames"], ids=lambda v: v["input"][:24])
def test_committed_frames_decode_and_match_the_python_packer(vector: dict[str, str]) -> None:
    spec = FrameSpec.parse(vector["input"])
    packet = bytes.fromhex(vector["hex"])
    check_decoded(packet, spec)
    python = p.encode_frame(spec.seq, spec.t_us, spec.raw(), spec.scale, spec.code, spec.quat,
                            spec.quat_kind == 2, spec.start)
    assert python == packet


def test_committed_sensor_info_decodes() -> None:
    info = p.decode_info(bytes.fromhex(VECTORS["info_hex"]))
    assert info.sensor_ids == ("m0", "m1", "m2", "m3")
    assert (info.range_code, info.rate_hz, info.has_imu) == (0, 100, False)
    assert [r.code for r in info.ranges] == [0, 1, 2, 3]
    assert [r.full_scale_ut for r in info.ranges] == [400, 800, 1200, 1600]
    for r, lsb in zip(info.ranges, LIS3MDL_LSB_PER_GAUSS, strict=True):
        assert r.scale_ut == pytest.approx(100 / lsb, rel=1e-6)


# what protocol.md says each committed command gets from a 4-sensor LIS3MDL bracket at 100 Hz
EXPECTED_REPLIES = {
    "01": (p.encode_command(p.Command.START), p.Status.OK, None),
    "02": (p.encode_command(p.Command.STOP), p.Status.OK, None),
    "0300": (None, p.Status.WRONG_LENGTH, None),
    "03f401": (p.encode_command(p.Command.SET_RATE, 500), p.Status.OK, 500),
    "03d007": (p.encode_command(p.Command.SET_RATE, 2000), p.Status.NOT_SUPPORTED, None),
    "0402": (p.encode_command(p.Command.SET_RANGE, 2), p.Status.OK, 2),
    "0409": (p.encode_command(p.Command.SET_RANGE, 9), p.Status.NOT_SUPPORTED, None),
    "0100": (None, p.Status.WRONG_LENGTH, None),
}


@pytest.mark.parametrize("vector", VECTORS["commands"], ids=lambda v: v["command_hex"])
def test_committed_commands_and_replies(vector: dict[str, str]) -> None:
    reply_bytes = bytes.fromhex(vector["reply_hex"])
    if vector["command_hex"] == "7f":  # not a command: status 1, which the client reports
        assert reply_bytes == bytes([0xFF, p.Status.UNKNOWN_COMMAND])
        with pytest.raises(p.ProtocolError):
            p.decode_reply(reply_bytes)
        return
    encoded, status, value = EXPECTED_REPLIES[vector["command_hex"]]
    if encoded is not None:
        assert encoded.hex() == vector["command_hex"]
    reply = p.decode_reply(reply_bytes)
    assert reply.command == bytes.fromhex(vector["command_hex"])[0] and reply.status is status
    assert reply.value == value
    if reply.command is p.Command.SET_RANGE and status is p.Status.OK:
        assert reply.scale == pytest.approx(100 / LIS3MDL_LSB_PER_GAUSS[2], rel=1e-6)


frames = st.builds(
    FrameSpec,
    seq=st.integers(0, 2**32 - 1), t_us=st.integers(0, 2**32 - 1), code=st.integers(0, 255),
    scale=st.floats(1e-4, 10.0).map(f32), start=st.booleans(), quat_kind=st.integers(0, 2),
    counts=st.integers(1, 32).flatmap(lambda n: st.lists(
        st.lists(st.integers(-32768, 32767), min_size=3, max_size=3), min_size=n, max_size=n)
    ).map(np.array),
    quat=st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
)


@settings(max_examples=examples(300), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(spec=frames)
def test_any_frame_the_firmware_packs_decodes(firmware: VectorTool, spec: FrameSpec) -> None:
    packet = bytes.fromhex(firmware.ask(spec.line()))
    flags = (p.FLAG_QUATERNION if spec.quat_kind else 0) | (
        p.FLAG_QUATERNION_F32 if spec.quat_kind == 2 else 0)
    assert len(packet) == p.frame_size(len(spec.counts), flags)
    check_decoded(packet, spec)


commands = st.one_of(
    st.tuples(st.just(p.Command.SET_RATE), st.integers(1, 0xFFFF)),
    st.tuples(st.just(p.Command.SET_RANGE), st.integers(0, 0xFF)),
    st.tuples(st.sampled_from([p.Command.START, p.Command.STOP]), st.none()),
)


@settings(max_examples=examples(200), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(sequence=st.lists(commands, min_size=1, max_size=8))
def test_commands_from_python_get_the_protocols_replies(firmware: VectorTool,
                                                        sequence: list[tuple[p.Command, int | None]]) -> None:
    assert firmware.ask("bracket lis3mdl 4 100 0") == "4"
    rate, code = 100, 0
    for command, value in sequence:
        reply = p.decode_reply(bytes.fromhex(firmware.ask(
            "command " + p.encode_command(command, value).hex())))
        assert reply.command is command
        if command is p.Command.SET_RATE:
            assert value is not None
            if value < 25 or value > 1000:
                assert reply.status is p.Status.NOT_SUPPORTED
            elif value <= 900:  # four sensors read in well under a period at 400 kHz
                assert reply.status is p.Status.OK
            if reply.status is p.Status.OK:
                assert reply.value == value
                rate = value
        elif command is p.Command.SET_RANGE:
            assert value is not None
            if value <= 3:
                assert reply.status is p.Status.OK and reply.value == value
                assert reply.scale == pytest.approx(100 / LIS3MDL_LSB_PER_GAUSS[value], rel=1e-6)
                code = value
            else:
                assert reply.status is p.Status.NOT_SUPPORTED
        else:
            assert reply.status is p.Status.OK
    info = p.decode_info(bytes.fromhex(firmware.ask("info")))
    assert (info.rate_hz, info.range_code) == (rate, code)  # a failed command changed nothing


def test_a_streaming_bracket_decodes_to_its_fields(firmware: VectorTool) -> None:
    """Simulated parts → C drivers and packer → Python decoder: every frame in order, each
    reading within half a count of the part's field, a part that stops answering as NaN."""
    assert firmware.ask("bracket lis3mdl 8 200 1") == "8"
    info = p.decode_info(bytes.fromhex(firmware.ask("info")))
    scale = 100 / LIS3MDL_LSB_PER_GAUSS[1]
    decoder = p.FrameDecoder(expected_sensors=len(info.sensor_ids))
    assert firmware.ask("sample 1 2 3") == ""  # sampled, not sent before START
    assert p.decode_reply(bytes.fromhex(firmware.ask("command 01"))).status is p.Status.OK
    got = []
    for k in range(40):
        if k == 20:
            firmware.ask("kill 5")
        field = (30.0 + k, -150.0 + 2 * k, 700.0 - k)
        frame = decoder.feed(bytes.fromhex(firmware.ask(f"sample {field[0]} {field[1]} {field[2]}")))
        assert frame is not None
        got.append(frame.seq)
        want = np.array([[field[0] + i, field[1] - i, field[2]] for i in range(8)])
        if k >= 20:
            assert np.all(np.isnan(frame.raw[5]))
            want[5] = np.nan
        np.testing.assert_allclose(frame.raw, want, atol=scale / 2 + 1e-6)
    assert got == list(range(got[0], got[0] + 40)) and got[0] == 2  # 0 warm-up, 1 unsent
    assert decoder.stats.lost == 0 and decoder.stats.frames == 40
    assert math.isclose(decoder.stats.received, 40)
