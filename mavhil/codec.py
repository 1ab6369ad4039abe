"""The contract's per-step messages packed and parsed at the cost of their bytes, frame for frame
what pymavlink makes of them (tests/test_codec.py checks it against pymavlink's own encoder and
parser). pymavlink's ``pack`` rebuilds a header object and runs its CRC class per message, and its
parser walks a frame byte-stage by byte-stage through Python; here a message type has a plan, made
once from pymavlink's own description of it (its Struct, field order, array lengths, CRC extra),
and a frame costs one struct call, one CRC call (pymavlink's fastcrc) and, when signed, one
SHA-256 (hashlib), the way pymavlink signs.

- ``Packer(cls).pack(mav, *fields)``: the fields in the order of pymavlink's ``*_encode`` (arrays
  as sequences of their length; the MAVLink 2 extension fields at the end may be left out, for
  pymavlink's defaults), packed with ``mav``'s sequence number, which then advances, and
  signed when ``mav`` signs: ``mavhil.framing.frame(cls(*fields), mav)``'s bytes. An array of
  another length goes through pymavlink.
- ``pack_message(msg, mav)``: a message object packed the same way, for a stream that builds
  pymavlink's objects (the vehicle's).
- ``parse_buffer(mav, data)``: ``mav.parse_buffer(data)``'s messages and ``mav``'s state after it
  (receive buffer, counters, signing state) for whole MAVLink 2 frames of ``STEP_MESSAGES``; from
  the first byte that is anything else (garbage, a frame cut short, a CRC or another id, MAVLink 1,
  a frame left half-read by the last call) pymavlink parses the rest.
- ``parse_buffer(mav, data, records=True)``: the same, and ``mav`` in the same state, but each
  message the fast path parses is a ``StepMessage``: its fields as pymavlink decodes them (arrays
  as tuples), read by the same names, and the frame's ids, sequence number and bytes by
  pymavlink's getters. It is what the two ends of a step read: pymavlink's object keeps some
  twenty attributes per message (its header object, payload, CRC, signing flags), and building
  them cost more than parsing the frame. It also answers ``to_dict``, ``to_json`` and
  ``format_attr`` as pymavlink's message does, and ``pack_message`` packs it.
"""

from __future__ import annotations

import hashlib
import json
import struct
from operator import itemgetter

from . import mavlink
from .framing import frame

# Sent or answered every control step (docs/link.md), and the 1 Hz HEARTBEAT that may ride along.
STEP_MESSAGES = (mavlink.MAVLink_hil_gps_message, mavlink.MAVLink_hil_state_quaternion_message,
                 mavlink.MAVLink_set_position_target_local_ned_message,
                 mavlink.MAVLink_hil_sensor_message, mavlink.MAVLink_debug_float_array_message,
                 mavlink.MAVLink_hil_actuator_controls_message, mavlink.MAVLink_heartbeat_message)

MAGIC = mavlink.PROTOCOL_MARKER_V2
SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
HEADER_LEN = mavlink.HEADER_LEN_V2
SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
_crc16 = mavlink.mcrf4xx  # fastcrc's CRC-16/MCRF4XX, as pymavlink's x25crc uses it


def _crc(data) -> int:
    return _crc16(data) if _crc16 is not None else mavlink.x25crc(bytes(data)).crc


_SIGN_BLOCK = struct.Struct("<BQ")  # link id and the 48-bit timestamp: the first 7 bytes
_HEADER = struct.Struct("<BBBBBBBHB")
_NUL = b"\x00"
_Header = mavlink.MAVLink_header


