"""``FrameCodec``: encode/decode one rig frame on the hot path, precompiled from a cantools
``Message``.

Three ways, chosen once at construction:

- ``float32_view`` — the rig layout (seq, crc, contiguous float32 from byte 4): the payload
  is a numpy float32 view of a preallocated buffer, so encode and decode copy the values
  with one numpy assignment and allocate nothing per frame.
- ``struct`` — other byte-aligned little-endian layouts of plain (unscaled) fields: float32,
  float64 and 8/16/32/64-bit signed or unsigned integers, mixed, gaps allowed (the derived
  layout's Integer, Enumeration and Boolean signals): one precompiled ``struct.Struct``; with
  integer fields each value is checked against its field's range and for being integral in one
  pass, into a preallocated argument list.
- ``cantools`` — anything else (bit-packed, big endian, scaled integers): cantools' own
  ``Message.encode``/``decode``, with the scaled-integer range checked here so an overflow is
  an error and not a silently wrapped raw value.

In every mode ``encode`` fills ``seq``, the MAC trailer (``bus.e2e = "mac"``) and the CRC
(``hil.bus.e2e``, docs/protocol.md). Non-finite values
(NaN, ±inf) and values outside the signal's range (its type, and the DBC's ``[min|max]``
where one is given) are refused with ``CodecError`` naming the DBC, message and signal: a NaN
command must never reach a plant. The one exception is a codec built with ``nonfinite_ok``
(the controller runtime's command frames): there NaN/±inf travel as IEEE values in float
signals, so the rig sees them, counts them and applies the safe input instead (README "Safety
and faults"). ``decode`` returns what is on the wire; the E2E check decides whether a frame is
applied.
"""

from __future__ import annotations

import binascii
import hmac
import math
import os
import struct
import sys
from collections.abc import Mapping

import can
import cantools.database
import numpy as np
from cantools.database.can import Message

from hil.bus.dbc import (
    CRC_SIGNAL,
    HEADER_BYTES,
    SEQ_SIGNAL,
    data_id_of,
    get_message,
    load_dbc,
    payload_signal_names,
)
from hil.bus.e2e import MAC_BYTES, MAC_TRAILER, E2EProfile, FrameSpec, crc_seed, id_word
from hil.bus.load import FD_LENGTHS
from hil.errors import CodecError

__all__ = ["FrameCodec", "wire_length"]

_FLT_MAX = float(np.finfo(np.float32).max)
_DBL_MAX = sys.float_info.max
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_PREFIX = struct.Struct("<IHI")


def wire_length(dbc_length: int, *, fd: bool, mac: bool, where: str = "frame") -> int:
    """Bytes on the wire of a message of ``dbc_length``: CAN FD pads to a valid FD length,
    ``mac`` adds the trailer; ``CodecError`` says why a frame cannot carry it."""
    need = dbc_length + (MAC_TRAILER if mac else 0)
    if not fd:
        if mac:
            raise CodecError(
                f"{where}: bus.e2e = 'mac' needs CAN FD: a classical CAN frame carries 8 bytes, the E2E "
                f"header takes 4 and the MAC trailer {MAC_TRAILER} more (set bus.fd = true, or bus.e2e = 'crc')")
        if dbc_length > 8:
            raise CodecError(f"{where}: {dbc_length} bytes, a classical CAN frame carries 8 (set bus.fd = true)")
        return dbc_length
    if need > 64:
        extra = f" + the {MAC_TRAILER}-byte MAC trailer" if mac else ""
        raise CodecError(f"{where}: {dbc_length} bytes{extra} do not fit a CAN FD frame (64 bytes)")
    return next(n for n in FD_LENGTHS if n >= need)


def _is_plain_float(sig: cantools.database.can.Signal, bits: int) -> bool:
    return (
        sig.is_float
        and sig.length == bits
        and sig.byte_order == "little_endian"
        and sig.start % 8 == 0
        and sig.scale == 1
        and sig.offset == 0
        and not sig.is_multiplexer
        and sig.multiplexer_ids is None
    )


