"""``hil_loopback``: a python-can interface that carries CAN frames between processes of one
machine over Unix sockets.

Design
------
*Brokerless.* Every bus instance listens on one ``SOCK_SEQPACKET`` Unix socket in the
channel's directory, ``<runtime>/<channel>/<pid>-<token>.sock``; the directory listing *is*
the bus membership. ``send`` writes the frame once to each other endpoint over a connection
it keeps per peer. There is no broker process to start, supervise or lose: a rig, a
controller process and ``python -m can.logger`` just meet in the directory. A broker would
add one more hop (two more context switches) to every command round trip and a single point
of failure; the price of going without is O(peers) sends per frame, which for a rig (3–5
nodes) is cheaper than the extra hop.

*Why connected SEQPACKET and not datagrams.* Both keep message boundaries and order, but an
unconnected Unix datagram receiver holds at most ``net.unix.max_dgram_qlen`` frames (often
10) from *all* senders together: a receiver descheduled for a couple of milliseconds loses
frames. A connected pair is bounded by the sender's socket buffer instead (hundreds of
frames per sender→receiver pair).

*Properties.*

- No packet leaves the machine: ``AF_UNIX`` only.
- Private: the runtime root is per user; the root and every channel directory are created
  with mode 0700, and one that exists is joined only if it is a directory (not a symlink)
  of the current user with mode 0700 — otherwise ``BusError`` says whose it is.
- Ordered per sender: one connection per sender→receiver pair, which never reorders.
- No own echo unless ``receive_own_messages=True`` (python-can's keyword); an echoed frame
  has ``is_rx = False``.
- A late joiner gets every frame sent after its constructor returned (that is the moment
  it joins; its socket file may show up a little earlier): every join and leave bumps a
  membership counter
  in ``<channel>/generation`` (8 bytes, memory-mapped by every peer, written under
  ``flock``); a sender re-lists the directory only when the counter moved, so the common
  send costs one memory read instead of a ``stat`` system call.
- ``send`` as python-can's ``BusABC.send`` documents: ``timeout=None`` blocks until every
  receiver has taken the frame; with a ``timeout`` (0 included: do not wait) a receiver
  still full after it loses the frame, counted in ``tx_drops``, and ``LoopbackError`` (a
  ``can.CanOperationError``) is raised once the others have it. The rig sends with
  ``timeout=0`` and counts.
- A receiver that lost frames learns it as from a SocketCAN controller: before the next
  frame it receives an error frame (``is_error_frame``, ``arbitration_id`` 0x004
  CAN_ERR_CRTL, ``data[1]`` 0x01 CAN_ERR_CRTL_RX_OVERFLOW, ``data[4:8]`` the number of
  frames lost, uint32 LE). ``ignore_rx_error_frames=True`` (python-can's socketcan keyword)
  filters error frames out.
- Stale endpoints (a process that died without ``shutdown``) refuse connections or break
  theirs; the first peer that meets one unlinks it.
- ``recv(timeout)`` reads into a preallocated buffer; it waits with ``select`` and the exact
  float timeout on an ``epoll`` set of the connections. ``fileno()`` is that epoll fd
  (readable when a frame waits), so python-can's ``Notifier`` and asyncio readers work.
- Classical and CAN FD frames (FD payloads padded to the next valid FD length, as a
  controller does); ``is_extended_id``, ``is_remote_frame``, ``is_error_frame``, ``is_fd``,
  ``bitrate_switch``, ``error_state_indicator`` and ``dlc`` are carried; the timestamp is set
  on receive (``time.time()``, as python-can's interfaces do).

A bus instance belongs to the process that opened it; a forked child must open its own.
More than ~128 peers that connect before a receiver first reads would overflow its accept
backlog; a rig has a handful.

Runtime directory: ``runtime_dir=`` keyword, else ``$HIL_CAN_RUNTIME_DIR``, else
``$XDG_RUNTIME_DIR/hil-can``, else ``/tmp/hil-can-<uid>``. All peers of a channel must agree;
channel names are per user (another user's ``rig1`` is another channel).

Wire format of one message: ``<IBBBx`` header (arbitration id, flags, dlc, data length)
followed by the data bytes; one message may carry several such frames back to back (see
:meth:`LoopbackBus.hold`, and :meth:`LoopbackBus.datagram`, the same message laid out once and
filled in place by a sender that sends the same frames every step): a receiver returns them one
by one, in order, each as its own ``can.Message``, so what python-can tools see does not change.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import logging
import mmap
import os
import re
import secrets
import select
import socket
import stat
import struct
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import can
from can.bus import BusABC, CanProtocol

from hil.bus.load import FD_LENGTHS
from hil.errors import BusError

__all__ = ["Datagram", "LoopbackBus", "LoopbackError", "default_runtime_dir", "sweep_stale_channels"]

_HEADER = struct.Struct("<IBBBx")
_HEADER_SIZE = _HEADER.size
_MAX_DATA = 64
_DATAGRAM_MAX = _HEADER_SIZE + _MAX_DATA

_F_EXTENDED = 0x01
_F_REMOTE = 0x02
_F_ERROR = 0x04
_F_FD = 0x08
_F_BRS = 0x10
_F_ESI = 0x20
_F_OWN = 0x40  # set only on the copy a bus sends to itself (receive_own_messages)
# per flags byte, the Message fields it sets (is_extended_id, is_remote_frame, is_error_frame,
# is_fd, is_rx, bitrate_switch, error_state_indicator): one lookup instead of seven tests a frame
_FLAG_FIELDS = tuple(
    (bool(f & _F_EXTENDED), bool(f & _F_REMOTE), bool(f & _F_ERROR), bool(f & _F_FD), not f & _F_OWN,
     bool(f & _F_BRS), bool(f & _F_ESI))
    for f in range(256)
)

# CAN FD carries only the lengths in FD_LENGTHS; other lengths are padded up.
_FD_PADDED = tuple(next(n for n in FD_LENGTHS if n >= k) for k in range(_MAX_DATA + 1))

_CHANNEL_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_ENDPOINT_SUFFIX = ".sock"
_GENERATION_FILE = "generation"
_GENERATION = struct.Struct("<Q")
_STALE_ERRORS = (ConnectionRefusedError, FileNotFoundError, ConnectionResetError, BrokenPipeError)
_LISTEN_BACKLOG = 128
_SEND_FLAGS = socket.MSG_NOSIGNAL  # a vanished peer is an EPIPE error, never a SIGPIPE
_SUN_PATH_MAX = 107
# SocketCAN's error frame for a receive overflow (linux/can/error.h)
_CAN_ERR_CRTL = 0x004
_CAN_ERR_CRTL_RX_OVERFLOW = 0x01
_ERROR_DLC = 8
_Message = can.Message
_BUS_LOG = logging.getLogger("can.bus")  # where BusABC.recv logs each received frame
_new_message = can.Message.__new__
#: at most this many frames travel in one message (hold / release)
_BATCH_FRAMES = 16
_FD_SETSIZE = 1024  # select.select refuses higher fds
_MESSAGE_MAX = _BATCH_FRAMES * _DATAGRAM_MAX


class LoopbackError(BusError, can.CanOperationError):
    """A loopback bus operation failed; a ``BusError`` for hil and a ``CanOperationError``
    for python-can's tools. The message names the channel."""

    def __init__(self, message: str):
        BusError.__init__(self, message)
        self.error_code = None


