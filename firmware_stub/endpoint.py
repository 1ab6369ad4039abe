"""The autopilot's MAVLink endpoint: bytes in, bytes out.

It parses what the simulator sends (pymavlink, MAVLink 2), feeds the estimator, and on each
HIL_SENSOR runs the flight control system and the mixer and answers HIL_ACTUATOR_CONTROLS with
the echoed time_usec (plus DEBUG_FLOAT_ARRAY with the controller's internals). Transport-free:
the same object serves in-process, UDP and serial. The contract it keeps is mavhil's.

Parameters (mavhil.params): PARAM_REQUEST_LIST is answered with the identity STATUSTEXT and one
PARAM_VALUE per parameter of the controller flown, then FW_FCS_ID and FW_RATE_HZ;
PARAM_REQUEST_READ with the one asked for, by index or by name; PARAM_SET, before the first
HIL_SENSOR only, rebuilds the controller with the new value and answers the value now held (the
old one when refused: unknown value, read-only, or in flight).

Robust to a faulty link: a HIL_SENSOR for the step already answered (the simulator re-sent it
because the answer was lost, or the link duplicated it) is answered again from the cached answer,
without running the controller twice; a HIL_SENSOR, HIL_GPS or HIL_STATE_QUATERNION older than
that step (reordered) is dropped. After the handshake (the first HEARTBEAT that is not a ground
station's: mavhil.contract.may_be_simulator) only the simulator's system and component id are
heard. With a signing key, only messages signed with it are.
Every refusal is counted in ``rejected`` by reason.
"""

from __future__ import annotations

from mavhil import mavlink
from mavhil.codec import Packer, parse_buffer
from mavhil.contract import (
    ARMED_MODE,
    DEBUG_ARRAY_LEN,
    DEBUG_NAME_LEN,
    FW_COMPID,
    FW_SYSID,
    HIL_MODE,
    LOCKED_TEXT,
    LOCKSTEP,
    NO_SIGNAL,
    may_be_simulator,
)
from mavhil.framing import drop_partial, frame, refusal, repack
from mavhil.params import PARAM_TYPE, char_field, identity_text, param_list
from mavhil.signing import enable
from mavhil.sources import RefusedSources, frame_ids

from .airframe import Airframe
from .estimator import Estimator
from .fcs import lookup, names
from .mixer import Mixer
from .signals import Wrench

IMPL = "python"  # this autopilot, in the identity STATUSTEXT
DEBUG_ARRAY = Packer(mavlink.MAVLink_debug_float_array_message)
ACTUATOR_CONTROLS = Packer(mavlink.MAVLink_hil_actuator_controls_message)