#: struct codes of the plain integer fields, by (bits, signed)
_INT_CODES = {(8, False): "B", (8, True): "b", (16, False): "H", (16, True): "h", (32, False): "I", (32, True): "i",
              (64, False): "Q", (64, True): "q"}


def _is_plain_int(sig: cantools.database.can.Signal) -> bool:
    return (
        not sig.is_float
        and (sig.length, bool(sig.is_signed)) in _INT_CODES
        and sig.byte_order == "little_endian"
        and sig.start % 8 == 0
        and sig.scale == 1
        and sig.offset == 0
        and not sig.is_multiplexer
        and sig.multiplexer_ids is None
    )


def _is_plain(sig: cantools.database.can.Signal) -> bool:
    return _is_plain_float(sig, 32) or _is_plain_float(sig, 64) or _is_plain_int(sig)


class FrameCodec:
    """Encoder/decoder of one rig frame: ``seq`` + ``crc`` + named payload signals.

    ``encode`` returns the codec's own buffer (valid until the next ``encode``); ``decode``
    returns the codec's own output array (valid until the next ``decode``). Copy to keep.
    ``new_message()`` gives a ``can.Message`` whose data *is* that buffer: encode, then send
    the same message object every step.

    ``fd`` (default: the DBC's frame format) is how the frame goes on the wire; ``profile``
    (default: "crc", no session) how it is protected. ``length`` is the DBC length,
    ``wire_length`` the bytes on the wire (FD padding, MAC trailer).
    """

    def __init__(self, message: Message, *, source: str = "DBC", fd: bool | None = None,
                 profile: E2EProfile | None = None, sessionless: bool = False, nonfinite_ok: bool = False):
        self.message = message
        self.source = source
        #: NaN/±inf in a float signal is sent as it is (finite values out of range are still refused)
        self.nonfinite_ok = nonfinite_ok
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.length: int = message.length
        # a DBC without the VFrameFormat attribute says "classical" even for 64 bytes: only FD carries them
        self.is_fd: bool = bool(message.is_fd or message.length > 8) if fd is None else bool(fd)
        self.is_extended_id: bool = bool(message.is_extended_frame)
        #: the frame's identity (docs/protocol.md, "Frame identity")
        self.key: int = id_word(self.frame_id, self.is_extended_id)
        self._where = f"{source}: message {self.name}"
        try:
            self.data_id: int = data_id_of(message)
        except CodecError as exc:
            raise CodecError(f"{source}: {exc}") from None
        self.profile = profile or E2EProfile()
        self.sessionless = sessionless
        self._check_header()
        self.wire_length: int = wire_length(self.length, fd=self.is_fd, mac=self.profile.mac, where=self._where)
        self.signal_names: tuple[str, ...] = tuple(payload_signal_names(message))
        self._signals = [message.get_signal_by_name(n) for n in self.signal_names]
        n = len(self.signal_names)
        self._n = n
        self._buf = bytearray(self.wire_length)
        self._buf_seq = memoryview(self._buf)[:2]
        self._buf_rest = memoryview(self._buf)[HEADER_BYTES:]
        self._mac_key = self.profile.key if self.profile.mac else None
        if self._mac_key is not None:
            self._buf_payload = memoryview(self._buf)[HEADER_BYTES:self.length]
            self._buf_mac = memoryview(self._buf)[self.length + 2:self.length + 2 + MAC_BYTES]
        self.set_session(self.profile.session)
        self._out = np.zeros(n, dtype=np.float64)
        self.mode = self._choose_mode()
        if self.mode == "float32_view":
            self._rx = bytearray(self.wire_length)
            # encode packs the values' Python floats with seq (struct's float32 rounding is the C
            # cast numpy's assignment does); decode copies through a float32 view
            self._pack = struct.Struct(f"<HH{n}f")
            self._rx_f32 = np.frombuffer(self._rx, dtype="<f4", count=n, offset=HEADER_BYTES)
        elif self.mode == "struct":
            self._struct = self._compile_struct()
        self._limit = _FLT_MAX if self._all_float(32) else _DBL_MAX
        self._raw_bounds = [self._physical_bounds(s) for s in self._signals]
        #: struct mode with integer fields: per field (low, high, integral), and the pack arguments
        self._typed = self.mode == "struct" and any(not sig.is_float for sig in self._signals)
        if self._typed:
            self._fields = [(lo, hi, not sig.is_float) for sig, (lo, hi) in
                            zip(self._signals, self._raw_bounds, strict=True)]
            self._args: list[float | int] = [0] * (2 + n)
        # A DBC [min|max] narrower than the float type is checked per signal on the fast paths
        # too; without one the single max/min test suffices.
        self._ranged = self.mode != "cantools" and any(
            lo > -self._limit or hi < self._limit for lo, hi in self._raw_bounds)
        # what the all-float fast paths compare each value with: the signal's range where the DBC
        # narrows one (within the float type's), else the float type's
        self._checks = self._raw_bounds if self._ranged else [(-self._limit, self._limit)] * n

    def place(self, buffer: memoryview) -> None:
        """Encode into ``buffer`` from now on (``wire_length`` writable bytes: a frame's slice
        of a ``hil.bus.loopback.Datagram``), so that a sender need not copy the frame again;
        what the frame holds now is carried over."""
        if len(buffer) != self.wire_length or buffer.readonly:
            raise CodecError(f"{self._where}: a buffer of {len(buffer)} bytes for a frame of {self.wire_length}")
        buffer[:] = self._buf
        self._buf = buffer
        self._buf_seq = buffer[:2]
        self._buf_rest = buffer[HEADER_BYTES:]
        if self._mac_key is not None:
            self._buf_payload = buffer[HEADER_BYTES:self.length]
            self._buf_mac = buffer[self.length + 2:self.length + 2 + MAC_BYTES]

    @classmethod
    def from_dbc(cls, path: str | os.PathLike[str], message_name: str) -> FrameCodec:
        """Codec for ``message_name`` of the DBC file at ``path``."""
        return cls(get_message(load_dbc(path), message_name, source=str(path)), source=str(path))

    # ------------------------------------------------------------------ set-up

    def set_session(self, session: int) -> None:
        """Protect with ``session`` from now on (0: none). A sessionless frame ignores it."""
        s = 0 if self.sessionless else session
        self._seed = crc_seed(self.key, self.data_id, s)
        if self._mac_key is not None:
            self._mac_in = bytearray(_PREFIX.pack(self.key, self.data_id, s) + bytes(self.length))
            self._mac_payload = memoryview(self._mac_in)[14:]

    def spec(self) -> FrameSpec:
        """What a receiver of this frame expects (``E2EChecker``)."""
        return FrameSpec(self.key, self.wire_length, self.is_fd, self.data_id, self.name,
                         trailer_at=self.length, sessionless=self.sessionless)

    def _check_header(self) -> None:
        for name, start in ((SEQ_SIGNAL, 0), (CRC_SIGNAL, 16)):
            try:
                sig = self.message.get_signal_by_name(name)
            except KeyError:
                raise CodecError(
                    f"{self._where}: no E2E signal {name!r} (rig layout needs seq, crc)"
                ) from None
            if (
                (sig.start, sig.length, sig.byte_order, sig.is_signed, sig.is_float)
                != (start, 16, "little_endian", False, False)
                or sig.scale != 1
                or sig.offset != 0
            ):
                raise CodecError(
                    f"{self._where}: signal {name}: expected unsigned 16-bit little endian at bit "
                    f"{start}, got {sig.length} bits {sig.byte_order} at bit {sig.start}"
                )
        if self.length < HEADER_BYTES:
            raise CodecError(f"{self._where}: length {self.length} cannot hold seq and crc")

    def _all_float(self, bits: int) -> bool:
        return bool(self._signals) and all(_is_plain_float(s, bits) for s in self._signals)

    def _choose_mode(self) -> str:
        if self._all_float(32):
            contiguous = all(s.start == 8 * (HEADER_BYTES + 4 * i) for i, s in enumerate(self._signals))
            return "float32_view" if contiguous else "struct"
        if not self._signals or all(_is_plain(s) for s in self._signals):
            return "struct"
        return "cantools"

    def _compile_struct(self) -> struct.Struct:
        fmt = ["<HH"]
        pos = HEADER_BYTES
        for s in self._signals:
            start = s.start // 8
            if start < pos:
                raise CodecError(f"{self._where}: signal {s.name} overlaps the previous signal")
            fmt.append("x" * (start - pos))
            if s.is_float:
                fmt.append("f" if s.length == 32 else "d")
            else:
                fmt.append(_INT_CODES[(s.length, bool(s.is_signed))])
            pos = start + s.length // 8
        fmt.append("x" * (self.length - pos))
        return struct.Struct("".join(fmt))

    @staticmethod
    def _physical_bounds(sig: cantools.database.can.Signal) -> tuple[float, float]:
        """The physical range the raw field can carry (and the DBC min/max, if given)."""
        if sig.is_float:
            lim = _FLT_MAX if sig.length == 32 else _DBL_MAX
            lo, hi = -lim, lim
        else:
            if sig.is_signed:
                raw_lo, raw_hi = -(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1
            else:
                raw_lo, raw_hi = 0, (1 << sig.length) - 1
            a = raw_lo * sig.scale + sig.offset
            b = raw_hi * sig.scale + sig.offset
            lo, hi = min(a, b), max(a, b)
        if sig.minimum == 0 and sig.maximum == 0:  # DBC "[0|0]": no range given
            return lo, hi
        if sig.minimum is not None:
            lo = max(lo, sig.minimum)
        if sig.maximum is not None:
            hi = min(hi, sig.maximum)
        return lo, hi

    # ------------------------------------------------------------------ hot path

    def new_message(self) -> can.Message:
        """A ``can.Message`` for this frame whose ``data`` is the encode buffer."""
        return can.Message(
            arbitration_id=self.frame_id,
            is_extended_id=self.is_extended_id,
            is_fd=self.is_fd,
            bitrate_switch=self.is_fd,
            data=self._buf,
        )

    def encode(self, seq: int, values: np.ndarray) -> bytearray:
        """Fill the frame: counter ``seq`` (low 16 bits in ``seq``; with a MAC the high 16 in
        the trailer), payload ``values`` (in ``signal_names`` order), MAC, CRC."""
        if len(values) != self._n:
            raise CodecError(f"{self._where}: {len(values)} values for {self._n} signals {self.signal_names}")
        mode = self.mode
        if mode == "cantools":
            self._encode_cantools(seq, values)
        elif self._typed:
            self._encode_typed(seq, values)
        else:
            floats = values.tolist()
            # a frame holds a handful of signals: Python compares beat numpy's max and min; NaN
            # fails both comparisons, ±inf and float32 overflow fail one
            for v, (lo, hi) in zip(floats, self._checks, strict=True):
                if not lo <= v <= hi:
                    self._refuse(values)
                    break
            if mode == "float32_view":
                self._pack.pack_into(self._buf, 0, seq & 0xFFFF, 0, *floats)
            else:
                self._struct.pack_into(self._buf, 0, seq & 0xFFFF, 0, *floats)
        if self._mac_key is not None:
            counter = seq & 0xFFFF_FFFF
            _U16.pack_into(self._buf, self.length, counter >> 16)
            _U32.pack_into(self._mac_in, 10, counter)
            self._mac_payload[:] = self._buf_payload
            self._buf_mac[:] = hmac.digest(self._mac_key, self._mac_in, "sha256")[:MAC_BYTES]
        crc = binascii.crc_hqx(self._buf_rest, binascii.crc_hqx(self._buf_seq, self._seed))
        _U16.pack_into(self._buf, 2, crc)
        return self._buf

    def decode(self, data: bytes | bytearray | memoryview, out: np.ndarray | None = None) -> tuple[int, np.ndarray]:
        """``(seq, values)`` of a received frame; ``values`` is ``out`` (float64, one per signal:
        a ``FrameSet`` passes its slice of the role's vector, saving a copy), else the codec's own array."""
        if len(data) != self.wire_length:
            raise CodecError(f"{self._where}: frame has {len(data)} bytes, expected {self.wire_length}")
        if out is None:
            out = self._out
        mode = self.mode
        if mode == "float32_view":
            rx = self._rx
            rx[:] = data
            out[:] = self._rx_f32
            return rx[0] | (rx[1] << 8), out
        if mode == "struct":
            fields = self._struct.unpack_from(data)
            out[:] = fields[2:]
            return fields[0], out
        return self._decode_cantools(data, out)

    def _encode_typed(self, seq: int, values: np.ndarray) -> None:
        """struct mode with integer fields: range and integrality of every value in one Python pass
        (a frame holds a handful of signals: this beats numpy calls), then one ``pack_into``."""
        args = self._args
        args[0] = seq & 0xFFFF
        k = 2
        for v, (lo, hi, integral) in zip(values.tolist(), self._fields, strict=True):
            if not lo <= v <= hi:  # NaN fails too
                if integral or math.isfinite(v) or not self.nonfinite_ok:
                    self._refuse(values)
            elif integral:
                iv = int(v)
                if iv != v:
                    self._refuse(values)
                v = iv
            args[k] = v
            k += 1
        self._struct.pack_into(self._buf, 0, *args)

    # ------------------------------------------------------------------ off the common path

    def _check_each(self, values: list[float]) -> None:
        """``CodecError`` naming the first value that is not finite or outside its signal's range
        (a non-finite value in a float signal passes when ``nonfinite_ok``)."""
        for name, sig, v, (lo, hi) in zip(self.signal_names, self._signals, values, self._raw_bounds, strict=True):
            if math.isfinite(v):
                if lo <= v <= hi and (sig.is_float or self.mode == "cantools" or v == int(v)):
                    continue
                if lo <= v <= hi:
                    raise CodecError(f"{self._where}: signal {name}: value {v!r} is not an integer "
                                     f"({sig.length}-bit {'signed' if sig.is_signed else 'unsigned'} field)")
            elif self.nonfinite_ok and sig.is_float:
                continue
            raise CodecError(f"{self._where}: signal {name}: value {v!r} does not fit ({lo:g}..{hi:g})")

    def _refuse(self, values: np.ndarray) -> None:
        """Raise for the value that does not fit; returns only for non-finite values ``nonfinite_ok`` lets through."""
        self._check_each(values.tolist())
        if not self.nonfinite_ok:
            raise CodecError(f"{self._where}: values do not fit")  # unreachable unless bounds disagree

    def _encode_cantools(self, seq: int, values: np.ndarray) -> None:
        floats = values.tolist()
        self._check_each(floats)
        data: dict[str, float | int] = dict(zip(self.signal_names, floats, strict=True))
        data[SEQ_SIGNAL] = seq & 0xFFFF
        data[CRC_SIGNAL] = 0
        try:
            encoded = self.message.encode(data, scaling=True, padding=False, strict=True)
        except (cantools.database.EncodeError, ValueError, OverflowError) as exc:
            raise CodecError(f"{self._where}: {exc}") from exc
        self._buf[:self.length] = encoded

    def _decode_cantools(self, data: bytes | bytearray | memoryview, out: np.ndarray) -> tuple[int, np.ndarray]:
        try:
            fields: Mapping[str, object] = self.message.decode(
                bytes(data[:self.length]), decode_choices=False, scaling=True
            )
        except (cantools.database.DecodeError, ValueError) as exc:
            raise CodecError(f"{self._where}: cannot decode: {exc}") from exc
        for i, name in enumerate(self.signal_names):
            out[i] = float(fields[name])  # type: ignore[arg-type]
        return int(fields[SEQ_SIGNAL]), out  # type: ignore[call-overload]