class Packer:
    """One message type, packed as pymavlink packs it: the payload in wire order through the
    class's own Struct, MAVLink 2's trailing zero bytes dropped (one kept), header, CRC with the
    type's CRC extra, and pymavlink's signature block when ``mav.signing.sign_outgoing``."""

    def __init__(self, cls) -> None:
        self.cls = cls
        self.struct = cls.unpacker
        self.id_low, self.id_high = cls.id & 0xFFFF, cls.id >> 16
        self.crc_extra = bytes((cls.crc_extra,))
        # wire position -> (index among the *_encode arguments, array length or 0)
        wire = [(w, i, cls.array_lengths[w] if t != "char" else 0)
                for i, (w, t) in enumerate(zip(cls.orders, cls.fieldtypes))]
        self.plan = tuple((i, n) for _, i, n in sorted(wire))
        self.arrays = any(n for _, n in self.plan)
        self.scalars = itemgetter(*(i for i, _ in self.plan)) if not self.arrays else None
        # what a field left out takes: the class's defaults, for its last fields (extensions)
        self.n_fields = len(cls.fieldnames)
        self.defaults = cls.__init__.__defaults__ or ()
        self.n_required = self.n_fields - len(self.defaults)

    def _flat(self, fields: tuple) -> list | None:
        flat = []
        for i, n in self.plan:
            if n:
                seq = fields[i]
                if len(seq) != n:
                    return None
                flat += seq
            else:
                flat.append(fields[i])
        return flat

    def pack(self, mav, *fields) -> bytes:
        if len(fields) < self.n_fields and len(fields) >= self.n_required:
            fields += self.defaults[len(fields) - self.n_required:]
        if self.scalars is not None:
            payload = self.struct.pack(*self.scalars(fields))
        else:
            flat = self._flat(fields)
            if flat is None:  # pymavlink indexes arrays: let it decide what another length is
                return frame(self.cls(*fields), mav)
            payload = self.struct.pack(*flat)
        if payload[-1] == 0:
            payload = payload.rstrip(_NUL) or _NUL
        signing = mav.signing
        sign = signing.sign_outgoing
        seq = mav.seq
        buf = _HEADER.pack(MAGIC, len(payload), SIGNED if sign else 0, 0, seq, mav.srcSystem,
                           mav.srcComponent, self.id_low, self.id_high) + payload
        buf += _crc(buf[1:] + self.crc_extra).to_bytes(2, "little")
        if sign:
            buf += _SIGN_BLOCK.pack(signing.link_id, signing.timestamp)[:7]
            buf += hashlib.sha256(signing.secret_key + buf).digest()[:6]
            signing.timestamp += 1
        mav.seq = (seq + 1) % 256
        return buf


_PACKERS: dict = {}  # message class -> its Packer, or None for one with char fields


def pack_message(msg, mav) -> bytes:
    """``mavhil.framing.frame(msg, mav)``'s bytes, for a message object of pymavlink's, through
    its type's Packer (made once per type). A type with a char field goes through pymavlink: a
    message parsed from a frame holds that field as str, pymavlink's encoder as bytes. A
    StepMessage packs as pymavlink packs the message it parses from the same frame (a char
    field from the frame's bytes, as pymavlink keeps them)."""
    if isinstance(msg, StepMessage):
        return _READERS[msg.mavlink_id].repack(msg, mav)
    cls = type(msg)
    packer = _PACKERS.get(cls, False)
    if packer is False:
        packer = _PACKERS[cls] = None if "char" in cls.fieldtypes else Packer(cls)
    if packer is None:
        return frame(msg, mav)
    return packer.pack(mav, *[getattr(msg, name) for name in cls.fieldnames])


class StepMessage(tuple):
    """A message of ``STEP_MESSAGES`` parsed into its fields alone (``parse_buffer``'s
    ``records``): the values pymavlink's decode gives, in its field order (``fieldnames``), arrays
    as tuples, then the frame's bytes; each field read by its name (a class per type,
    ``_record_class``), and the frame by pymavlink's getters."""

    __slots__ = ()
    msgname = ""
    mavlink_id = -1  # the message id
    fieldnames: tuple = ()

    def get_type(self) -> str:
        return self.msgname

    def get_msgbuf(self) -> bytes:
        return self[-1]

    def get_seq(self) -> int:
        return self[-1][4]  # MAVLink 2 header: magic, len, incompat, compat, seq, sysid, compid

    def get_srcSystem(self) -> int:
        return self[-1][5]

    def get_srcComponent(self) -> int:
        return self[-1][6]

    def format_attr(self, field: str):
        """pymavlink's ``format_attr``: the field's value (an array as a list, as pymavlink's
        message holds it; a char field as its text)."""
        v = getattr(self, field)
        return list(v) if isinstance(v, tuple) else v

    def to_dict(self) -> dict:
        """pymavlink's ``to_dict``: ``mavpackettype`` and each field by ``format_attr``."""
        d = {"mavpackettype": self.msgname}
        for name in self.fieldnames:
            d[name] = self.format_attr(name)
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    def __repr__(self) -> str:
        fields = ", ".join(f"{n} : {v}" for n, v in zip(self.fieldnames, self))
        return f"{self.msgname} {{{fields}}}"


