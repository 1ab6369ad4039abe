"""mavhil.codec against pymavlink, its oracle: every frame it packs is the one pymavlink packs with
the same MAVLink object (or both refuse the values alike), and every buffer it parses, in whatever
pieces, gives pymavlink's messages (field by field, NaN bit patterns included, header, CRC,
signature flags, the bytes kept) and leaves the receiver in pymavlink's state: receive buffer,
counters, signing counters and stream timestamps."""

import math
import os
import struct
from functools import partial

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavhil import codec, mavlink
from mavhil.framing import drop_partial, frame, refusal
from mavhil.signing import enable

EXAMPLES = int(os.environ.get("PIL_FUZZ_EXAMPLES", "150"))  # benchmarks/fuzz_link.py: many more
SETTINGS = settings(max_examples=EXAMPLES, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
KEY, OTHER_KEY = bytes(range(32)), bytes(range(1, 33))
F32_MAX = struct.unpack("<f", b"\xff\xff\x7f\x7f")[0]
INT_RANGE = {"uint8_t": (0, 2**8 - 1), "int8_t": (-2**7, 2**7 - 1),
             "uint16_t": (0, 2**16 - 1), "int16_t": (-2**15, 2**15 - 1),
             "uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1),
             "uint64_t": (0, 2**64 - 1), "int64_t": (-2**63, 2**63 - 1)}


def norm(v):
    """A value as comparable data: floats by their bit pattern (NaN equal to itself), pymavlink's
    header by its fields, bytes and bytearray kept apart."""
    if isinstance(v, float):
        return ("float", struct.pack("<d", v))
    if isinstance(v, (list, tuple)):
        return (type(v).__name__, tuple(norm(x) for x in v))
    if isinstance(v, mavlink.MAVLink_header):
        return ("header", tuple(sorted(vars(v).items())))
    if isinstance(v, (bytes, bytearray)):
        return (type(v).__name__, bytes(v))
    return v


def message(m) -> dict:
    return {"class": type(m).__name__} | {k: norm(v) for k, v in vars(m).items()}


def state(mav) -> dict:
    """What parsing may change in a MAVLink object (its Structs and callables left out). Of the
    receive buffer, the bytes not yet parsed: pymavlink reads nothing before ``buf_index``."""
    out = {k: norm(v) for k, v in vars(mav).items()
           if k not in ("signing", "startup_time", "buf", "buf_index") and not callable(v)
           and not isinstance(v, struct.Struct)}
    out["unread"] = bytes(mav.buf[mav.buf_index:])
    return out | {f"signing.{k}": norm(v) if not isinstance(v, dict) else dict(v)
                  for k, v in vars(mav.signing).items() if not callable(v)}


# -- field values ------------------------------------------------------------------------------
def floats(wide: bool):
    """Any float32 (NaN, infinities, -0.0, subnormals, the extremes), and with ``wide`` any
    float64, which pymavlink refuses past float32's range."""
    edges = st.sampled_from([0.0, -0.0, math.nan, math.inf, -math.inf, F32_MAX, -F32_MAX,
                             1e-45, 1.2e-38])
    return st.one_of(edges, st.floats(width=32), st.floats() if wide else st.floats(width=32))


def ints(ftype: str, wide: bool):
    lo, hi = INT_RANGE[ftype]
    if wide:
        lo, hi = lo - 2, hi + 2
    return st.one_of(st.sampled_from([0, 0, INT_RANGE[ftype][0], INT_RANGE[ftype][1]]),
                     st.integers(lo, hi))


def field(cls, i: int, wide: bool):
    ftype, n = cls.fieldtypes[i], cls.array_lengths[cls.orders[i]]
    if ftype == "char":
        return st.one_of(st.just(b""), st.binary(max_size=n + 2))  # struct cuts past n
    one = floats(wide) if ftype in ("float", "double") else ints(ftype, wide)
    zeros = st.just(0.0 if ftype in ("float", "double") else 0)
    one = st.one_of(zeros, one)  # zeros often: MAVLink 2 drops a payload's trailing zero bytes
    return st.lists(one, min_size=n, max_size=n) if n else one


def fields(cls, wide: bool = False):
    return st.tuples(*(field(cls, i, wide) for i in range(len(cls.fieldnames))))


def any_fields(wide: bool = False):
    return st.one_of(*(st.tuples(st.just(cls), fields(cls, wide)) for cls in codec.STEP_MESSAGES))


def sender(sysid: int = 1, compid: int = 1, seq: int = 0, key: bytes | None = None,
           timestamp: int = 0):
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.seq = seq
    if key is not None:
        enable(mav, key)
        mav.signing.timestamp = timestamp
    return mav


def outcome(pack):
    """The bytes packed, or the exception raised (type and text)."""
    try:
        return pack()
    except Exception as err:  # the refusal itself is what is compared
        return (type(err).__name__, str(err))


# -- packing -----------------------------------------------------------------------------------
@SETTINGS
@given(any_fields(wide=True), st.integers(0, 255), st.integers(0, 255), st.integers(0, 255),
       st.sampled_from([None, KEY]), st.integers(0, 2**48 - 2), st.integers(1, 3))
def test_packed_frames_are_pymavlinks(spec, sysid, compid, seq, key, timestamp, times):
    """Every field value (NaN, infinities, extremes, values out of the field's range, trailing
    zeros) gives pymavlink's frame, or the refusal pymavlink gives, and the same sequence number
    and signing timestamp afterwards."""
    cls, values = spec
    ours, theirs = (sender(sysid, compid, seq, key, timestamp) for _ in range(2))
    packer = codec.Packer(cls)
    for _ in range(times):
        got = outcome(lambda: packer.pack(ours, *values))
        want = outcome(lambda: frame(cls(*values), theirs))
        assert got == want
        assert state(ours) == state(theirs)


def test_trailing_zeros_are_dropped_as_pymavlink_drops_them():
    """The cases of MAVLink 2's truncation by hand: all-zero payloads keep one byte, -0.0 is not
    zero bytes, a zero in the middle stays."""
    cls = mavlink.MAVLink_hil_sensor_message
    for values in ([0] + [0.0] * 13 + [0, 0], [0] + [0.0] * 12 + [-0.0, 0, 0],
                   [1] + [0.0] * 13 + [0, 0], [0] + [0.0] * 13 + [0, 7]):
        got = codec.Packer(cls).pack(sender(), *values)
        assert got == frame(cls(*values), sender())
        payload = got[10:-2]
        assert got[1] == len(payload) and (payload[-1] != 0 or len(payload) == 1)


@pytest.mark.parametrize("length", [3, 5])
def test_an_array_of_another_length_is_what_pymavlink_makes_of_it(length):
    cls = mavlink.MAVLink_hil_state_quaternion_message
    values = [1, [0.5] * length] + [0.0] * 3 + [0] * 11
    assert (outcome(lambda: codec.Packer(cls).pack(sender(), *values))
            == outcome(lambda: frame(cls(*values), sender())))


# every message the vehicle streams (pil_bench.vehicle), and two with char fields (pymavlink's)
STREAMED = tuple(getattr(mavlink, f"MAVLink_{name.lower()}_message") for name in (
    "HEARTBEAT", "SYS_STATUS", "EXTENDED_SYS_STATE", "ATTITUDE", "LOCAL_POSITION_NED",
    "GLOBAL_POSITION_INT", "GPS_RAW_INT", "VFR_HUD", "POSITION_TARGET_LOCAL_NED",
    "HOME_POSITION", "MISSION_CURRENT", "STATUSTEXT", "PARAM_VALUE"))


@SETTINGS
@given(st.one_of(*(st.tuples(st.just(cls), fields(cls, wide=True)) for cls in STREAMED)),
       st.integers(0, 255), st.sampled_from([None, KEY]), st.integers(1, 3))
def test_a_message_object_packs_as_pymavlink_packs_it(spec, seq, key, times):
    """pack_message: a message object of any of these types, extension fields and all, gives
    pymavlink's frame (or its refusal) and leaves the sender as pymavlink's leaves it."""
    cls, values = spec
    ours, theirs = sender(seq=seq, key=key), sender(seq=seq, key=key)
    for _ in range(times):
        got = outcome(lambda: codec.pack_message(cls(*values), ours))
        want = outcome(lambda: frame(cls(*values), theirs))
        assert got == want
        assert state(ours) == state(theirs)


@SETTINGS
@given(st.one_of(*(st.tuples(st.just(cls), fields(cls, wide=True)) for cls in STREAMED
                   if cls.__init__.__defaults__)),
       st.integers(0, 6), st.integers(0, 255), st.sampled_from([None, KEY]))
def test_extension_fields_left_out_pack_as_pymavlinks_defaults(spec, left_out, seq, key):
    """Packer given only the first fields of a type with defaulted (extension) fields: the frame
    pymavlink's constructor makes of the same arguments, its defaults filling the rest."""
    cls, values = spec
    values = values[:len(values) - min(left_out, len(cls.__init__.__defaults__))]
    ours, theirs = sender(seq=seq, key=key), sender(seq=seq, key=key)
    got = outcome(lambda: codec.Packer(cls).pack(ours, *values))
    want = outcome(lambda: frame(cls(*values), theirs))
    assert got == want
    assert state(ours) == state(theirs)


# -- parsing -----------------------------------------------------------------------------------
STEP_FIELDS = any_fields()
OTHERS = [  # outside the fast path: they go through pymavlink
    lambda mav: mav.param_value_encode(b"FCS_GAIN", 1.5, 9, 12, 3),
    lambda mav: mav.statustext_encode(6, b"pil-fw fcs1 default python"),
    lambda mav: mav.set_gps_global_origin_encode(1, 473977420, 85455940, 488000, 0),
]


@st.composite
def traffic(draw, rx_timestamp: int):
    """Bytes both sides may meet: frames of the step's messages from a few senders, signed with
    the key, another key or not at all, with timestamps around the receiver's, MAVLink 1 frames,
    frames of other messages, the same frame twice (a replay), garbage; then a few bytes
    flipped."""
    out = []
    senders = {}
    for _ in range(draw(st.integers(1, 8))):
        kind = draw(st.sampled_from(["step"] * 6 + ["other", "mavlink1", "garbage", "again"]))
        if kind == "garbage":
            out.append(draw(st.binary(min_size=1, max_size=40)))
            continue
        if kind == "again" and out:
            out.append(draw(st.sampled_from(out)))
            continue
        who = draw(st.tuples(st.sampled_from([1, 250]), st.sampled_from([1, 2]),
                             st.sampled_from([None, KEY, OTHER_KEY])))
        if who not in senders:
            lag = draw(st.sampled_from([0, 1000, -10**7, 10**5]))
            senders[who] = sender(who[0], who[1], draw(st.integers(0, 255)), who[2],
                                  max(0, rx_timestamp + lag))
        mav = senders[who]
        if kind == "other":
            out.append(frame(draw(st.sampled_from(OTHERS))(mav), mav))
            continue
        cls, values = draw(STEP_FIELDS)
        if kind == "mavlink1" and cls.id < 256:  # MAVLink 1 has one byte of message id
            out.append(cls(*values).pack(mav, force_mavlink1=True))
        else:
            out.append(frame(cls(*values), mav))
    data = bytearray(b"".join(out))
    for pos, xor in draw(st.lists(st.tuples(st.integers(0, 10**4), st.integers(1, 255)),
                                  max_size=3)):
        data[pos % len(data)] ^= xor
    cuts = sorted(draw(st.lists(st.integers(0, len(data)), max_size=4)))
    pieces = [bytes(data[a:b]) for a, b in zip([0] + cuts, cuts + [len(data)])]
    return pieces


def _accept_unsigned(_mav, _msgid):
    return True


RECEIVERS = {
    "no key": lambda mav: None,
    "the bench's signing": lambda mav: enable(mav, KEY),
    "pymavlink signing, unsigned refused without a callback":
        lambda mav: setattr(mav.signing, "secret_key", KEY),
    "pymavlink signing, unsigned accepted":
        lambda mav: (setattr(mav.signing, "secret_key", KEY),
                     setattr(mav.signing, "allow_unsigned_callback", _accept_unsigned)),
}


def receiver(how: str, robust: bool, timestamp: int):
    mav = mavlink.MAVLink(None, srcSystem=250, srcComponent=1)
    mav.robust_parsing = robust
    RECEIVERS[how](mav)
    mav.signing.timestamp = timestamp
    return mav


def as_read(m) -> dict:
    """What the step's readers take from a message: its type, ids, sequence number and frame
    bytes by pymavlink's getters, and each field by its name (arrays as tuples)."""
    return {"type": m.get_type(), "ids": (m.get_srcSystem(), m.get_srcComponent()),
            "seq": m.get_seq(), "msgbuf": bytes(m.get_msgbuf())} | {
        name: norm(tuple(v) if isinstance(v, list) else v)
        for name in m.fieldnames for v in [getattr(m, name)]}


def parsed(parse, *args, **kwargs):
    try:
        msgs = parse(*args, **kwargs)
    except Exception as err:
        return (type(err).__name__, str(err))
    return None if msgs is None else msgs


def same_messages(got, want) -> bool:
    """``got`` (codec.parse_buffer's, perhaps as StepMessages) is ``want`` (pymavlink's): message
    for message, a StepMessage as it is read, any other in every attribute."""
    if not isinstance(got, list) or not isinstance(want, list):
        return got == want
    return len(got) == len(want) and all(
        as_read(a) == as_read(b) and refusal(a) == refusal(b)  # the step's readers ask both
        if isinstance(a, codec.StepMessage) else message(a) == message(b)
        for a, b in zip(got, want))


@SETTINGS
@given(st.data(), st.sampled_from(sorted(RECEIVERS)), st.booleans(), st.booleans(),
       st.booleans())
def test_parsed_messages_and_receiver_state_are_pymavlinks(data, how, robust, quiet, records):
    """Whole, split and concatenated frames, corrupted bytes, signed, wrongly signed, replayed
    and unsigned frames, MAVLink 1, other messages and garbage, fed in pieces: after every piece
    the same messages (or the same exception), pymavlink's objects or with ``records`` the fast
    path's as StepMessages, and the same receiver state; with ``quiet`` a half-read frame is
    dropped between pieces, as both ends do when the line goes quiet."""
    timestamp = 10**12
    ours, theirs = (receiver(how, robust, timestamp) for _ in range(2))
    for piece in data.draw(traffic(timestamp)):
        got = parsed(codec.parse_buffer, ours, piece, records=records)
        assert same_messages(got, parsed(theirs.parse_buffer, piece))
        if not records:
            assert not any(isinstance(m, codec.StepMessage) for m in got or ())
        assert state(ours) == state(theirs)
        if quiet:
            assert drop_partial(ours) == drop_partial(theirs)


class NoSlowPath(mavlink.MAVLink):
    def parse_buffer(self, s):
        raise AssertionError("pymavlink's parser was asked")


@settings(max_examples=max(40, EXAMPLES // 4), deadline=None)
@given(st.lists(STEP_FIELDS, min_size=1, max_size=6), st.sampled_from([None, KEY]))
def test_whole_frames_of_the_step_never_reach_pymavlinks_parser(specs, key):
    """The fast path is the path: a write of the step's messages, signed or not, is parsed
    without pymavlink's parser (whose answers the test above compares)."""
    rx = NoSlowPath(None)
    rx.robust_parsing = True
    if key is not None:
        enable(rx, key)
    mav = sender(key=key, timestamp=rx.signing.timestamp)
    data = b"".join(frame(cls(*values), mav) for cls, values in specs)
    msgs = codec.parse_buffer(rx, data)
    assert [m.get_type() for m in msgs] == [cls.msgname for cls, _ in specs]
    assert all(m.get_signed() == (key is not None) for m in msgs)
    again = NoSlowPath(None)
    again.robust_parsing = True
    if key is not None:
        enable(again, key)
    records = codec.parse_buffer(again, data, records=True)
    assert all(isinstance(m, codec.StepMessage) for m in records)
    assert [as_read(m) for m in records] == [as_read(m) for m in msgs]


@settings(max_examples=max(40, EXAMPLES // 4), deadline=None)
@given(st.lists(STEP_FIELDS, min_size=1, max_size=6), st.sampled_from([None, KEY]),
       st.integers(0, 255), st.sampled_from([None, OTHER_KEY]))
def test_a_step_message_packs_and_converts_as_pymavlinks(specs, key, seq, out_key):
    """pack_message, to_dict, to_json and format_attr of a StepMessage give what they give of
    pymavlink's message parsed from the same frame: a char field's bytes after its first NUL
    and bytes outside ASCII included, the packing sender left in pymavlink's state."""
    rx_ours, rx_theirs = mavlink.MAVLink(None), mavlink.MAVLink(None)
    if key is not None:
        enable(rx_ours, key)
        enable(rx_theirs, key)
    tx = sender(key=key, timestamp=rx_ours.signing.timestamp)
    data = b"".join(frame(cls(*values), tx) for cls, values in specs)
    records = codec.parse_buffer(rx_ours, data, records=True)
    msgs = rx_theirs.parse_buffer(data)
    assert len(records) == len(msgs) == len(specs)
    for record, msg in zip(records, msgs):
        assert isinstance(record, codec.StepMessage)
        assert {k: norm(v) for k, v in record.to_dict().items()} == {
            k: norm(v) for k, v in msg.to_dict().items()}
        assert record.to_json() == msg.to_json()
        assert all(norm(record.format_attr(n)) == norm(msg.format_attr(n))
                   for n in msg.fieldnames)
        ours, theirs = sender(seq=seq, key=out_key), sender(seq=seq, key=out_key)
        assert outcome(partial(codec.pack_message, record, ours)) == outcome(
            partial(frame, msg, theirs))
        assert state(ours) == state(theirs)


def test_a_step_message_reads_as_pymavlinks_by_hand():
    """One HIL_STATE_QUATERNION and one DEBUG_FLOAT_ARRAY as StepMessages, their values written
    out: an array as a tuple, a char field as its text up to the first NUL, the ids and the
    sequence number from the header."""
    mav = sender(sysid=7, compid=9, seq=41)
    data = (frame(mavlink.MAVLink_hil_state_quaternion_message(
                5, [1.0, 0.0, 0.0, 0.5], 0.25, 0, 0, 1, 2, 3, 4, 5, 6, 100, 200, 0, 0, 0), mav)
            + frame(mavlink.MAVLink_debug_float_array_message(9, b"fcs4\x00x", 2, [0.5] * 58),
                    mav))
    quat, array = codec.parse_buffer(mavlink.MAVLink(None), data, records=True)
    assert quat.attitude_quaternion == (1.0, 0.0, 0.0, 0.5) and quat.rollspeed == 0.25
    assert (quat.vx, quat.ind_airspeed, quat.true_airspeed) == (4, 100, 200)
    assert (quat.get_srcSystem(), quat.get_srcComponent(), quat.get_seq()) == (7, 9, 41)
    assert quat.get_type() == "HIL_STATE_QUATERNION" and array.get_seq() == 42
    assert (array.time_usec, array.name, array.array_id, array.data) == (9, "fcs4", 2,
                                                                         (0.5,) * 58)
    assert bytes(array.get_msgbuf()) == data[len(data) - len(array.get_msgbuf()):]
