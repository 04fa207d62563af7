"""The hil_loopback python-can interface inside one process: flags carried, no own echo,
late joiners, send blocks (or times out) as python-can's BusABC.send says, a receiver learns
of lost frames from an overflow error frame, stale endpoints cleaned, fileno works, the
runtime directories are private."""

from __future__ import annotations

import os
import select
import socket
import stat
import threading
import time
from pathlib import Path

import can
import pytest

from hil.bus.loopback import LoopbackBus, LoopbackError, sweep_stale_channels
from hil.errors import BusError


def open_bus(channel: str = "rig1", **kwargs: object) -> can.BusABC:
    return can.Bus(interface="hil_loopback", channel=channel, **kwargs)


def test_frames_keep_every_flag_and_no_own_echo(can_runtime_dir: Path) -> None:
    with open_bus() as a, open_bus() as b:
        sent = [
            can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False),
            can.Message(arbitration_id=0x1ABCDEF0, data=bytes(range(64)), is_fd=True, bitrate_switch=True),
            can.Message(arbitration_id=0x7FF, is_remote_frame=True, dlc=4, is_extended_id=False),
            can.Message(arbitration_id=0x20000080, is_error_frame=True, data=bytes(8)),
            can.Message(
                arbitration_id=0x10,
                data=b"\xaa" * 8,
                is_fd=True,
                error_state_indicator=True,
                is_extended_id=False,
            ),
        ]
        before = time.time()
        for m in sent:
            a.send(m)
        got = [b.recv(1.0) for _ in sent]
        assert a.recv(0.05) is None  # no own echo
        for s, g in zip(sent, got, strict=True):
            assert g is not None
            assert s.equals(g, timestamp_delta=None, check_channel=False, check_direction=False), (s, g)
            assert g.is_rx and g.channel == "rig1" and g.timestamp >= before


def test_fd_payload_is_padded_to_the_next_fd_length(can_runtime_dir: Path) -> None:
    with open_bus() as a, open_bus() as b:
        a.send(can.Message(arbitration_id=1, data=b"\x11" * 9, is_fd=True))
        got = b.recv(1.0)
        assert got is not None and got.dlc == 12 and bytes(got.data) == b"\x11" * 9 + bytes(3)


def test_receive_own_messages_echoes_as_tx(can_runtime_dir: Path) -> None:
    with open_bus(receive_own_messages=True) as a, open_bus() as b:
        a.send(can.Message(arbitration_id=5, data=b"x"))
        own = a.recv(1.0)
        assert own is not None and not own.is_rx and bytes(own.data) == b"x"
        other = b.recv(1.0)
        assert other is not None and other.is_rx


def test_late_joiner_receives_from_then_on(can_runtime_dir: Path) -> None:
    with open_bus() as a:
        a.send(can.Message(arbitration_id=1, data=b"early"))
        with open_bus() as late:
            a.send(can.Message(arbitration_id=2, data=b"late"))
            got = late.recv(1.0)
            assert got is not None and got.arbitration_id == 2
            assert late.recv(0.02) is None


def test_send_without_timeout_blocks_until_a_full_receiver_reads(can_runtime_dir: Path) -> None:
    n = 5000  # far more than one sender->receiver connection buffers (a few hundred frames)
    with open_bus() as a, open_bus() as slow:
        done = threading.Event()

        def send_all() -> None:
            for i in range(n):
                a.send(can.Message(arbitration_id=0x100, data=i.to_bytes(2, "little")))  # timeout=None
            done.set()

        sender = threading.Thread(target=send_all)
        sender.start()
        time.sleep(0.3)  # slow reads nothing yet: the sender must be waiting, not dropping
        assert not done.is_set()
        got = [slow.recv(5.0) for _ in range(n)]
        sender.join(10)
        assert done.is_set() and a.tx_drops == {}
        assert [int.from_bytes(m.data, "little") for m in got] == list(range(n))
        assert slow.recv(0.05) is None