def default_runtime_dir() -> Path:
    """The directory holding one sub-directory of endpoints per channel."""
    explicit = os.environ.get("HIL_CAN_RUNTIME_DIR")
    if explicit:
        return Path(explicit)
    xdg = os.environ.get("XDG_RUNTIME_DIR")
    if xdg:
        return Path(xdg) / "hil-can"
    return Path("/tmp") / f"hil-can-{os.getuid()}"


def _private_dir(path: Path, what: str, *, tighten: bool = False) -> None:
    """Create ``path`` with mode 0700 unless it exists; refuse it unless it is a directory
    (not a symlink) of this user with mode 0700. Another user's directory would hand them
    the traffic of whoever joins it. ``tighten``: a directory of ours that nobody else can
    write to (0755, as older versions left the root) is made 0700 instead of refused."""
    try:
        os.mkdir(path, 0o700)
        os.chmod(path, 0o700)  # a umask may have taken owner bits
    except FileExistsError:
        pass
    st = os.lstat(path)
    uid = os.getuid()
    if not stat.S_ISDIR(st.st_mode):
        raise BusError(f"{what} {path} is not a directory (a symlink or a file): refusing to use it")
    if st.st_uid != uid:
        raise BusError(f"{what} {path} belongs to uid {st.st_uid}, not to this user (uid {uid}): "
                       "refusing to join it (its owner could read the traffic)")
    mode = stat.S_IMODE(st.st_mode)
    if mode != 0o700:
        if tighten and not mode & 0o022:
            os.chmod(path, 0o700)
            return
        raise BusError(f"{what} {path} has mode {mode:04o}, expected 0700 (private): refusing to use it")


def _private_root(root: Path) -> None:
    """The runtime root: its parents may be shared (``/tmp``), the root itself is private."""
    if not root.parent.exists():
        root.parent.mkdir(parents=True, exist_ok=True)
    _private_dir(root, "hil_loopback runtime directory", tighten=True)


def _pid_of(name: str) -> int | None:
    """The pid in an endpoint name ``<pid>-<token>.sock`` (or its hidden ``.<…>.tmp``)."""
    head = name.lstrip(".").split("-", 1)[0]
    return int(head) if head.isdigit() else None


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's live process
    return True


