"""Fuzzing the receive path on both sides: the host's HostSession._read / wait_answer /
exchange_lockstep and the autopilot's Endpoint.receive, fed random bytes and mutated valid
frames. No exception escapes; nothing that fails pymavlink's checks moves any state; afterwards a
valid step still gets the right answer.

Examples per test: PIL_FUZZ_EXAMPLES (default 200); a long run is
``python benchmarks/fuzz_link.py --examples 100000``.
"""

import copy
import os
import struct

from fake_autopilot import endpoint
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from pil_bench.hil import HostEncoder, parser
from pil_bench.link.base import Link
from pil_bench.sensors import HOME, Sensors
from pil_bench.session import HostSession

EXAMPLES = int(os.environ.get("PIL_FUZZ_EXAMPLES", "200"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 200,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

T = 1_240_000  # time_usec of the step the checks fly after the fuzz
CONTROLS = [0.1 * i for i in range(16)]
F32 = struct.unpack("<16f", struct.pack("<16f", *CONTROLS))  # as they travel


class NoRecorder:
    def tlog(self, frames, stamp_us=None):
        pass


class ScriptedLink(Link):
    """Hands the session what the test queued; answers every send with ``answer``."""
    name = "scripted"

    def __init__(self) -> None:
        self.queue: list[bytes] = []
        self.answer = b""

    def send(self, data):
        if self.answer:
            self.queue.append(self.answer)

    def recv(self, timeout):
        out = b"".join(self.queue)
        self.queue.clear()
        return out


def _answer(t=T) -> bytes:
    fw = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    return (fw.debug_float_array_encode(t, b"fcs1", 0, [0.5] * 58).pack(fw)
            + fw.hil_actuator_controls_encode(t, CONTROLS, 128, 1).pack(fw))


SENSORS = Sensors({"gyro": {"enabled": False, "bias": [0, 0, 0], "sigma": 0.0},
                   "position": {"enabled": False, "distribution": "normal", "sigma": [0, 0, 0]},
                   "velocity": {"enabled": False, "sigma": [0, 0, 0]}}, 0)


def _host_step(enc, t=T, z=-1.0) -> list[bytes]:
    """The four frames of one step of a vehicle at rest at height -z, through ``enc``."""
    state = [0.0, 0.0, z] + [0.0] * 13
    m = SENSORS.measure(state, (0.0, 0.0, -9.81), 9.81)
    return enc.step(t, m, [0.0, 0.0, -1.0], [0.0] * 3, [0.0] * 3, 0.0, 0.0)


def _frames():
    """Valid frames either side may meet: the autopilot's answer, the host's four."""
    return [_answer()] + _host_step(HostEncoder(), z=-2.0)


def _mutate(frame: bytes, changes) -> bytes:
    buf = bytearray(frame)
    for pos, xor in changes:
        buf[pos % len(buf)] ^= xor
    return bytes(buf)


def _accepted(data: bytes) -> list:
    """What a fresh pymavlink parser makes of ``data``: the well-formed known messages."""
    return [m for m in parser().parse_buffer(data) or ()
            if m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN_")]


edits = st.lists(st.tuples(st.integers(0, 400), st.integers(1, 255)), min_size=1, max_size=4)


# -- host --------------------------------------------------------------------------------------
def _session():
    link = ScriptedLink()
    return HostSession(link, NoRecorder(), answer_timeout=0.005, retries=1), link


def _host_checks(session: HostSession, link: ScriptedLink, fuzz: bytes) -> None:
    link.queue.append(fuzz)
    heard = session._read(0.0)  # never raises
    assert len(heard) <= len(_accepted(fuzz))
    for msg in heard:  # whatever is heard is the autopilot's, and well formed
        assert (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 1)
    # A valid step still gets the right answer: at worst a half-read garbage frame swallows the
    # first answer, the step is re-sent once and that frame is dropped.
    link.answer = _answer()
    retries = session.retries_used
    ans, _ = session.exchange_lockstep(T, [b"step"])
    assert ans.controls == F32 and ans.mode == 128
    assert ans.internals in ([0.5] * 58, [])  # the optional internals may be what was swallowed
    assert session.retries_used - retries <= 1


@FUZZ
@given(st.binary(max_size=2048))
def test_host_survives_random_bytes(fuzz):
    session, link = _session()
    _host_checks(session, link, fuzz)


@FUZZ
@given(st.sampled_from(range(5)), edits, st.binary(max_size=64), st.binary(max_size=64))
def test_host_survives_mutated_frames(which, changes, before, after):
    session, link = _session()
    _host_checks(session, link, before + _mutate(_frames()[which], changes) + after)


# -- autopilot ---------------------------------------------------------------------------------
def _flown_endpoint():
    """An autopilot after the handshake and one step, and the host encoder that talked to it."""
    ep = endpoint()
    enc = HostEncoder()
    ep.receive(enc.heartbeat() + enc.origin(*HOME))
    assert ep.receive(b"".join(_host_step(enc, T - 40_000)))
    return ep, enc


def _snapshot(ep):
    e = ep.estimator
    slots = [getattr(r, n) for r in (e.est, e.sp) for n in r.__slots__]
    return copy.deepcopy((slots, e.lat0, e.lon0, e.alt0, e.has_origin,
                          e.has_gps, e.has_attitude, e.has_target, ep.steps, ep.peer,
                          ep.last_usec, list(ep.motors), ep.last_answer))


def _endpoint_checks(ep, enc, fuzz: bytes) -> None:
    before = _snapshot(ep)
    ep.receive(fuzz)  # never raises
    if not _accepted(fuzz):
        assert _snapshot(ep) == before  # neither the estimator nor the controller moved
        # and the next valid step gets the answer an autopilot that saw no fuzz gives
        twin, twin_enc = _flown_endpoint()
        ep.line_quiet()  # pil-fw does this after 10 ms without a byte
        assert ep.receive(b"".join(_host_step(enc))) == \
            twin.receive(b"".join(_host_step(twin_enc)))


@FUZZ
@given(st.binary(max_size=2048))
def test_endpoint_survives_random_bytes(fuzz):
    ep, enc = _flown_endpoint()
    _endpoint_checks(ep, enc, fuzz)


@FUZZ
@given(st.sampled_from(range(1, 5)), edits)
def test_endpoint_is_not_moved_by_frames_that_fail_the_crc(which, changes):
    ep, enc = _flown_endpoint()
    # the host's HIL_GPS, HIL_STATE_QUATERNION, target and HIL_SENSOR of another state (z=2 m)
    _endpoint_checks(ep, enc, _mutate(_frames()[which], changes))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-50.0, 50.0), min_size=24, max_size=24), st.integers(0, 2**40))