def test_send_with_a_timeout_drops_for_the_full_receiver_only_and_raises(can_runtime_dir: Path) -> None:
    with open_bus() as a, open_bus() as slow, open_bus() as fast:
        slow_name = slow.endpoint.name
        received_fast = 0
        for i in range(2000):
            try:
                a.send(can.Message(arbitration_id=i % 0x7FF, data=b"z"), timeout=0)  # never waits
            except LoopbackError as exc:
                assert "rig1" in str(exc) and slow_name in str(exc)
                assert isinstance(exc, can.CanOperationError) and isinstance(exc, BusError)
            while fast.recv(0) is not None:
                received_fast += 1
        while fast.recv(0) is not None:
            received_fast += 1
        assert received_fast == 2000 and fast.endpoint.name not in a.tx_drops
        dropped = a.tx_drops[slow_name]
        queued = 0
        while (m := slow.recv(0)) is not None and not m.is_error_frame:
            queued += 1
        assert dropped > 0 and queued + dropped == 2000
        t0 = time.monotonic()
        for _ in range(1000):  # a bounded wait for a receiver that never reads
            try:
                a.send(can.Message(arbitration_id=1, data=b"z"), timeout=0.05)
            except LoopbackError:
                break
        else:
            pytest.fail("a receiver that never reads must eventually refuse with timeout")
        assert time.monotonic() - t0 >= 0.05


def test_a_receiver_that_lost_frames_gets_an_overflow_error_frame_before_the_next_one(
        can_runtime_dir: Path) -> None:
    with open_bus() as a, open_bus() as slow, open_bus(ignore_rx_error_frames=True) as quiet:
        lost = 0
        for i in range(1000):
            try:
                a.send(can.Message(arbitration_id=0x123, data=i.to_bytes(2, "little")), timeout=0)
            except LoopbackError:
                lost += 1
        assert lost == a.tx_drops[slow.endpoint.name] == a.tx_drops[quiet.endpoint.name]
        queued = [slow.recv(0) for _ in range(1000 - lost)]
        assert all(m is not None and not m.is_error_frame for m in queued)
        while quiet.recv(0) is not None:
            pass
        a.send(can.Message(arbitration_id=0x123, data=b"\xff\xff"))  # room again
        notice, after = slow.recv(1.0), slow.recv(1.0)
        assert notice is not None and notice.is_error_frame  # as SocketCAN reports an overflow
        assert notice.arbitration_id == 0x004 and notice.data[1] == 0x01  # CAN_ERR_CRTL, RX_OVERFLOW
        assert int.from_bytes(notice.data[4:8], "little") == lost
        assert after is not None and bytes(after.data) == b"\xff\xff"
        assert slow.rx_overflows == 1 and slow.rx_frames_lost == lost
        got = quiet.recv(1.0)  # ignore_rx_error_frames: the notice is filtered out
        assert got is not None and not got.is_error_frame and quiet.rx_frames_lost == lost


def test_the_overflow_notice_still_comes_first_when_the_receiver_is_full_at_the_next_frame(
        can_runtime_dir: Path) -> None:
    with open_bus() as a, open_bus() as slow:
        lost = 0
        for i in range(1000):
            try:
                a.send(can.Message(arbitration_id=0x123, data=i.to_bytes(2, "little")), timeout=0)
            except LoopbackError:
                lost += 1
        assert lost > 0
        # the queue is still full when the next frame comes: the sender waits, and the notice
        # goes out ahead of that frame once there is room
        sender = threading.Thread(target=a.send, args=(can.Message(arbitration_id=0x124, data=b"next"),),
                                  kwargs={"timeout": 5.0})
        sender.start()
        time.sleep(0.1)
        got = []
        while (m := slow.recv(1.0)) is not None:
            got.append(m)
            if m.arbitration_id == 0x124:
                break
        sender.join(5)
        assert [m.is_error_frame for m in got[-2:]] == [True, False] and got[-1].arbitration_id == 0x124
        assert int.from_bytes(got[-2].data[4:8], "little") == lost and len(got) == 1000 - lost + 2