def _remove_dead_locked(channel_dir: Path) -> list[Path]:
    """With the channel's membership lock held: unlink endpoints of dead processes; if no
    endpoint is left, remove the membership file and the directory. Returns what went."""
    removed: list[Path] = []
    try:
        names = os.listdir(channel_dir)
    except FileNotFoundError:
        return removed
    alive = 0
    for name in names:
        if not (name.endswith(_ENDPOINT_SUFFIX) or (name.startswith(".") and name.endswith(".tmp"))):
            continue
        pid = _pid_of(name)
        if pid is not None and not _pid_alive(pid):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(channel_dir / name)
                removed.append(channel_dir / name)
        elif name.endswith(_ENDPOINT_SUFFIX):
            alive += 1
    if not alive:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(channel_dir / _GENERATION_FILE)
        try:
            channel_dir.rmdir()
            removed.append(channel_dir)
        except OSError as exc:  # a joiner just arrived: the channel lives on
            if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOENT, errno.EBUSY):
                raise
    return removed


def sweep_stale_channels(runtime_dir: str | os.PathLike[str] | None = None) -> list[Path]:
    """Remove what killed processes left in the runtime dir: their endpoints, and channel
    directories with no live endpoint. Safe while other processes use the channels (each
    channel is swept under its membership lock). Every bus runs it when it opens."""
    root = Path(runtime_dir) if runtime_dir is not None else default_runtime_dir()
    removed: list[Path] = []
    try:
        channels = [p for p in root.iterdir() if p.is_dir()]
    except FileNotFoundError:
        return removed
    for channel_dir in channels:
        try:
            fd = os.open(channel_dir / _GENERATION_FILE, os.O_RDWR)
        except FileNotFoundError:
            # no membership file: empty (or being created right now; rmdir then fails or the
            # joiner's bind retries)
            with contextlib.suppress(OSError):
                channel_dir.rmdir()
                removed.append(channel_dir)
            continue
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                current = os.stat(channel_dir / _GENERATION_FILE).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                current = False
            if current:
                removed += _remove_dead_locked(channel_dir)
        finally:
            os.close(fd)
    return removed