class Endpoint:
    impl = IMPL

    def __init__(self, airframe: Airframe, controller: str, dt: float,
                 param_set: str | None = None, overrides: dict | None = None,
                 internals: bool = True, signing_key: bytes | None = None,
                 signing_stamps=None) -> None:
        self.airframe, self.dt, self.controller = airframe, dt, controller
        self.overrides = dict(overrides or {})
        self.fcs = lookup(controller)(airframe, dt, param_set, self.overrides)
        self.fcs_id = names().index(controller)
        self.mixer = Mixer(airframe)
        self.estimator = Estimator()
        self.wrench = Wrench()
        self.motors = [0.0, 0.0, 0.0, 0.0]
        self.controls = [0.0] * 16
        self.internals = [0.0] * len(self.fcs.internals) if internals else None
        self.mav = mavlink.MAVLink(None, srcSystem=FW_SYSID, srcComponent=FW_COMPID)
        self.mav.robust_parsing = True  # garbage on the line is skipped, never raised
        if signing_key is not None:
            enable(self.mav, signing_key)
        # mavhil.signing.SigningStamps: what this autopilot signed and accepted in earlier
        # sessions, so that a recording of one is refused (persisted by save_stamps)
        self.stamps = signing_stamps
        if signing_stamps is not None:
            signing_stamps.apply(self.mav, self.mav)
        self.peer: tuple[int, int] | None = None  # (sysid, compid) of the simulator
        self.steps = 0
        self.rejected: dict[str, int] = {}  # reason -> count
        self.refused = RefusedSources()  # the same, by source and claimed ids
        self.source = "link"  # where the bytes being read came from (receive's caller says)
        self.replayed = 0  # HIL_SENSOR of the step already answered: answered from the cache
        self.stale = 0  # messages older than the step already answered: dropped
        self.last_usec = -1  # time_usec of the last HIL_SENSOR answered
        self.last_answer = b""
        self.last_heartbeat_seen = False
        # The answer: the internals in arrays of 58, unused slots NaN, then HIL_ACTUATOR_CONTROLS.
        self.debug_name = self.fcs.name.encode()[:DEBUG_NAME_LEN]
        n_arrays = -(-len(self.internals) // DEBUG_ARRAY_LEN) if self.internals else 0
        self.debug_data = [[NO_SIGNAL] * DEBUG_ARRAY_LEN for _ in range(n_arrays)]

    def heartbeat(self) -> bytes:
        return frame(self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC,
            ARMED_MODE | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0,
            mavlink.MAV_STATE_ACTIVE), self.mav)

    def save_stamps(self) -> None:
        """Persist the signing timestamps (at least once a minute and when stopping)."""
        if self.stamps is not None:
            self.stamps.save(self.mav, self.mav)

    def locked_notice(self) -> bytes:
        """The STATUSTEXT that tells a simulator this autopilot does not hear that it is locked
        to another one."""
        return frame(self.mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING,
                                                LOCKED_TEXT.encode()), self.mav)

    def receive(self, data: bytes, source: str = "link") -> bytes:
        """Consume bytes from the link (``source``: where they came from, for the record of
        refusals); return the bytes to send back (possibly empty)."""
        self.source = source
        try:
            msgs = parse_buffer(self.mav, data, records=True)
        except Exception:  # a corrupt frame that slipped past robust parsing: drop the buffer
            self._reject("bad_frames")
            return b""
        if not msgs:
            return b""
        out = []
        for msg in msgs:
            reply = self._handle(msg)
            if reply:
                out.append(reply)
        return b"".join(out)

    def line_quiet(self) -> None:
        """The line has been quiet a while: a frame still half-read is garbage, drop it."""
        n = drop_partial(self.mav)
        if n:
            self._reject("garbage_bytes", n)

    def _reject(self, reason: str, n: int = 1, ids: tuple | None = None) -> bytes:
        self.rejected[reason] = self.rejected.get(reason, 0) + n
        self.refused.add(reason, self.source, ids, n)
        return b""

    def _handle(self, msg) -> bytes:
        mtype = msg.get_type()
        refused = refusal(msg, self.mav.signing.secret_key)
        if refused:
            return self._reject(*refused, frame_ids(msg))
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if mtype == "HEARTBEAT":
            if self.peer is None:
                if not may_be_simulator(msg):  # a ground station never captures the autopilot
                    return self._reject("gcs_heartbeat")
                self.peer = src
                return self.heartbeat()
            if src != self.peer:
                return self._reject("foreign_id", ids=src)
            self.last_heartbeat_seen = True
            return b""
        if src != self.peer:  # only the simulator we shook hands with steers this autopilot
            return self._reject("foreign_id", ids=src)
        est = self.estimator
        if mtype == "HIL_SENSOR":
            t = msg.time_usec
            if t == self.last_usec:  # re-sent or duplicated: the same answer, computed once
                self.replayed += 1
                if self.mav.signing.sign_outgoing:  # the same bytes again would be a replay
                    return repack(self.last_answer, self.mav)
                return self.last_answer
            if t < self.last_usec:
                self.stale += 1
                return b""
            self.sensor(msg)
            self.last_answer = self._control(t)
            return self.last_answer
        if mtype == "HIL_GPS":
            if msg.time_usec < self.last_usec:
                self.stale += 1
                return b""
            est.on_gps(msg)
        elif mtype == "HIL_STATE_QUATERNION":
            if msg.time_usec < self.last_usec:
                self.stale += 1
                return b""
            est.on_attitude(msg)
        elif mtype == "SET_POSITION_TARGET_LOCAL_NED":
            if msg.target_system != FW_SYSID:
                return self._reject("foreign_target", ids=src)
            est.on_target(msg)
        elif mtype == "SET_GPS_GLOBAL_ORIGIN":
            if msg.target_system != FW_SYSID:
                return self._reject("foreign_target", ids=src)
            est.on_origin(msg.latitude, msg.longitude, msg.altitude)
        elif mtype in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            if msg.target_system != FW_SYSID:
                return self._reject("foreign_target", ids=src)
            return self._param(mtype, msg)
        return b""

    # -- parameters (mavhil.params) ---------------------------------------------------------
    def _param(self, mtype: str, msg, mav=None, from_gcs: bool = False) -> bytes:
        """The parameter protocol on the simulator's channel or, with ``mav``, on the ground
        station's (firmware_stub.gcs), where PARAM_SET is taken only while no simulator has
        shaken hands: once one has, the gains are that session's."""
        mav = mav or self.mav
        table = param_list(self.fcs.params, self.fcs_id, 1.0 / self.dt)
        if mtype == "PARAM_REQUEST_LIST":
            text = identity_text(self.controller, self.fcs.param_set, self.impl).encode()
            hello = frame(mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, text), mav)
            return hello + b"".join(self._param_value(table, i, mav) for i in range(len(table)))
        index = msg.param_index if mtype == "PARAM_REQUEST_READ" else -1
        if index < 0:  # by name
            name = char_field(msg.param_id)
            for i in range(len(table)):
                if table[i][0] == name:
                    index = i
        if not 0 <= index < len(table):
            return self._reject("unknown_param")
        if mtype == "PARAM_SET":
            name = table[index][0]
            if name not in self.fcs.params:
                self._reject("param_read_only")
            elif self.steps:  # the controller is flying: its gains stay as they are
                self._reject("param_set_in_flight")
            elif from_gcs and self.peer is not None:  # the simulator has read what it flies
                self._reject("param_set_in_session")
            else:
                try:
                    self.set_param(name, msg.param_value)
                except ValueError:  # a value the controller refuses: the old one stays
                    self._reject("param_refused")
                table = param_list(self.fcs.params, self.fcs_id, 1.0 / self.dt)
        return self._param_value(table, index, mav)

    def set_param(self, name: str, value: float) -> None:
        """The controller rebuilt with one parameter changed; ValueError if it refuses the value
        (the controller flown stays as it was)."""
        self.fcs = lookup(self.controller)(self.airframe, self.dt, self.fcs.param_set,
                                           self.overrides | {name: value})
        self.overrides[name] = value

    def _param_value(self, table: list, index: int, mav) -> bytes:
        name, value = table[index]
        return frame(mav.param_value_encode(name.encode(), value, PARAM_TYPE, len(table),
                                            index), mav)

    def _control(self, time_usec: int) -> bytes:
        return self.pack_answer(time_usec, self.control(time_usec))

    def sensor(self, msg) -> None:
        """A HIL_SENSOR of a new step to the estimator (its time_usec now the last one)."""
        self.estimator.on_sensor(msg)
        self.last_usec = msg.time_usec

    def control(self, time_usec: int) -> int:
        """One control period on the estimate as it stands: ``controls`` (motors, then the
        wrench) and ``internals`` filled; the mode to answer with. The answer's bytes are
        ``pack_answer``'s, apart, so that a host in this process may read the values without
        them (pil_bench's direct link)."""
        est = self.estimator
        if est.ready:
            self.fcs.update(est.est, est.sp, self.wrench)
            w = self.wrench
            self.mixer.mix(w.u_z, w.u_phi, w.u_theta, w.u_psi, self.motors)
            self.fcs.allocated(self.mixer.achieved)
            mode = ARMED_MODE
        else:  # not enough to fly on yet: disarmed, motors off
            self.motors[0] = self.motors[1] = self.motors[2] = self.motors[3] = 0.0
            mode = HIL_MODE
        self.steps += 1
        c = self.controls
        c[0], c[1], c[2], c[3] = self.motors
        w = self.wrench
        c[4], c[5], c[6], c[7] = w.u_z, w.u_phi, w.u_theta, w.u_psi
        if self.internals:
            self.fcs.internal_values(self.internals)
        return mode

    def pack_answer(self, time_usec: int, mode: int) -> bytes:
        """DEBUG_FLOAT_ARRAY (the internals) and HIL_ACTUATOR_CONTROLS of the step ``control``
        computed."""
        out = []
        if self.internals:
            vals = self.internals
            for k, data in enumerate(self.debug_data):
                chunk = vals[k * DEBUG_ARRAY_LEN:(k + 1) * DEBUG_ARRAY_LEN]
                data[:len(chunk)] = chunk
                out.append(DEBUG_ARRAY.pack(self.mav, time_usec, self.debug_name, k, data))
        out.append(ACTUATOR_CONTROLS.pack(self.mav, time_usec, self.controls, mode, LOCKSTEP))
        return b"".join(out)