def test_retry_to_a_full_peer_is_not_marked_as_own_echo(can_runtime_dir: Path) -> None:
    """With receive_own_messages, the own copy is flagged TX; a frame that first met a full
    peer and was delivered by the send(timeout) retry must still arrive there as RX."""
    with open_bus(receive_own_messages=True) as a, open_bus() as slow:
        while not a.tx_drops.get(slow.endpoint.name):  # fill slow's queue
            try:
                a.send(can.Message(arbitration_id=1, data=b"z"), timeout=0)
            except LoopbackError:
                pass
        while a.recv(0) is not None:
            pass
        got: list[can.Message] = []

        def drain() -> None:
            while (m := slow.recv(1.0)) is not None:
                got.append(m)
                if m.arbitration_id == 0x7FF:
                    return

        reader = threading.Timer(0.05, drain)  # frees room while send() waits
        reader.start()
        a.send(can.Message(arbitration_id=0x7FF, data=b"late"), timeout=2.0)
        reader.join()
        assert got and got[-1].arbitration_id == 0x7FF and got[-1].is_rx
        own = a.recv(1.0)
        assert own is not None and own.arbitration_id == 0x7FF and not own.is_rx


def test_recv_timeout_returns_none_and_fileno_selects(can_runtime_dir: Path) -> None:
    with open_bus() as a, open_bus() as b:
        assert b.recv(0) is None
        assert b.recv(0.01) is None
        assert select.select([b.fileno()], [], [], 0)[0] == []
        a.send(can.Message(arbitration_id=9, data=b"1"))
        assert select.select([b.fileno()], [], [], 1.0)[0] == [b.fileno()]
        assert b.recv(0) is not None