class LoopbackBus(BusABC):
    """python-can bus over Unix sockets, interface name ``hil_loopback``.

    ``can.Bus(interface="hil_loopback", channel="rig1")`` in any process of this user on
    this machine joins channel ``rig1``. Keywords: ``receive_own_messages`` (default False),
    ``fd`` (default True: FD frames allowed; False rejects them on send as a classical
    controller would), ``ignore_rx_error_frames`` (default False), ``runtime_dir``. Other
    python-can keywords (``bitrate``, ``data_bitrate``, …) are accepted and ignored: the
    loopback has no wire timing.
    """

    #: a channel of this user's processes only: every frame on it is the rig's or its controller's
    #: (the rig names frames of unknown IDs as the controller's: hil.rig.boundary)
    private_channel = True

    def __init__(
        self,
        channel: Any = None,
        can_filters: can.typechecking.CanFilters | None = None,
        receive_own_messages: bool = False,
        fd: bool = True,
        runtime_dir: str | os.PathLike[str] | None = None,
        ignore_rx_error_frames: bool = False,
        **kwargs: object,
    ) -> None:
        name = "" if channel is None else str(channel)
        if not _CHANNEL_RE.match(name):
            raise BusError(
                f"hil_loopback channel {channel!r}: expected a name of letters, digits, "
                "'_', '.', '-' (at most 64 characters)"
            )
        self.channel_name = name
        self.channel_info = f"hil_loopback channel {name}"
        self.receive_own_messages = bool(receive_own_messages)
        self._ignore_error_frames = bool(ignore_rx_error_frames)
        self._fd = bool(fd)
        self._can_protocol = CanProtocol.CAN_FD if self._fd else CanProtocol.CAN_20
        root = Path(runtime_dir) if runtime_dir is not None else default_runtime_dir()
        self._dir = root / name
        self._endpoint_name = f"{os.getpid()}-{secrets.token_hex(4)}{_ENDPOINT_SUFFIX}"
        self._endpoint = self._dir / self._endpoint_name
        if len(os.fsencode(self._endpoint)) > _SUN_PATH_MAX:
            raise BusError(f"{self.channel_info}: socket path too long: {self._endpoint}")

        _private_root(root)
        sweep_stale_channels(root)  # what killed processes left behind, before we join
        self._listener = self._bind()
        try:
            self._gen_fd, self._gen_map = self._open_generation()
        except BaseException:
            self._listener.close()
            self._endpoint.unlink(missing_ok=True)
            raise
        self._listener_fd = self._listener.fileno()
        self._epoll = select.epoll()
        self._epoll.register(self._listener_fd, select.EPOLLIN)
        self._epoll_fd = self._epoll.fileno()
        self._conns: dict[int, socket.socket] = {}  # fd -> accepted connection (one per sender)
        self._wait_set()
        self._ready: deque[socket.socket] = deque()  # connections that may hold a frame
        self._rx_buf = bytearray(_MESSAGE_MAX + 1)  # +1 detects an oversize message
        # a message with several frames: where the next one starts and where the message ends
        self._rx_next = 0
        self._rx_end = 0
        # readable (in the epoll set) while frames of a message wait in _rx_buf, so fileno()
        # stays true to "a frame is waiting" for select / asyncio readers
        self._pending_fd = os.eventfd(0, os.EFD_NONBLOCK | os.EFD_CLOEXEC)
        self._epoll.register(self._pending_fd, select.EPOLLIN)
        self._pending_set = False
        # that eventfd costs a write and a read per message of several frames: kept only once
        # someone took fileno() to wait on (recv itself knows from _rx_next)
        self._fileno_taken = False

        self._tx_lock = threading.Lock()
        self._tx_buf = bytearray(_DATAGRAM_MAX)
        self._tx_views = [memoryview(self._tx_buf)[: _HEADER_SIZE + n] for n in range(_MAX_DATA + 1)]
        self._holding = False
        self._batch = bytearray(_MESSAGE_MAX)
        self._batch_view = memoryview(self._batch)
        self._batch_len = 0
        self._batch_frames = 0
        self._batch_first_id = 0
        self._peers: dict[str, socket.socket] = {}
        self._own_tx: socket.socket | None = None
        self._gen_seen = -1
        #: frames dropped per receiver endpoint because its queue was full
        self.tx_drops: dict[str, int] = {}
        # receivers that lost frames and have not been told yet: endpoint -> frames lost
        self._overflowed: dict[str, int] = {}
        self._err_buf = bytearray(_HEADER_SIZE + _ERROR_DLC)
        #: error frames received that reported frames lost on the way here, and how many
        self.rx_overflows = 0
        self.rx_frames_lost = 0
        #: messages received that were not loopback frames (wrong size), discarded
        self.rx_malformed = 0
        if self.receive_own_messages:
            self._own_tx, own_rx = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
            self._own_tx.setblocking(False)
            self._add_conn(own_rx)
        with self._tx_lock:
            self._refresh_peers()
        super().__init__(channel=name, can_filters=can_filters, **kwargs)

    # ------------------------------------------------------------------ membership

    def _bind(self) -> socket.socket:
        """Listen at the endpoint path. The socket is bound and listening under a hidden name
        first and then renamed into place: a peer that connected to a bound but not yet
        listening socket would get ECONNREFUSED and take it for a dead one."""
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        hidden = self._dir / f".{self._endpoint_name}.tmp"
        # A peer that shuts down last removes the channel directory; retry if it vanished
        # between our mkdir and bind.
        for _ in range(5):
            try:
                try:
                    _private_dir(self._dir, f"{self.channel_info}: channel directory")
                except BusError:
                    sock.close()
                    raise
                sock.bind(os.fspath(hidden))
                sock.listen(_LISTEN_BACKLOG)
                os.rename(hidden, self._endpoint)
                break
            except FileNotFoundError:
                continue
            except OSError as exc:
                sock.close()
                hidden.unlink(missing_ok=True)
                raise BusError(f"{self.channel_info}: cannot bind {self._endpoint}: {exc}") from exc
        else:
            sock.close()
            raise BusError(f"{self.channel_info}: channel directory {self._dir} keeps vanishing")
        sock.setblocking(False)
        return sock

    @staticmethod
    def _connect(path: Path) -> socket.socket:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            sock.connect(os.fspath(path))
        except BaseException:
            sock.close()
            raise
        sock.setblocking(False)
        return sock

    def _open_generation(self) -> tuple[int, mmap.mmap]:
        """Open, map and bump the channel's membership counter (we just joined)."""
        fd = self._lock_generation()
        try:
            mapped = mmap.mmap(fd, _GENERATION.size)
            _GENERATION.pack_into(mapped, 0, _GENERATION.unpack_from(mapped)[0] + 1)
        except BaseException:
            os.close(fd)
            raise
        finally:
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_UN)
        return fd, mapped

    def _lock_generation(self) -> int:
        """An fd of the counter file, locked, and still the file at its path (the last peer
        to leave unlinks it; lock-then-verify is the usual lock-file dance)."""
        path = self._dir / _GENERATION_FILE
        for _ in range(10):
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
            fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                same = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                if os.fstat(fd).st_size < _GENERATION.size:
                    os.ftruncate(fd, _GENERATION.size)
                return fd
            os.close(fd)  # closing drops the lock
        raise BusError(f"{self.channel_info}: membership file {path} keeps being replaced")

    def _refresh_peers(self) -> None:
        """Re-list the channel directory: connect new endpoints, drop gone ones, unlink dead."""
        # read the counter first: a change while we list triggers one more refresh later
        self._gen_seen = _GENERATION.unpack_from(self._gen_map)[0]
        try:
            names = {n for n in os.listdir(self._dir) if n.endswith(_ENDPOINT_SUFFIX)}
        except FileNotFoundError:
            names = set()
        names.discard(self._endpoint_name)
        for gone in self._peers.keys() - names:
            self._peers.pop(gone).close()
        for new in names - self._peers.keys():
            path = self._dir / new
            try:
                self._peers[new] = self._connect(path)
            except ConnectionRefusedError:
                self._unlink_stale(path)
            except OSError:
                pass  # went away while we listed; nothing to send to

    @staticmethod
    def _unlink_stale(path: Path) -> None:
        # ECONNREFUSED on a Unix socket path means nobody is bound to it any more.
        try:
            path.unlink()
        except OSError:
            pass

    # ------------------------------------------------------------------ send

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Write ``msg`` to every other endpoint of the channel.

        ``timeout=None`` waits until every receiver has room (python-can: "None blocks
        indefinitely"); otherwise it waits up to ``timeout`` seconds in total (0: not at
        all), and a receiver still full loses this frame (counted in ``tx_drops``, reported
        to it as an overflow error frame) and ``LoopbackError`` is raised.
        """
        if self._is_shutdown:
            raise LoopbackError(f"{self.channel_info}: send on a bus that is shut down")
        data = msg.data
        n = len(data) if data is not None else 0
        is_fd = msg.is_fd
        if is_fd:
            if not self._fd:
                raise LoopbackError(
                    f"{self.channel_info}: CAN FD frame 0x{msg.arbitration_id:X} on a bus opened with fd=False"
                )
            if n > _MAX_DATA:
                raise LoopbackError(
                    f"{self.channel_info}: frame 0x{msg.arbitration_id:X} has {n} data bytes, CAN FD carries at most 64"
                )
            wire_n = _FD_PADDED[n]
            dlc = wire_n
        else:
            if n > 8:
                raise LoopbackError(
                    f"{self.channel_info}: classical frame 0x{msg.arbitration_id:X} has {n} data "
                    "bytes, at most 8 (set is_fd=True for CAN FD)"
                )
            wire_n = n
            dlc = msg.dlc
        flags = _flags_of(msg)
        with self._tx_lock:
            if self._holding:
                if self._batch_frames == _BATCH_FRAMES:
                    self._release_locked(timeout)
                o = self._batch_len
                b = self._batch
                _HEADER.pack_into(b, o, msg.arbitration_id, flags, dlc, wire_n)
                o += _HEADER_SIZE
                if n:
                    b[o : o + n] = data
                if wire_n > n:
                    b[o + n : o + wire_n] = bytes(wire_n - n)
                if not self._batch_frames:
                    self._batch_first_id = msg.arbitration_id
                self._batch_len = o + wire_n
                self._batch_frames += 1
                return
            buf = self._tx_buf
            _HEADER.pack_into(buf, 0, msg.arbitration_id, flags, dlc, wire_n)
            if n:
                buf[_HEADER_SIZE : _HEADER_SIZE + n] = data
            if wire_n > n:
                buf[_HEADER_SIZE + n : _HEADER_SIZE + wire_n] = bytes(wire_n - n)
            self._deliver(self._tx_views[wire_n], flags, timeout, msg.arbitration_id)

    def hold(self) -> bool:
        """Collect the frames of the following :meth:`send` calls (up to 16) and deliver them
        as one message at :meth:`release`: a receiver wakes once for all of them and returns
        them one by one, in order. The rig sends its sensor and setpoint frames of a step
        this way. Not with ``receive_own_messages`` (returns False: frames go one by one)."""
        if self._own_tx is not None:
            return False
        self._holding = True
        return True

    def release(self, timeout: float | None = None) -> int:
        """Deliver the held frames as one message (``timeout`` as for :meth:`send`: a full
        receiver loses all of them, counted once per frame, and ``LoopbackError`` is raised);
        returns how many frames it carried."""
        with self._tx_lock:
            self._holding = False
            return self._release_locked(timeout)

    def datagram(self, frames: list[can.Message]) -> Datagram | None:
        """A fixed set of frames sent together as one message (as :meth:`hold` and
        :meth:`release` would send them), each frame's data a slice of the message itself: a
        sender that writes its data in place sends a step with one call and no per-frame work.
        ``frames`` give ID, flags and length (their data is ignored). None where the bus cannot
        (``receive_own_messages``, more than 16 frames): send frame by frame then."""
        if self._own_tx is not None or not 0 < len(frames) <= _BATCH_FRAMES:
            return None
        return Datagram(self, frames)

    def _release_locked(self, timeout: float | None) -> int:
        n = self._batch_frames
        if n:
            frame = self._batch_view[: self._batch_len]
            self._batch_len = self._batch_frames = 0
            self._deliver(frame, -1, timeout, self._batch_first_id, n)
        return n

    def _deliver(self, frame: memoryview, flags: int, timeout: float | None, frame_id: int, frames: int = 1) -> None:
        """One message to every peer (and to this bus with ``receive_own_messages``: ``flags``
        >= 0 only for a single frame in ``_tx_buf``); ``frames`` it carries, for the drop counts.
        Called with the tx lock held."""
        buf = self._tx_buf
        if _GENERATION.unpack_from(self._gen_map)[0] != self._gen_seen:
            self._refresh_peers()
        # a receiver that lost frames is told before its next frame; still full, it waits
        unnotified = self._send_overflow_notices() if self._overflowed else ()
        blocked: list[str] | None = None
        stale: list[str] | None = None
        for name, sock in self._peers.items():
            try:
                if name in unnotified:
                    raise BlockingIOError
                sock.send(frame, _SEND_FLAGS)
            except BlockingIOError:
                if blocked is None:
                    blocked = []
                blocked.append(name)
            except _STALE_ERRORS:
                if stale is None:
                    stale = []
                stale.append(name)
        if self._own_tx is not None and flags >= 0:
            buf[4] = flags | _F_OWN
            try:
                self._own_tx.send(frame, _SEND_FLAGS)
            except BlockingIOError:
                self.tx_drops[self._endpoint_name] = self.tx_drops.get(self._endpoint_name, 0) + 1
            finally:
                buf[4] = flags  # a retry to a full peer below must not carry _F_OWN
        if stale is not None:
            for name in stale:
                self._peers.pop(name).close()
                self._unlink_stale(self._dir / name)
        if blocked is not None:
            self._send_blocked(frame, blocked, timeout, frame_id, frames)

    def _send_blocked(self, frame: memoryview, blocked: list[str], timeout: float | None, frame_id: int,
                      frames: int = 1) -> None:
        """Off the common path: wait for full receivers (for ever with ``timeout=None``, else
        until ``timeout``), then drop, count and raise."""
        still_full: list[str] = []
        deadline = None if timeout is None else time.monotonic() + max(timeout, 0.0)
        for name in blocked:
            sock = self._peers.get(name)
            delivered = sock is None
            while not delivered:
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    break
                # The connection polls writable again once the receiver has drained some
                # frames, or when it is gone (the send then fails with EPIPE).
                select.select((), (sock,), (), remaining)
                try:
                    if name in self._overflowed and not self._notify(name, sock):
                        continue  # the notice first, then the frame
                    sock.send(frame, _SEND_FLAGS)
                    delivered = True
                except BlockingIOError:
                    continue
                except _STALE_ERRORS:
                    delivered = True  # the receiver is gone: nothing left to deliver to
            if not delivered:
                still_full.append(name)
        for name in still_full:
            self.tx_drops[name] = self.tx_drops.get(name, 0) + frames
            self._overflowed[name] = self._overflowed.get(name, 0) + frames
        if still_full:
            raise LoopbackError(
                f"{self.channel_info}: frame 0x{frame_id:X} not delivered to "
                f"{', '.join(still_full)} within {timeout} s (receiver queue full)"
            )

    def _send_overflow_notices(self) -> set[str]:
        """Tell receivers that lost frames, as a SocketCAN controller does: an error frame
        CAN_ERR_CRTL / CAN_ERR_CRTL_RX_OVERFLOW, with the number lost in bytes 4–7. Returns
        the receivers still too full to take the notice."""
        still_full: set[str] = set()
        for name in list(self._overflowed):
            sock = self._peers.get(name)
            if sock is None:
                del self._overflowed[name]
            elif not self._notify(name, sock):
                still_full.add(name)
        return still_full

    def _notify(self, name: str, sock: socket.socket) -> bool:
        """Send ``name`` its overflow notice; False if its queue is still full (nothing sent)."""
        buf = self._err_buf
        _HEADER.pack_into(buf, 0, _CAN_ERR_CRTL, _F_ERROR, _ERROR_DLC, _ERROR_DLC)
        buf[_HEADER_SIZE:] = bytes(_ERROR_DLC)
        buf[_HEADER_SIZE + 1] = _CAN_ERR_CRTL_RX_OVERFLOW
        struct.pack_into("<I", buf, _HEADER_SIZE + 4, min(self._overflowed[name], 0xFFFF_FFFF))
        try:
            sock.send(buf, _SEND_FLAGS)
        except BlockingIOError:
            return False  # still full: the count grows until it can be told
        except _STALE_ERRORS:
            pass  # gone: the stale-peer path of send() removes it
        del self._overflowed[name]
        return True

    # ------------------------------------------------------------------ receive

    def _add_conn(self, conn: socket.socket) -> None:
        conn.setblocking(False)
        self._conns[conn.fileno()] = conn
        self._epoll.register(conn.fileno(), select.EPOLLIN)
        self._ready.append(conn)  # a sender may have written before we accepted
        self._wait_set()

    def _wait_set(self) -> None:
        """What a recv that found nothing waits on: the listener and the connections themselves,
        so that the select both waits and says which are readable (no second epoll poll after it);
        select takes fds below FD_SETSIZE only, above that it waits on the epoll fd instead."""
        fds = [self._listener_fd, *self._conns]
        self._rx_select = fds if max(fds) < _FD_SETSIZE else [self._epoll_fd]

    def _drop_conn(self, conn: socket.socket) -> None:
        fd = conn.fileno()
        if self._conns.pop(fd, None) is not None:
            self._epoll.unregister(fd)
            self._wait_set()
        conn.close()

    def _accept_all(self) -> None:
        while True:
            try:
                conn, _ = self._listener.accept()
            except BlockingIOError:
                return
            self._add_conn(conn)

    def _read_frame(self, readable: list[int] | None = None) -> int:
        """Read one frame into the receive buffer without blocking; its size, or 0 if none.
        ``readable``: the fds a select just reported (else epoll is asked)."""
        ready = self._ready
        buf = self._rx_buf
        if readable is not None and readable[0] != self._epoll_fd:
            conns = self._conns
            for fd in readable:
                conn = conns.get(fd)
                if conn is not None:
                    ready.append(conn)
                else:  # the listener: a new sender
                    self._accept_all()
        while True:
            while ready:
                conn = ready.popleft()
                try:
                    n = conn.recv_into(buf)
                except BlockingIOError:
                    continue
                except (ConnectionResetError, OSError):
                    self._drop_conn(conn)
                    continue
                if n == 0:  # the sender left: end of its connection
                    self._drop_conn(conn)
                    continue
                # not re-queued: level-triggered epoll reports it again if it holds more,
                # after the others that were ready (round robin, one recv per frame)
                return n
            events = self._epoll.poll(0)
            if not events:
                return 0
            for fd, _ in events:
                if fd == self._listener_fd:
                    self._accept_all()
                elif fd == self._pending_fd:
                    continue  # frames of a message already read: _next_frame takes them
                else:
                    conn = self._conns.get(fd)
                    if conn is not None:
                        ready.append(conn)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """python-can's ``BusABC.recv``, the same contract and the same debug log (logger
        ``can.bus``), without that wrapper's per-frame work when the bus has no filters (the rig's
        and the controller's): a frame is returned as ``_recv_internal`` made it."""
        if self._filters is not None:
            return super().recv(timeout)
        off = self._rx_next
        # the next frame of a message already read: no wait, no system call
        msg = self._frame_at(off, self._rx_end) if off else None
        if msg is None:
            msg = self._wait_frame(timeout)
            if msg is None:
                return None
        if _BUS_LOG.isEnabledFor(self.RECV_LOGGING_LEVEL):
            _BUS_LOG.log(self.RECV_LOGGING_LEVEL, "Received: %s", msg)
        return msg

    def _wait_frame(self, timeout: float | None) -> can.Message | None:
        """The next frame within ``timeout`` (python-can's: None waits for ever, 0 not at all),
        passing over what is no frame (a malformed message, an ignored error frame)."""
        recv = self._next_frame
        if timeout is not None and timeout > 0:
            deadline = time.monotonic() + timeout
            msg = recv(timeout)
            while msg is None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                msg = recv(remaining)
            return msg
        msg = recv(timeout)
        while msg is None and timeout is None:
            msg = recv(None)
        return msg

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self._next_frame(timeout), False

    def _next_frame(self, timeout: float | None) -> can.Message | None:
        """The next frame, waiting up to ``timeout``; None if there is none (or it was not one)."""
        off = self._rx_next
        if off:  # the next frame of a message that carried several
            return self._frame_at(off, self._rx_end)
        try:
            if timeout is not None and timeout <= 0:
                n = self._read_frame()
                if not n:
                    return None
            else:
                # no epoll poll before a wait: the select returns at once if a frame is there
                n = self._read_frame() if self._ready else 0
                deadline = None if timeout is None else time.monotonic() + timeout
                while not n:
                    remaining = None if deadline is None else deadline - time.monotonic()
                    if remaining is not None and remaining <= 0:
                        return None
                    # select, not epoll.poll: epoll's timeout is whole milliseconds
                    readable = select.select(self._rx_select, (), (), remaining)[0]
                    if not readable:
                        return None
                    n = self._read_frame(readable)
        except (OSError, ValueError) as exc:
            raise LoopbackError(f"{self.channel_info}: receive failed: {exc}") from exc
        return self._frame_at(0, n)

    def _frame_at(self, off: int, n: int) -> can.Message | None:
        """The frame at ``off`` of the message of ``n`` bytes in the receive buffer."""
        timestamp = time.time()
        buf = self._rx_buf
        if n - off < _HEADER_SIZE:
            self._rest_done()
            self.rx_malformed += 1
            return None
        frame_id, flags, dlc, length = _HEADER.unpack_from(buf, off)
        start = off + _HEADER_SIZE
        end = start + length
        if end > n or length > _MAX_DATA:
            self._rest_done()
            self.rx_malformed += 1
            return None
        if end < n:  # more frames follow in this message
            self._rx_next, self._rx_end = end, n
            if self._fileno_taken and not self._pending_set:
                os.eventfd_write(self._pending_fd, 1)
                self._pending_set = True
        elif off:
            self._rest_done()
        if flags & _F_ERROR:
            if frame_id == _CAN_ERR_CRTL and length == _ERROR_DLC and buf[start + 1] & _CAN_ERR_CRTL_RX_OVERFLOW:
                self.rx_overflows += 1
                self.rx_frames_lost += struct.unpack_from("<I", buf, start + 4)[0]
            if self._ignore_error_frames:
                return None
        # the fields can.Message.__init__ sets (check=False), set directly: a quarter of its cost
        msg = _new_message(_Message)
        msg.timestamp = timestamp
        msg.arbitration_id = frame_id
        (msg.is_extended_id, msg.is_remote_frame, msg.is_error_frame, msg.is_fd, msg.is_rx, msg.bitrate_switch,
         msg.error_state_indicator) = _FLAG_FIELDS[flags]
        msg.channel = self.channel_name
        msg.data = bytearray() if flags & _F_REMOTE else buf[start:end]
        msg.dlc = dlc
        return msg

    def _rest_done(self) -> None:
        """No frames of a read message wait any more."""
        self._rx_next = 0
        if self._pending_set:
            os.eventfd_read(self._pending_fd)
            self._pending_set = False

    def fileno(self) -> int:
        """The receive side (an epoll fd): readable when a frame is waiting."""
        if not self._fileno_taken:
            self._fileno_taken = True
            if self._rx_next and not self._pending_set:  # frames of a message already read wait
                os.eventfd_write(self._pending_fd, 1)
                self._pending_set = True
        return self._epoll_fd

    # ------------------------------------------------------------------ lifecycle

    @property
    def endpoint(self) -> Path:
        """This bus's socket path (its identity in ``tx_drops`` of its peers)."""
        return self._endpoint

    def shutdown(self) -> None:
        """Leave the channel: close sockets, unlink the endpoint, remove an empty channel dir."""
        if self._is_shutdown:
            return
        super().shutdown()
        with self._tx_lock:
            for sock in self._peers.values():
                sock.close()
            self._peers.clear()
            if self._own_tx is not None:
                self._own_tx.close()
                self._own_tx = None
        # Leave under the membership lock, so a joiner never meets a half-removed channel.
        fcntl.flock(self._gen_fd, fcntl.LOCK_EX)
        try:
            self._endpoint.unlink(missing_ok=True)
            self._listener.close()
            for conn in list(self._conns.values()):
                conn.close()
            self._conns.clear()
            self._ready.clear()
            self._epoll.close()
            os.close(self._pending_fd)
            _GENERATION.pack_into(self._gen_map, 0, _GENERATION.unpack_from(self._gen_map)[0] + 1)
            self._gen_map.close()
            _remove_dead_locked(self._dir)
        finally:
            os.close(self._gen_fd)  # drops the lock

    @staticmethod
    def _detect_available_configs() -> list[can.typechecking.AutoDetectedConfig]:
        """Channels that have at least one endpoint now."""
        root = default_runtime_dir()
        try:
            channels = sorted(p.name for p in root.iterdir() if p.is_dir() and any(p.iterdir()))
        except OSError:
            return []
        return [{"interface": "hil_loopback", "channel": c} for c in channels]