def test_the_host_s_step_frames_are_the_bytes_of_freshly_encoded_ones(x, t):
    """HostEncoder packs each step's fields through the codec's Packers; its frames must equal,
    byte for byte, those of pymavlink's *_encode with every field given (a field left out or
    packed in another place would not), sequence numbers included."""
    from types import SimpleNamespace

    from mavhil.contract import FIELDS_ALL, FW_COMPID, FW_SYSID, TARGET_TYPEMASK
    from mavhil.framing import frame
    from pil_bench.hil import _cm, _mg

    m = SimpleNamespace(geodetic=(47.3 + x[0] * 1e-3, 8.5 + x[1] * 1e-3, 488.0 + x[2]),
                        velocity=tuple(x[3:6]), quaternion=(0.5, 0.5, -0.5, 0.5),
                        gyro_true=tuple(x[6:9]), accel=tuple(x[9:12]), gyro=tuple(x[12:15]),
                        mag=tuple(v * 0.01 for v in x[15:18]), pressure_hpa=950.0 + x[18],
                        pressure_alt=488.0 + x[19], temperature=15.0 + x[20])
    ref = (x[21], x[22], -abs(x[23])), (x[22], x[23], x[21]), (x[23], x[21], x[22])
    enc = HostEncoder()
    for _ in range(2):  # the second step refills objects the first one filled
        got = enc.step(t, m, *ref, x[0] * 0.01, x[1] * 0.01)
    mav = mavlink.MAVLink(None, srcSystem=enc.mav.srcSystem, srcComponent=enc.mav.srcComponent)
    mav.seq = 4  # the second step's frames carry sequence numbers 4..7
    lat, lon, alt = (int(round(m.geodetic[0] * 1e7)), int(round(m.geodetic[1] * 1e7)),
                     int(round(m.geodetic[2] * 1000)))
    v, w, a, g, b = m.velocity, m.gyro_true, m.accel, m.gyro, m.mag
    want = [frame(msg, mav) for msg in (
        mav.hil_gps_encode(t, 3, lat, lon, alt, 100, 100,
                           int(round((v[0] * v[0] + v[1] * v[1]) ** 0.5 * 100)),
                           _cm(v[0]), _cm(v[1]), _cm(v[2]), 65535, 12),
        mav.hil_state_quaternion_encode(t, m.quaternion, w[0], w[1], w[2], lat, lon, alt,
                                        _cm(v[0]), _cm(v[1]), _cm(v[2]), 0, 0, _mg(a[0]),
                                        _mg(a[1]), _mg(a[2])),
        mav.set_position_target_local_ned_encode(
            (t // 1000) & 0xFFFFFFFF, FW_SYSID, FW_COMPID, mavlink.MAV_FRAME_LOCAL_NED,
            TARGET_TYPEMASK, *ref[0], *ref[1], *ref[2], x[0] * 0.01, x[1] * 0.01),
        mav.hil_sensor_encode(t, a[0], a[1], a[2], g[0], g[1], g[2], b[0], b[1], b[2],
                              m.pressure_hpa, 0.0, m.pressure_alt, m.temperature, FIELDS_ALL,
                              0),
    )]
    assert got == want


def test_every_frame_carries_the_next_sequence_number():
    """As pymavlink's send() does: host and autopilot each number their frames 0, 1, 2, ...
    (mod 256), so a receiver counting gaps (PX4, QGroundControl) sees none."""
    enc, fw = HostEncoder(), endpoint()
    rx = parser()
    seqs_host, seqs_fw = [], []
    fw_rx = mavlink.MAVLink(None)
    fw_rx.robust_parsing = True
    data = enc.heartbeat() + enc.origin(*HOME)
    seqs_host += [m.get_seq() for m in rx.parse_buffer(data)]
    seqs_fw += [m.get_seq() for m in fw_rx.parse_buffer(fw.receive(data))]
    for k in range(70):
        frames = _host_step(enc, t=T + 40_000 * k)
        seqs_host += [m.get_seq() for m in rx.parse_buffer(b"".join(frames))]
        seqs_fw += [m.get_seq() for m in fw_rx.parse_buffer(fw.receive(b"".join(frames)))]
    assert seqs_host == [i % 256 for i in range(len(seqs_host))] and len(seqs_host) == 282
    assert seqs_fw == [i % 256 for i in range(len(seqs_fw))] and len(seqs_fw) > 70