def test_a_bus_with_fds_beyond_select_waits_on_its_epoll_fd(can_runtime_dir: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """recv waits with select on the connections themselves; an fd above FD_SETSIZE (here: every
    fd) makes it wait on the epoll fd instead, and frames of a late joiner still arrive."""
    monkeypatch.setattr("hil.bus.loopback._FD_SETSIZE", 0)
    with open_bus() as a, open_bus() as b:
        threading.Timer(0.05, a.send, (can.Message(arbitration_id=9, data=b"1"),)).start()
        got = b.recv(2.0)
        assert got is not None and got.arbitration_id == 9
        with open_bus() as c:
            threading.Timer(0.05, c.send, (can.Message(arbitration_id=10, data=b"2"),)).start()
            got = b.recv(2.0)
            assert got is not None and got.arbitration_id == 10


def test_notifier_with_buffered_reader(can_runtime_dir: Path) -> None:
    with open_bus() as a, open_bus() as b:
        reader = can.BufferedReader()
        notifier = can.Notifier(b, [reader], timeout=0.05)
        try:
            for i in range(5):
                a.send(can.Message(arbitration_id=i, data=bytes([i])))
            got = [reader.get_message(1.0) for _ in range(5)]
        finally:
            notifier.stop()
        assert [m.arbitration_id for m in got if m is not None] == list(range(5))


def test_stale_endpoint_of_a_dead_process_is_cleaned(can_runtime_dir: Path) -> None:
    with open_bus() as a:
        stale = a.endpoint.parent / "99999999-deadbeef.sock"
        s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        s.bind(str(stale))
        s.close()  # the file stays, nobody is bound: what a killed process leaves
        with open_bus() as b:
            assert not stale.exists()
            a.send(can.Message(arbitration_id=3, data=b"ok"))
            assert b.recv(1.0) is not None


def test_peer_that_vanishes_without_shutdown_is_dropped_on_send(can_runtime_dir: Path) -> None:
    with open_bus() as a:
        b = open_bus()
        a.send(can.Message(arbitration_id=1, data=b"1"))  # a now knows b
        # simulate a crash: every socket gone, the endpoint file left behind
        b._listener.close()  # noqa: SLF001
        for conn in list(b._conns.values()):  # noqa: SLF001
            conn.close()
        path = b.endpoint
        a.send(can.Message(arbitration_id=2, data=b"2"))
        a.send(can.Message(arbitration_id=3, data=b"3"))
        assert not path.exists()
        b._is_shutdown = True  # noqa: SLF001 - nothing left to clean


def test_shutdown_removes_endpoint_and_empty_channel_dir(can_runtime_dir: Path) -> None:
    bus = open_bus("solo")
    assert bus.endpoint.exists()
    bus.shutdown()
    bus.shutdown()  # idempotent
    assert not bus.endpoint.exists() and not (can_runtime_dir / "solo").exists()
    with pytest.raises(LoopbackError, match="solo"):
        bus.send(can.Message(arbitration_id=1))


def test_bad_channel_name_and_fd_on_classical_bus_are_bus_errors(can_runtime_dir: Path) -> None:
    with pytest.raises(BusError, match="'../x'"):
        LoopbackBus(channel="../x")
    with open_bus(fd=False) as classical:
        with pytest.raises(LoopbackError, match="fd=False"):
            classical.send(can.Message(arbitration_id=1, data=b"1", is_fd=True))
        with pytest.raises(LoopbackError, match="at most 8"):
            classical.send(can.Message(arbitration_id=1, data=bytes(9)))


def test_runtime_dir_and_channel_dirs_are_private(can_runtime_dir: Path) -> None:
    with open_bus() as a:
        assert stat.S_IMODE(os.stat(a.endpoint.parent).st_mode) == 0o700
        assert {"interface": "hil_loopback", "channel": "rig1"} in can.detect_available_configs("hil_loopback")
    root = can_runtime_dir / "fresh-root"
    with open_bus(runtime_dir=root):
        assert stat.S_IMODE(os.stat(root).st_mode) == 0o700


def test_a_channel_dir_that_is_not_private_or_not_a_dir_is_refused(can_runtime_dir: Path, tmp_path: Path) -> None:
    (can_runtime_dir / "open").mkdir(mode=0o755)
    os.chmod(can_runtime_dir / "open", 0o755)
    (can_runtime_dir / "open" / "something").touch()  # not empty: the stale-channel sweep keeps it
    with pytest.raises(BusError, match=r"channel directory .*open has mode 0755, expected 0700"):
        open_bus("open")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir(mode=0o700)
    (can_runtime_dir / "link").symlink_to(elsewhere)
    with pytest.raises(BusError, match="not a directory"):
        open_bus("link")
    assert not list(elsewhere.iterdir())  # nothing was created through the link


@pytest.mark.skipif(os.getuid() != 0, reason="needs root to create a directory owned by another user")
def test_a_channel_dir_of_another_user_is_refused(can_runtime_dir: Path) -> None:
    other = can_runtime_dir / "theirs"
    other.mkdir(mode=0o700)
    (other / "something").touch()  # not empty: the stale-channel sweep keeps it
    os.chown(other, 65534, 65534)  # nobody
    with pytest.raises(BusError, match=r"theirs belongs to uid 65534, not to this user"):
        open_bus("theirs")
    assert [p.name for p in other.iterdir()] == ["something"]  # nothing was added


def test_a_runtime_root_others_can_write_is_refused_and_a_readable_one_of_ours_tightened(tmp_path: Path) -> None:
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)
    with pytest.raises(BusError, match=r"runtime directory .*shared has mode 0777"):
        open_bus(runtime_dir=shared)
    legacy = tmp_path / "legacy"  # what older versions left: ours, 0755
    legacy.mkdir()
    os.chmod(legacy, 0o755)
    with open_bus(runtime_dir=legacy):
        assert stat.S_IMODE(os.stat(legacy).st_mode) == 0o700


