"""Frames of one role (sensors, setpoints, commands) as one flat signal vector.

A role may span several DBC messages (classical CAN carries one float32 per frame); the
rig and the controller work on one vector per role, aligned with a list of signal names.
``FrameSet`` encodes that vector into its frames, and decodes frames back into it. Frames
are keyed by their ID word (``hil.bus.e2e.id_word``): a 29-bit frame with the same number
is another frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import can
import numpy as np

from hil.bus.codec import FrameCodec
from hil.bus.dbc import payload_signal_names
from hil.bus.e2e import E2EProfile, FrameSpec
from hil.errors import CodecError

#: ``state`` values of the controller's status frame (the READY handshake of ``hil run``)
STATE_READY = 1.0
STATE_RUNNING = 2.0
STATE_STOPPING = 3.0
#: the protocol version a status frame's ``protocol`` signal states (docs/protocol.md, "Versioning");
#: the rig refuses a controller that states another one
PROTOCOL_VERSION = 1


class FrameSet:
    """The messages of one role, their codecs and the flat vector of their signals.

    ``send`` with ``timeout=0`` never waits: a frame the bus refuses (a full queue) is
    dropped and counted in ``tx_dropped`` (the first refusal's text in ``tx_error``).
    ``nonfinite_ok``: NaN/±inf in float signals are sent as they are (see ``FrameCodec``).
    """

    def __init__(self, db, message_names: Sequence[str], *, fd: bool, bitrate_switch: bool = True,
                 profile: E2EProfile | None = None, sessionless: bool = False, source: str = "DBC",
                 nonfinite_ok: bool = False):
        self.db = db
        self.codecs: list[FrameCodec] = []
        self.names: list[str] = []
        self._slots: list[slice] = []  # each frame's signals are one contiguous run of ``values``
        for mname in message_names:
            try:
                msg = db.get_message_by_name(mname)
            except KeyError:
                raise CodecError(f"{source}: no message {mname!r}") from None
            codec = FrameCodec(msg, source=source, fd=fd, profile=profile, sessionless=sessionless,
                               nonfinite_ok=nonfinite_ok)
            sig = payload_signal_names(msg)
            self._slots.append(slice(len(self.names), len(self.names) + len(sig)))
            self.names.extend(sig)
            self.codecs.append(codec)
        self.values = np.zeros(len(self.names))
        # each frame's slice of ``values``: accept decodes into it
        self._views = [self.values[slot] for slot in self._slots]
        #: per signal of ``values``: can a NaN/±inf be sent in it (an IEEE float signal, ``nonfinite_ok``)
        self.carries_nonfinite = np.array(
            [nonfinite_ok and c.message.get_signal_by_name(n).is_float for c in self.codecs for n in c.signal_names],
            dtype=bool)
        #: the ID words of the frames, in order
        self.ids = [c.key for c in self.codecs]
        self._index_of_id = {key: i for i, key in enumerate(self.ids)}
        self._seq = [-1] * len(self.codecs)
        # one can.Message per frame whose data is the codec's buffer: send() encodes in place
        self._messages = [c.new_message() for c in self.codecs]
        for m in self._messages:
            m.bitrate_switch = fd and bitrate_switch
        # what send walks per frame; a set of one frame encodes the whole vector, no view of it
        whole = len(self.codecs) == 1
        self._sends = [(c, None if whole else slot, m) for c, slot, m in
                       zip(self.codecs, self._slots, self._messages, strict=True)]
        self.tx_dropped = 0
        self.tx_error = ""
        # bound to a datagram of its own frames only (bind): send() hands it to the bus in one call
        self._datagram = None

    def index(self, names: Sequence[str]) -> np.ndarray:
        """Positions of ``names`` in the flat vector (raises KeyError naming a missing one)."""
        return np.array([self.names.index(n) for n in names], dtype=np.intp)

    def specs(self) -> list[FrameSpec]:
        """What a receiver of these frames expects (``E2EChecker``)."""
        return [c.spec() for c in self.codecs]

    def names_by_id(self) -> dict[int, str]:
        return {c.key: c.name for c in self.codecs}

    def set_session(self, session: int) -> None:
        """Protect the frames with a new session value (the controller learns it at start)."""
        for c in self.codecs:
            c.set_session(session)

    # ------------------------------------------------------------------ sending side
    def messages(self) -> list[can.Message]:
        """The frames as ``can.Message`` (ID, flags, length; the data is the codec's frame)."""
        return list(self._messages)

    def bind(self, datagram, first: int = 0) -> None:
        """Encode each frame into its slice of ``datagram`` (a ``hil.bus.loopback.Datagram``,
        frames ``first`` to ``first + len(ids) - 1`` of it). A datagram of this set's frames
        alone is then what :meth:`send` hands to its bus, one call a step; a set that shares
        one (the rig's sensor and setpoint frames) is encoded (:meth:`encode`) and the
        datagram sent by its owner."""
        for j, (codec, msg) in enumerate(zip(self.codecs, self._messages, strict=True)):
            view = datagram.data[first + j]
            codec.place(view)
            msg.data = view  # a frame sent on its own (frame by frame) still carries the same bytes
        self._datagram = datagram if first == 0 and datagram.frames == len(self.codecs) else None

    def encode(self, seq: int, values: np.ndarray) -> None:
        """Encode ``values`` with counter ``seq`` into the frames, without sending them."""
        for codec, slot, _msg in self._sends:
            codec.encode(seq, values if slot is None else values[slot])

    def send(self, bus: can.BusABC, seq: int, values: np.ndarray, timeout: float | None = None) -> None:
        """Encode ``values`` (aligned with ``names``) with counter ``seq`` and send every frame."""
        datagram = self._datagram
        if datagram is not None and bus is datagram.bus:
            self.encode(seq, values)
            try:
                datagram.send(timeout)
            except can.CanOperationError as exc:
                if timeout is None:
                    raise
                self.tx_dropped += len(self._sends)
                if not self.tx_error:
                    self.tx_error = f"frames {', '.join(c.name for c in self.codecs)}: {exc}"
            return
        for codec, slot, msg in self._sends:
            # a view: the codec copies into its frame buffer
            codec.encode(seq, values if slot is None else values[slot])
            try:
                bus.send(msg, timeout)
            except can.CanOperationError as exc:
                if timeout is None:
                    raise
                self.tx_dropped += 1
                if not self.tx_error:
                    self.tx_error = f"frame {codec.name}: {exc}"

    # ------------------------------------------------------------------ receiving side
    def owns(self, key: int) -> bool:
        """Whether the frame with this ID word is one of the set."""
        return key in self._index_of_id

    def accept(self, key: int, data: bytes | bytearray) -> int:
        """Decode an E2E-checked frame into the flat vector; returns its seq (low 16 bits)."""
        i = self._index_of_id[key]
        seq = self.codecs[i].decode(data, self._views[i])[0]
        self._seq[i] = seq
        return seq

    def complete(self, seq: int) -> bool:
        """True when every frame of the role has been received with counter ``seq``."""
        for s in self._seq:
            if s != seq:
                return False
        return True

    def complete_frames(self, seq: int, first: int, stop: int) -> bool:
        """True when frames ``first`` to ``stop - 1`` (one controller's) have counter ``seq``."""
        seqs = self._seq
        for i in range(first, stop):
            if seqs[i] != seq:
                return False
        return True

    def frame_index(self, key: int) -> int:
        """The position of the frame with this ID word in the set."""
        return self._index_of_id[key]

    def slot(self, i: int) -> slice:
        """Where frame ``i``'s signals are in ``values``."""
        return self._slots[i]

    def reset(self) -> None:
        """Forget which counters were received (a new run)."""
        for i in range(len(self._seq)):
            self._seq[i] = -1


class RoleFrames(NamedTuple):
    """The frame sets of a rig config, by role; ``start`` is None if the DBC has no start frame.
    With several controllers ``commands`` and ``status`` hold the frames of all of them."""

    sensors: FrameSet
    setpoints: FrameSet
    commands: FrameSet
    status: FrameSet
    start: FrameSet | None
    #: the end-of-run frame (None: the DBC has none)
    stop: FrameSet | None = None


def role_frames(db, config, profile: E2EProfile, *, source: str = "DBC",
                nonfinite_commands: bool = False) -> RoleFrames:
    """The frame sets ``config`` (a ``RigConfig``) names in ``db``, protected by ``profile``.
    ``nonfinite_commands``: the command frames send NaN/±inf as they are (the controller side)."""
    fr, fd = config.frames, config.bus.fd

    def make(names: Sequence[str], sessionless: bool = False, nonfinite_ok: bool = False) -> FrameSet:
        return FrameSet(db, names, fd=fd, profile=profile, sessionless=sessionless, source=source,
                        nonfinite_ok=nonfinite_ok)

    from hil.config.controllers import controller_specs

    names = {m.name for m in db.messages}
    # several controllers: every one's command frames, in config order, and every one's status frame
    status = [spec.status_frame for spec in controller_specs(config)]
    return RoleFrames(make(fr.sensors), make(fr.setpoints), make(fr.commands, nonfinite_ok=nonfinite_commands),
                      make(status),
                      make([fr.start], sessionless=True) if fr.start in names else None,
                      make([fr.stop]) if fr.stop in names else None)