def _record_class(cls) -> type:
    """The StepMessage class of a pymavlink message class: one read-only property per field."""
    names = tuple(cls.fieldnames)
    if any(name in vars(StepMessage) for name in names):
        raise ValueError(f"{cls.msgname} has a field named as a StepMessage method")
    ns = {name: property(itemgetter(i), doc=f"{cls.msgname}.{name}")
          for i, name in enumerate(names)}
    return type(cls.msgname, (StepMessage,), {"__slots__": (), "msgname": cls.msgname,
                                              "mavlink_id": cls.id, "fieldnames": names, **ns})


class _Reader:
    """One message type, parsed as pymavlink's decode() does: its fields, the bytes it kept
    (_msgbuf, _payload, _crc), its header, and the attributes its class sets for every message
    (taken from one instance pymavlink built); or, as a ``StepMessage``, its fields and bytes."""

    def __init__(self, cls) -> None:
        self.cls = cls
        self.struct = cls.unpacker
        self.size = cls.unpacker.size
        self.crc_extra = bytes((cls.crc_extra,))
        self.names = tuple(cls.fieldnames)
        tips = [sum(cls.lengths[:o]) for o in range(len(cls.lengths))]
        # per field (in *_encode order): position in the unpacked tuple, array length or 0
        self.plan = tuple((tips[o], cls.lengths[o] if cls.lengths[o] > 1 else 0)
                          for o in cls.orders)
        self.chars = tuple(name for name, t in zip(cls.fieldnames, cls.fieldtypes)
                           if t == "char")
        self.scalars = (itemgetter(*(tip for tip, _ in self.plan))
                        if not any(n for _, n in self.plan) else None)
        # the fields of a StepMessage from the unpacked tuple, arrays as slices of it; a char
        # field's index among them, to decode as below
        items = [tip if not n else slice(tip, tip + n) for tip, n in self.plan]
        get = itemgetter(*items)
        self.values = get if len(items) > 1 else lambda t: (get(t),)
        self.char_at = tuple(i for i, t in enumerate(cls.fieldtypes) if t == "char")
        self.record = _record_class(cls)
        self.packer = Packer(cls)
        sample = cls(*(b"" if t == "char" else [0] * cls.array_lengths[w] if cls.array_lengths[w]
                       else 0 for w, t in zip(cls.orders, cls.fieldtypes)))
        per_frame = {"_header", "_payload", "_msgbuf", "_crc", "_signed", "_link_id"}
        self.common = {k: v for k, v in vars(sample).items()
                       if k.startswith("_") and k not in per_frame
                       and k not in {f"_{c}_raw" for c in self.chars}}
        self.zeros = tuple(bytes(self.size - n) for n in range(self.size + 1))  # by length

    def unpack(self, msgbuf: bytes | bytearray, mlen: int) -> tuple:
        if mlen == self.size:
            return self.struct.unpack_from(msgbuf, HEADER_LEN)
        # MAVLink 2 payloads lose their trailing zeros
        return self.struct.unpack(msgbuf[HEADER_LEN:HEADER_LEN + mlen] + self.zeros[mlen])

    def step_message(self, msgbuf: bytes, mlen: int) -> StepMessage:
        values = self.values(self.unpack(msgbuf, mlen))
        if self.char_at:
            values = list(values)
            for i in self.char_at:
                values[i] = _chars(values[i])[1]
            values = tuple(values)
        return tuple.__new__(self.record, values + (msgbuf,))

    def repack(self, record: StepMessage, mav) -> bytes:
        """The frame pymavlink packs of the message it parses from ``record``'s frame: its
        fields, a char field as the frame's bytes (what pymavlink's message keeps of it)."""
        fields = record[:-1]
        if self.char_at:
            msgbuf = record[-1]
            raw = self.unpack(msgbuf, msgbuf[1])
            fields = list(fields)
            for i in self.char_at:
                fields[i] = raw[self.plan[i][0]].rstrip(_NUL)
        return self.packer.pack(mav, *fields)

    def message(self, msgbuf: bytearray, mlen: int, flags: int, compat: int, seq: int, src: int,
                comp: int, sig_len: int, signed: bool):
        body = HEADER_LEN + mlen
        t = self.unpack(msgbuf, mlen)
        fields = self.common.copy()
        if self.scalars is not None:
            fields.update(zip(self.names, self.scalars(t)))
        else:
            for name, (tip, n) in zip(self.names, self.plan):
                fields[name] = t[tip] if not n else list(t[tip:tip + n])
        for c in self.chars:
            fields[f"_{c}_raw"], fields[c] = _chars(fields[c])
        fields["_signed"] = signed
        fields["_link_id"] = msgbuf[-13] if signed else None
        fields["_msgbuf"] = msgbuf
        fields["_payload"] = msgbuf[6:-(2 + sig_len)]  # pymavlink's slice, kept as it is
        fields["_crc"] = msgbuf[body] | msgbuf[body + 1] << 8
        fields["_header"] = _Header(self.cls.id, flags, compat, mlen, seq, src, comp)
        msg = self.cls.__new__(self.cls)
        msg.__dict__ = fields
        return msg