def test_opening_a_bus_sweeps_channels_left_by_killed_processes(can_runtime_dir: Path) -> None:
    dead_pid = 2**22 + 12345  # above pid_max: no such process
    dead_dir = can_runtime_dir / "abandoned"
    dead_dir.mkdir()
    s = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    s.bind(str(dead_dir / f"{dead_pid}-0badc0de.sock"))
    s.close()
    (dead_dir / "generation").write_bytes(bytes(8))
    (dead_dir / f".{dead_pid}-0badc0df.sock.tmp").touch()
    with open_bus("alive") as keep:
        with open_bus("rig1"):
            assert not dead_dir.exists()
            assert keep.endpoint.exists()  # live endpoints are left alone
        assert sweep_stale_channels(can_runtime_dir) == []


def test_held_frames_travel_as_one_message_and_arrive_one_by_one_in_order(can_runtime_dir: Path) -> None:
    with open_bus() as a, open_bus() as b:
        sent = [can.Message(arbitration_id=0x100 + i, data=bytes([i]) * (9 + i), is_fd=True, bitrate_switch=True)
                for i in range(3)]
        assert a.hold()
        for m in sent:
            a.send(m, 0.0)
        assert select.select([b.fileno()], [], [], 0)[0] == []  # held: nothing on the way yet
        assert a.release(0.0) == 3
        got = [b.recv(1.0)]
        conn = next(iter(b._conns.values()))  # one message on the connection carried all three
        assert select.select([b.fileno()], [], [], 0)[0] == [b.fileno()]  # the rest still waits
        got += [b.recv(0), b.recv(0)]
        assert b.recv(0) is None and select.select([b.fileno()], [], [], 0)[0] == []
        with pytest.raises(BlockingIOError):
            conn.recv(100)
        for s, g in zip(sent, got, strict=True):
            assert g is not None and g.arbitration_id == s.arbitration_id and g.is_fd and g.bitrate_switch
            assert bytes(g.data[:len(s.data)]) == bytes(s.data) and g.dlc == len(g.data)  # padded as FD


def test_held_frames_reach_an_asyncio_notifier_that_reads_one_frame_per_readiness(can_runtime_dir: Path) -> None:
    import asyncio

    async def listen(bus: can.BusABC, sender: can.BusABC) -> list[int]:
        reader = can.AsyncBufferedReader()
        notifier = can.Notifier(bus, [reader], loop=asyncio.get_running_loop())
        try:
            sender.hold()
            for i in range(4):
                sender.send(can.Message(arbitration_id=i, data=bytes([i])), 0.0)
            sender.release(0.0)
            return [(await asyncio.wait_for(reader.get_message(), 2.0)).arbitration_id for _ in range(4)]
        finally:
            notifier.stop()

    with open_bus() as a, open_bus() as b:
        assert asyncio.run(listen(b, a)) == [0, 1, 2, 3]


@pytest.mark.parametrize("how", ["hold", "datagram"])
def test_a_full_receiver_loses_every_frame_of_a_held_message_counted_per_frame(can_runtime_dir: Path,
                                                                               how: str) -> None:
    with open_bus() as a, open_bus() as slow:
        name = slow.endpoint.name
        while not a.tx_drops.get(name):  # fill slow's queue
            try:
                a.send(can.Message(arbitration_id=1, data=b"z"), timeout=0)
            except LoopbackError:
                pass
        before = a.tx_drops[name]
        frames = [can.Message(arbitration_id=2, data=b"a"), can.Message(arbitration_id=3, data=b"b")]
        with pytest.raises(LoopbackError):
            if how == "hold":  # frame by frame, delivered as one message
                a.hold()
                for m in frames:
                    a.send(m, 0.0)
                a.release(0.0)
            else:  # laid out once (LoopbackBus.datagram)
                a.datagram(frames).send(0.0)
        assert a.tx_drops[name] == before + 2


def test_hold_is_refused_with_receive_own_messages(can_runtime_dir: Path) -> None:
    with open_bus(receive_own_messages=True) as a, open_bus() as b:
        assert not a.hold()
        a.send(can.Message(arbitration_id=5, data=b"x"))
        assert a.release() == 0
        assert b.recv(1.0).arbitration_id == 5 and a.recv(1.0).arbitration_id == 5