def _flags_of(msg: can.Message) -> int:
    """The flags byte of ``msg`` on the wire."""
    return ((_F_EXTENDED if msg.is_extended_id else 0) | (_F_REMOTE if msg.is_remote_frame else 0)
            | (_F_ERROR if msg.is_error_frame else 0) | (_F_FD if msg.is_fd else 0)
            | (_F_BRS if msg.bitrate_switch else 0) | (_F_ESI if msg.error_state_indicator else 0))


class Datagram:
    """Frames a :class:`LoopbackBus` sends together, laid out once (:meth:`LoopbackBus.datagram`).

    The bytes are those :meth:`LoopbackBus.hold` / :meth:`~LoopbackBus.release` put on the
    wire for the same frames: a receiver, python-can tools included, sees the same frames.
    ``data[j]`` is frame ``j``'s data, a writable view of the message: fill it, then
    :meth:`send`. A CAN FD frame whose length is not a valid FD length is refused here, once,
    instead of being padded at every send.
    """

    def __init__(self, bus: LoopbackBus, frames: list[can.Message]):
        self.bus = bus
        layout = []
        size = 0
        for msg in frames:
            n = len(msg.data) if msg.data is not None else 0
            if msg.is_fd:
                if not bus._fd:
                    raise LoopbackError(
                        f"{bus.channel_info}: CAN FD frame 0x{msg.arbitration_id:X} on a bus opened with fd=False")
                if n > _MAX_DATA or _FD_PADDED[n] != n:
                    raise LoopbackError(f"{bus.channel_info}: frame 0x{msg.arbitration_id:X}: {n} data bytes "
                                        "is not a CAN FD length")
                dlc = n
            else:
                if n > 8:
                    raise LoopbackError(f"{bus.channel_info}: classical frame 0x{msg.arbitration_id:X} has {n} "
                                        "data bytes, at most 8")
                dlc = n
            flags = _flags_of(msg)
            layout.append((msg.arbitration_id, flags, dlc, n, size))
            size += _HEADER_SIZE + n
        self.buffer = bytearray(size)
        view = memoryview(self.buffer)
        self.data: list[memoryview] = []
        for frame_id, flags, dlc, n, at in layout:
            _HEADER.pack_into(self.buffer, at, frame_id, flags, dlc, n)
            self.data.append(view[at + _HEADER_SIZE:at + _HEADER_SIZE + n])
        self._view = view
        self._first_id = layout[0][0]
        self.frames = len(layout)

    def send(self, timeout: float | None = None) -> None:
        """Deliver the frames as they are now (``timeout`` as for :meth:`LoopbackBus.send`: a
        full receiver loses all of them, counted per frame, and ``LoopbackError`` is raised)."""
        bus = self.bus
        if bus._is_shutdown:
            raise LoopbackError(f"{bus.channel_info}: send on a bus that is shut down")
        with bus._tx_lock:
            bus._deliver(self._view, -1, timeout, self._first_id, self.frames)