def _chars(raw: bytes) -> tuple[bytes, str]:
    """A char[N] field's bytes as pymavlink's decode and its class's __init__ leave them: the raw
    bytes without trailing NULs, and the text up to the first NUL."""
    raw = raw.rstrip(_NUL)
    return raw, raw.split(_NUL, 1)[0].decode("ascii", errors="replace")


_READERS = {cls.id: _Reader(cls) for cls in STEP_MESSAGES}


def parse_buffer(mav, data: bytes, records: bool = False) -> list | None:
    """``mav.parse_buffer(data)``: the same messages (None for none), the same exception, and the
    same state of ``mav`` after it; with ``records``, the messages of the fast path as
    StepMessages."""
    if mav.buf or mav.callback is not None or mavlink.MAVLINK_IGNORE_CRC:
        return mav.parse_buffer(data)
    if not data:  # all pymavlink's parser does with nothing: forget an earlier bad prefix
        mav.have_prefix_error = False
        return None
    out = []
    i, n = 0, len(data)
    signing = mav.signing
    header = _HEADER.unpack_from
    while n - i >= HEADER_LEN + 2 and data[i] == MAGIC:
        _, mlen, flags, compat, seq, src, comp, id_low, id_high = header(data, i)
        reader = _READERS.get(id_high << 16 | id_low)
        if reader is None or flags & ~SIGNED or mlen > reader.size:
            break
        signed = flags & SIGNED
        sig_len = SIGNATURE_LEN if signed else 0
        body = i + HEADER_LEN + mlen
        end = body + 2 + sig_len
        if end > n or (_crc(data[i + 1:body] + reader.crc_extra)
                       != data[body] | data[body + 1] << 8):
            break
        if (signing.secret_key is None) == bool(signed):  # signed without a key, or unsigned
            break  # with one
        # pymavlink keeps a bytearray; a StepMessage keeps the bytes as they came
        msgbuf = data[i:end] if records else bytearray(data[i:end])
        sig_ok = False
        if signed:
            signing.sig_count += 1
            sig_ok = mav.check_signature(msgbuf, src, comp)
            if sig_ok:
                signing.goodsig_count += 1
            elif not _accepted_unsigned(mav, reader.cls.id):
                if not mav.robust_parsing:  # raised, the rest left unread, as pymavlink does
                    _parsed(mav, n, len(out))
                    mav.buf = bytearray(data[end:])
                    raise mavlink.MAVError("Invalid signature")
                mav.total_receive_errors += 1
                out.append(mavlink.MAVLink_bad_data(bytearray(msgbuf), "Invalid signature"))
                i = end
                continue
        out.append(reader.step_message(msgbuf, mlen) if records else
                   reader.message(msgbuf, mlen, flags, compat, seq, src, comp, sig_len, sig_ok))
        i = end
    _parsed(mav, i, len(out))
    if i == n:
        return out or None
    rest = mav.parse_buffer(data[i:] if i else data)
    return out + rest if rest else out or None


def _parsed(mav, n_bytes: int, n_messages: int) -> None:
    """The counters and parser state pymavlink leaves after whole frames (none if no byte)."""
    if n_bytes:
        mav.total_bytes_received += n_bytes
        mav.total_packets_received += n_messages
        mav.expected_length = HEADER_LEN + 2
        mav.have_prefix_error = False


def _accepted_unsigned(mav, msgid: int) -> bool:
    """pymavlink's decode after check_signature refused a signature: the message is taken as
    unsigned if allow_unsigned_callback says so, else refused; counted either way."""
    signing = mav.signing
    signing.badsig_count += 1
    callback = signing.allow_unsigned_callback
    if callback is None:
        return False
    if callback(mav, msgid):
        signing.unsigned_count += 1
        return True
    signing.reject_count += 1
    return False
