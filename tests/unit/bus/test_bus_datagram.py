"""``LoopbackBus.datagram``: a step's frames laid out once and sent with one call put the same
bytes on the wire as ``hold`` / ``send`` / ``release`` of the same frames, so every receiver —
python-can's ``recv`` included — sees the same frames; a ``FrameSet`` bound to one sends what
its Message path sends. (A full receiver loses a datagram as a held message: test_bus_loopback.)"""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
import pytest

from hil.bus.e2e import E2EProfile
from hil.bus.frameset import role_frames
from hil.bus.loopback import LoopbackError
from hil.config.load import load_rig

RIG = Path(__file__).resolve().parents[3] / "rig_config" / "s001_pid.toml"


def open_bus(channel: str = "rig1", **kwargs: object) -> can.BusABC:
    return can.Bus(interface="hil_loopback", channel=channel, **kwargs)


FRAMES = [
    can.Message(arbitration_id=0x100, data=bytes(range(16)), is_fd=True, bitrate_switch=True, is_extended_id=False),
    can.Message(arbitration_id=0x1ABCDEF0, data=b"\x07" * 64, is_fd=True, is_extended_id=True),
    can.Message(arbitration_id=0x7FF, data=b"\x01\x02\x03", is_extended_id=False),
]


def _raw_message(receiver: can.BusABC) -> bytes:
    """The next message on the wire to ``receiver`` as bytes (before it is parsed into frames)."""
    for _ in range(100):
        n = receiver._read_frame()  # noqa: SLF001 - the wire itself is what is checked
        if n:
            receiver._rx_next = 0  # noqa: SLF001 - the message is taken whole
            return bytes(receiver._rx_buf[:n])  # noqa: SLF001
        receiver.recv(0.01)  # wait; nothing is there yet, so nothing is consumed
    raise AssertionError("no message arrived")


def test_a_datagram_puts_the_bytes_of_hold_and_release_on_the_wire(can_runtime_dir: Path) -> None:
    with open_bus() as a, open_bus() as b:
        a.hold()
        for m in FRAMES:
            a.send(m, 0.0)
        a.release(0.0)
        held = _raw_message(b)
        datagram = a.datagram(FRAMES)
        for view, m in zip(datagram.data, FRAMES, strict=True):
            view[:] = m.data
        datagram.send(0.0)
        assert _raw_message(b) == held
        datagram.send(0.0)
        got = [b.recv(1.0) for _ in FRAMES]
        for sent, g in zip(FRAMES, got, strict=True):
            assert sent.equals(g, timestamp_delta=None, check_channel=False, check_direction=False), (sent, g)


def test_a_datagram_is_refused_where_it_would_change_frames(can_runtime_dir: Path) -> None:
    with open_bus() as a:
        with pytest.raises(LoopbackError, match="0x5: 9 data bytes is not a CAN FD length"):
            a.datagram([can.Message(arbitration_id=5, data=bytes(9), is_fd=True)])
        assert a.datagram([]) is None
        assert a.datagram([can.Message(arbitration_id=i, data=b"x") for i in range(17)]) is None
    with open_bus(receive_own_messages=True) as own:
        assert own.datagram(FRAMES) is None  # the own echo is per frame: frames go one by one
    with open_bus(fd=False) as classic, pytest.raises(LoopbackError, match="fd=False"):
        classic.datagram(FRAMES[:1])


def _rig_frames(rig):
    """A fresh copy of the rig's sensor and setpoint frame sets (the run's session)."""
    frames = role_frames(rig.database(), rig.config, E2EProfile(session=0x1234ABCD), source=rig.dbc_source)
    return [frames.sensors, frames.setpoints]


def test_a_frame_set_bound_to_a_datagram_sends_what_it_sends_frame_by_frame(can_runtime_dir: Path) -> None:
    rig = load_rig(RIG, build_fmu=False)
    y = np.array([0.25, -1.5, 3.0, 1e-3])
    sp = np.array([0.5, -0.75, 0.0, 1.25, 2.0, -3.0])
    with open_bus() as a, open_bus() as b:
        by_frame = _rig_frames(rig)
        assert [len(fs.names) for fs in by_frame] == [4, 6]
        a.hold()
        by_frame[0].send(a, 7, y, 0.0)
        by_frame[1].send(a, 7, sp, 0.0)
        a.release(0.0)
        expected = _raw_message(b)

        bound = _rig_frames(rig)
        datagram = a.datagram([*bound[0].messages(), *bound[1].messages()])
        bound[0].bind(datagram, 0)
        bound[1].bind(datagram, len(bound[0].ids))
        bound[0].encode(7, y)
        bound[1].encode(7, sp)
        datagram.send(0.0)
        assert _raw_message(b) == expected

        alone = _rig_frames(rig)[0]  # a set with a datagram of its own sends through it
        own = a.datagram(alone.messages())
        alone.bind(own)
        sent_with = []
        deliver = own.send
        own.send = lambda timeout=None: (sent_with.append(timeout), deliver(timeout))  # a spy, still sending
        alone.send(a, 7, y, 0.0)
        assert sent_with == [0.0]  # one call of the datagram, not frame by frame
        got = b.recv(1.0)
        ref = by_frame[0].messages()[0]
        assert got is not None and bytes(got.data) == bytes(ref.data)
        assert (got.arbitration_id, got.is_fd, got.bitrate_switch) == (ref.arbitration_id, True, True)
