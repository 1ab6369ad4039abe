"""The ``px4`` profile: the bench as the simulator a stock PX4 flies against, as jMAVSim and
Gazebo are (docs/pixhawk.md cites PX4's source for every rule used here).

- HITL (``--link serial``, a Pixhawk on USB with SYS_HITL = 1): one link carries HIL and the
  mission. Wall-clock pacing at the plant step; PX4 streams HIL_ACTUATOR_CONTROLS on its own
  clock (200 Hz) and never echoes time_usec, so each step applies the latest command received
  before it is sent (as jMAVSim does), the motors at zero unless ``mode`` has the armed bit;
  ``flags`` there is PX4's motor bitmask, not the lockstep bit, and is not read.
- SITL (``--link tcp``): PX4 connects to the bench's TCP port (4560) for HIL only; the mission
  goes over PX4's UDP API link (the bench on 14540, PX4 on 14580). PX4's lockstep: HIL_SENSOR's
  time_usec is PX4's clock, and once PX4 has answered, the next HIL_SENSOR goes out only after
  the HIL_ACTUATOR_CONTROLS with the LOCKSTEP flag that answers it: under lockstep PX4's clock is
  the last HIL_SENSOR's time_usec, and HIL_ACTUATOR_CONTROLS carries that clock
  (SimulatorMavlink::actuator_controls_from_outputs: time_usec = hrt_absolute_time()). Before
  its first answer the sensors flow at wall-clock pace, as Gazebo's mavlink_interface sends them;
  the sensors sent meanwhile are answered in turn before the next one goes out.

Each plant step (250 Hz by default, PX4's simulator IMU rate) sends HIL_SENSOR with every
fields_updated group complete; HIL_GPS at 10 Hz; HIL_STATE_QUATERNION only at the interval PX4
asks for with MAV_CMD_SET_MESSAGE_INTERVAL; the reference as SET_POSITION_TARGET_LOCAL_NED at the
scenario's rate; a GCS HEARTBEAT at 1 Hz of simulated time (PX4 times its GCS out on its own
clock) and of wall-clock time. The mission: PX4's HEARTBEAT, its estimator's first
LOCAL_POSITION_NED, a second of setpoints, OFFBOARD (MAV_CMD_DO_SET_MODE with PX4's custom mode),
arming (MAV_CMD_COMPONENT_ARM_DISARM), the scenario from t = 0, then AUTO.LAND until PX4 disarms
(or a forced disarm, or nothing: ``--px4-end``). Every COMMAND_ACK, STATUSTEXT, mode change and
phase goes to events.jsonl with its time; a refusal ends the run with PX4's own words.
"""

from __future__ import annotations

import json
import math
import struct
import time
from collections import deque
from typing import TYPE_CHECKING

from mavhil import mavlink
from mavhil import px4 as P
from mavhil.contract import ARMED, FW_COMPID, FW_SYSID, HANDSHAKE_RESEND_S, LOCKSTEP
from mavhil.framing import STATUSTEXT_LEN

from ..errors import ConfigError, LinkError
from ..link.udp import UdpLink
from ..sensors import HOME
from ..session import HostSession
from .base import Flight, Plan, advance, row_values, sense

if TYPE_CHECKING:
    from ..bench import RunOptions
    from ..scenario import Scenario

NAME = "px4"
GPS_RATE_HZ = 10.0  # jMAVSim's and Gazebo's HIL_GPS rate
GPS_FLOOR_HZ = 5.0  # thinning never takes HIL_GPS below this
WIRE_LIMIT = 0.8  # of the baud: above it the bench refuses, or thins with --thin
LOG_ROWS = ("decimated", "every-step")
ENDS = ("land", "disarm", "none")
SETPOINT_LEAD_S = 1.0  # s of setpoints after the estimator is ready, before OFFBOARD
COMMAND_RETRY_S = 1.0  # MAVLink's command protocol: resend without an ACK, confirmation + 1
COMMAND_TRIES = 3
MODE_SEEN_S = 3.0  # s for PX4's HEARTBEAT to show what an accepted command asked
LAND_TIMEOUT_S = 60.0  # s for PX4 to land and disarm itself
MISSIONPLANNER = mavlink.MAV_COMP_ID_MISSIONPLANNER  # PX4 tells this component why it refused
PHASES = {"preflight": 0, "mission": 1, "end": 2}
PREFLIGHT_SAY = {"estimator": "PX4's API link answers; waiting for its estimator",
                 "setpoints": "PX4's estimator is ready; streaming setpoints",
                 "offboard": "asking PX4 for OFFBOARD", "arm": "PX4 in OFFBOARD; arming"}
ACTUATOR_RATE_LOW = 0.5  # of PX4's 200 Hz: below it the bench says the link is saturated
TEXT_GRACE_S = 0.5  # s after a refusing ACK for the STATUSTEXT that says why

COLUMNS_PX4 = ["phase", "px4_armed", "px4_base_mode", "px4_custom_mode",
               "px4_roll", "px4_pitch", "px4_yaw", "px4_rollspeed", "px4_pitchspeed",
               "px4_yawspeed", "px4_x", "px4_y", "px4_z", "px4_vx", "px4_vy", "px4_vz",
               "px4_err_x", "px4_err_y", "px4_err_z", "px4_err_roll", "px4_err_pitch",
               "px4_err_yaw"]


def plan(sc: Scenario, opt: RunOptions, duration: float) -> Plan:
    from ..bench import COLUMNS, COLUMNS_TIMING

    if opt.firmware != "python":
        raise ConfigError("--firmware", f"{opt.firmware} is our contract's C firmware, for "
                          f"--autopilot pil; --autopilot px4 flies PX4 or, unless --external, "
                          f"pil-fw's PX4 emulation")
    if opt.link not in ("serial", "tcp"):
        raise ConfigError("--link", "--autopilot px4 flies over serial (HITL: a Pixhawk on USB, "
                          "or the PX4 emulation on a pseudo-terminal) or tcp (SITL: PX4 "
                          f"connects to the bench), not {opt.link}")
    if opt.controller is not None or opt.param_set is not None or opt.params:
        raise ConfigError("--controller", "PX4 flies its own controller with its own "
                          "parameters (set them in QGroundControl); --controller, --param-set "
                          "and --param are for --autopilot pil")
    if opt.signing_key is not None:
        raise ConfigError("--signing-key", "not supported with --autopilot px4")
    if opt.log_rows not in LOG_ROWS:
        raise ConfigError("--log-rows", f"must be one of {', '.join(LOG_ROWS)}, got "
                          f"{opt.log_rows!r}")
    if opt.px4_end not in ENDS:
        raise ConfigError("--px4-end", f"must be one of {', '.join(ENDS)}, got {opt.px4_end!r}")
    rate = opt.rate or sc.rate
    plant_rate = opt.plant_rate or P.SIM_IMU_RATE_HZ
    ratio = plant_rate / rate
    if not (math.isfinite(plant_rate) and 1.0 <= plant_rate <= 2000.0) \
            or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ConfigError("--plant-rate", f"must be a whole multiple of the scenario's rate "
                          f"({rate:g} Hz) up to 2000 Hz, got {plant_rate:g}")
    steps = int(round(duration * plant_rate))
    every = opt.log_rows == "every-step"
    rows = steps if every else int(round(duration * rate))
    if rows < 1:
        raise ConfigError("--duration", f"gives no row at {rate:g} Hz")
    hitl = opt.link == "serial"
    return Plan(autopilot=NAME, controller=NAME, param_set=None, overrides={},
                rate=plant_rate if every else rate, dt=1.0 / plant_rate, steps=steps, rows=rows,
                columns=COLUMNS + COLUMNS_PX4 + COLUMNS_TIMING,
                firmware_controller="fcs1", firmware_param_set="px4", firmware_rate=plant_rate,
                behave="px4-hitl" if hitl else "px4-sitl",
                firmware_args=[] if opt.emulation_gps_check is None
                else ["--gps-check-s", repr(opt.emulation_gps_check)],
                extra={"plant_rate": plant_rate, "setpoint_rate": rate,
                       "decimation": 1 if every else int(round(ratio)), "hitl": hitl})


# -- the wire budget -------------------------------------------------------------------------
FRAME_OVERHEAD = 12  # MAVLink 2 header (10) and CRC (2), unsigned
BITS_PER_BYTE = 10  # 8N1: a start and a stop bit
HOST_MESSAGES = {"HIL_SENSOR": mavlink.MAVLink_hil_sensor_message,
                 "HIL_GPS": mavlink.MAVLink_hil_gps_message,
                 "HIL_STATE_QUATERNION": mavlink.MAVLink_hil_state_quaternion_message,
                 "SET_POSITION_TARGET_LOCAL_NED":
                     mavlink.MAVLink_set_position_target_local_ned_message,
                 "HEARTBEAT": mavlink.MAVLink_heartbeat_message}


def wire_budget(rates: dict[str, float], baud: int) -> dict:
    """What the bench's messages need at ``rates`` (Hz by message name) on a serial line of
    ``baud``: each frame at its full MAVLink 2 length (no payload truncation), 10 bits a byte."""
    frames = {name: FRAME_OVERHEAD + HOST_MESSAGES[name].unpacker.size for name in rates}
    need = sum(rates[n] * frames[n] for n in rates)
    return {"baud": baud, "limit": WIRE_LIMIT, "bytes_per_s": need,
            "fraction": need * BITS_PER_BYTE / baud,
            "messages": {n: {"rate_hz": rates[n], "frame_bytes": frames[n]} for n in rates}}


def thinned(rates: dict[str, float], baud: int) -> dict[str, float]:
    """The rates with HIL_STATE_QUATERNION, then HIL_GPS (down to GPS_FLOOR_HZ), lowered until
    the budget fits; the rest as they were."""
    out = dict(rates)
    for name, floor in (("HIL_STATE_QUATERNION", 0.0), ("HIL_GPS", GPS_FLOOR_HZ)):
        if name not in out or out[name] <= floor:
            continue
        others = wire_budget({n: r for n, r in out.items() if n != name}, baud)["bytes_per_s"]
        room = WIRE_LIMIT * baud / BITS_PER_BYTE - others
        frame_bytes = FRAME_OVERHEAD + HOST_MESSAGES[name].unpacker.size
        out[name] = min(out[name], max(floor, math.floor(room / frame_bytes)))
    return out


# -- what PX4 says -----------------------------------------------------------------------------
class Events:
    """events.jsonl of the run folder: one JSON line per event, written and flushed as it
    happens, so a killed run still has them; a write the disk refuses stops the flight as a
    refused row does (Recorder.refused)."""

    NAME = "events.jsonl"

    def __init__(self, rec, notify) -> None:
        self.rec = rec
        try:
            self.fh = open(rec.dir / self.NAME, "a")
        except OSError as err:
            raise rec.refused(self.NAME, err) from None
        self.notify = notify
        self.t_sim = 0.0

    def add(self, kind: str, say: str | None = None, **fields) -> None:
        line = {"t_wall": time.time(), "t_sim": round(self.t_sim, 6), "kind": kind} | fields
        try:
            self.fh.write(json.dumps(line) + "\n")
            self.fh.flush()
        except OSError as err:
            raise self.rec.refused(self.NAME, err) from None
        if say and self.notify is not None:
            self.notify(say)

    def close(self) -> None:
        self.fh.close()


def _enum(name: str, value: int) -> str:
    entry = mavlink.enums.get(name, {}).get(value)
    return entry.name if entry is not None else str(value)


class Px4State:
    """Everything PX4 has said, as it arrives: the latest actuator command, its HEARTBEAT
    modes, ATTITUDE and LOCAL_POSITION_NED, STATUSTEXTs, COMMAND_ACKs, message interval
    requests and parameter values."""

    def __init__(self, events: Events, api: HostSession) -> None:
        self.events = events
        self.api = api  # PX4's MAVLink link (SITL: not the simulator link, whose one HEARTBEAT
        # carries no mode)
        self.controls = (0.0,) * 16
        self.actuator_mode = 0
        self.actuator_flags = 0
        self.t_recv = math.nan  # perf_counter of the latest HIL_ACTUATOR_CONTROLS
        self.actuator_time = -1  # its time_usec: PX4's clock
        self.actuators = 0  # HIL_ACTUATOR_CONTROLS received
        self.lockstep = 0  # ... of them with the LOCKSTEP flag
        self.base_mode = self.custom_mode = None
        self.attitude = (math.nan,) * 6
        self.position = (math.nan,) * 6
        self.position_at: float | None = None  # t_sim of the first LOCAL_POSITION_NED
        self.texts: deque = deque(maxlen=20)  # (t_sim, severity, text)
        self._chunk: tuple | None = None  # (id, chunk_seq, severity, text) of a text in chunks
        self.acks: dict[int, tuple[int, float]] = {}  # command -> (result, t_sim)
        self.intervals: dict[int, float] = {}  # message id -> interval asked for, us
        self.params: dict[str, float] = {}
        self.last_rx = time.perf_counter()
        self.first_heartbeat = None
        self.heard: set[int] = set()  # id() of the sessions PX4's HEARTBEAT came over

    @property
    def armed(self) -> bool:
        """Armed by either word PX4 sends: HIL_ACTUATOR_CONTROLS.mode (200 Hz, or each step in
        SITL: the first to tell) or the HEARTBEAT (1 Hz). The motors take the former only."""
        return bool(self.actuator_mode & ARMED) or (self.base_mode is not None
                                                      and bool(self.base_mode & ARMED))

    def mode(self) -> str:
        return P.mode_name(self.custom_mode) if self.custom_mode is not None else "unknown"

    def take(self, msgs, session: HostSession) -> None:
        if msgs:
            self.last_rx = time.perf_counter()
        for msg in msgs:
            handle = getattr(self, "_" + msg.get_type().lower(), None)
            if handle is not None:
                handle(msg, session)

    def _hil_actuator_controls(self, msg, _session) -> None:
        self.controls, self.actuator_mode, self.actuator_flags = (tuple(msg.controls),
                                                                  msg.mode, msg.flags)
        self.t_recv = time.perf_counter()
        self.actuator_time = msg.time_usec
        self.actuators += 1
        if msg.flags & LOCKSTEP:
            self.lockstep += 1

    def _heartbeat(self, msg, session) -> None:
        if msg.autopilot != mavlink.MAV_AUTOPILOT_PX4:
            return  # not PX4's own (a camera, a gimbal)
        self.heard.add(id(session))
        if session is not self.api:
            return
        if self.first_heartbeat is None:
            self.first_heartbeat = msg
        if (msg.base_mode, msg.custom_mode) != (self.base_mode, self.custom_mode):
            self.base_mode, self.custom_mode = msg.base_mode, msg.custom_mode
            armed = bool(msg.base_mode & ARMED)
            self.events.add("mode", f"PX4: {self.mode()}, {'armed' if armed else 'disarmed'}",
                            mode=self.mode(), armed=armed, base_mode=msg.base_mode,
                            custom_mode=msg.custom_mode)

    def _attitude(self, msg, _session) -> None:
        self.attitude = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed,
                         msg.yawspeed)

    def _local_position_ned(self, msg, _session) -> None:
        self.position = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
        if self.position_at is None:
            self.position_at = self.events.t_sim
            self.events.add("estimator", f"PX4's estimator reports a position after "
                            f"{self.position_at:.1f} s", x=msg.x, y=msg.y, z=msg.z)

    def _statustext(self, msg, _session) -> None:
        """streams/STATUSTEXT.hpp sends a text longer than 50 characters in chunks of one id,
        chunk_seq rising, every chunk but the last 50 characters long."""
        text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
        text = text.split("\x00", 1)[0]
        held = self._chunk
        if held is not None and held[0] == msg.id and msg.chunk_seq == held[1] + 1:
            self._chunk = (msg.id, msg.chunk_seq, held[2], held[3] + text)
        else:
            self._flush()
            self._chunk = (msg.id, msg.chunk_seq, msg.severity, text)
        if len(text) < STATUSTEXT_LEN:
            self._flush()

    def _flush(self) -> None:
        """The text held, complete (a 50-character one is complete when no chunk follows)."""
        if self._chunk is None:
            return
        _, _, severity, text = self._chunk
        self._chunk = None
        text = text.rstrip("\t")  # PX4 ends a text that is also an event with a tab
        self.texts.append((self.events.t_sim, severity, text))
        self.events.add("statustext", f"PX4: {text}", severity=_enum("MAV_SEVERITY", severity),
                        text=text)

    def _command_ack(self, msg, _session) -> None:
        self.acks[msg.command] = (msg.result, self.events.t_sim)
        self.events.add("command_ack", None, command=_enum("MAV_CMD", msg.command),
                        result=_enum("MAV_RESULT", msg.result))

    def _command_long(self, msg, session: HostSession) -> None:
        """SimulatorMavlink::request_hil_state_quaternion asks for its ground truth this way."""
        if msg.command != mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        else:
            self.intervals[int(round(msg.param1))] = msg.param2
            result = mavlink.MAV_RESULT_ACCEPTED
            known = mavlink.mavlink_map.get(int(round(msg.param1)))
            self.events.add("message_interval", None,
                            message=known.msgname if known else int(round(msg.param1)),
                            interval_us=msg.param2)
        ack = session.encoder.mav.command_ack_encode(msg.command, result, 0, 0,
                                                     msg.get_srcSystem(), msg.get_srcComponent())
        session.send_step([ack.pack(session.encoder.mav)])

    def _param_value(self, msg, _session) -> None:
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
        name = name.split("\x00", 1)[0]
        value = msg.param_value
        if msg.param_type == mavlink.MAV_PARAM_TYPE_INT32:  # bytewise, as PX4 sends it
            value = struct.unpack("<i", struct.pack("<f", value))[0]
        self.params[name] = value

    def words(self, since: float) -> str:
        """PX4's STATUSTEXTs since ``since`` (t_sim), warnings and worse first, "" if none."""
        self._flush()
        said = [(sev, text) for t, sev, text in self.texts if t >= since]
        said.sort(key=lambda st: st[0])
        return "; ".join(text for _, text in said[:3])


# -- a MAVLink command, as the command protocol sends it ---------------------------------------
class Command:
    def __init__(self, api: HostSession, state: Px4State, t: float, command: int,
                 *params: float) -> None:
        self.api, self.state, self.command = api, state, command
        self.params = (list(params) + [0.0] * 7)[:7]
        self.tries = 0
        self.sent_at = t
        self.first_at = t
        state.acks.pop(command, None)
        self._send(t)

    def _send(self, t: float) -> None:
        mav = self.api.encoder.mav
        msg = mav.command_long_encode(FW_SYSID, FW_COMPID, self.command, self.tries,
                                      *self.params)
        self.api.send_step([msg.pack(mav)])
        self.sent_at = t
        self.tries += 1
        self.state.events.add("command", None, command=_enum("MAV_CMD", self.command),
                              params=self.params, confirmation=self.tries - 1)

    def result(self, t: float) -> int | None:
        """The ACK's MAV_RESULT, None while waiting (and for TEXT_GRACE_S after a refusal, for
        the STATUSTEXT that may follow it); sends again without one; a LinkError when PX4 never
        answers."""
        ack = self.state.acks.get(self.command)
        if ack is not None:
            result, at = ack
            if result != mavlink.MAV_RESULT_ACCEPTED and t - at < TEXT_GRACE_S:
                return None
            return result
        if t - self.sent_at >= COMMAND_RETRY_S:
            if self.tries >= COMMAND_TRIES:
                raise LinkError(f"PX4 did not answer {_enum('MAV_CMD', self.command)} "
                                f"({self.tries} tries, {COMMAND_RETRY_S:g} s apart)")
            self._send(t)
        return None

    def refused(self, what: str, result: int) -> LinkError:
        words = self.state.words(self.first_at)
        said = f": {words}" if words else " (it said nothing more)"
        return LinkError(f"PX4 refused {what} (COMMAND_ACK {_enum('MAV_RESULT', result)}){said}")


# -- the flight ------------------------------------------------------------------------------
def fly(flight: Flight) -> tuple[str, str]:
    opt, plan, rec, info = flight.opt, flight.plan, flight.rec, flight.info
    x = plan.extra
    hitl = x["hitl"]
    notify = opt.notify
    events = Events(rec, notify)
    flight.others.append(events)
    hil = HostSession(flight.link, rec, opt.answer_timeout, opt.retries,
                      component=MISSIONPLANNER, heartbeat_type=mavlink.MAV_TYPE_GCS)
    flight.session = hil
    info["link"]["pace"] = "realtime (HITL)" if hitl else "lockstep (PX4 SITL)"
    px4 = info["px4"] = {"mode": "hitl" if hitl else "sitl", "plant_rate_hz": x["plant_rate"],
                         "setpoint_rate_hz": x["setpoint_rate"], "log_rows": opt.log_rows,
                         "end": opt.px4_end, "phases": {}}
    if notify is not None:
        notify(f"waiting for PX4's HEARTBEAT on {flight.link.describe()}"
               + (" (close QGroundControl: it holds the port)" if hitl else ""))
    try:
        hil.handshake(HOME, opt.handshake_timeout)
    except LinkError as err:
        hint = ("; check --device and --baud, and that PX4 runs with SYS_HITL = 1" if hitl
                else "; start PX4 SITL (e.g. make px4_sitl none_iris) or check --bind")
        # the px4 profile's HEARTBEAT is a ground station's (PX4 sends STATUSTEXT only to one),
        # and our contract's autopilot never takes a ground station for its simulator
        raise LinkError(f"{err}{hint} (pil-fw and the C firmware stay silent to it: give "
                        f"them --autopilot pil)") from None
    _check_px4(hil.peer_heartbeat, flight.link.describe())
    # SITL: PX4's clock, and with it the API link, starts with the first HIL_SENSOR, so the API
    # link is greeted from within the step loop (the preflight's "api" step)
    api = hil if hitl else _api_session(flight, rec)
    state = Px4State(events, api)
    state.take([hil.peer_heartbeat], hil)
    events.add("heartbeat", f"PX4 on {flight.link.describe()}", link=flight.link.describe())
    if hitl:
        _reported(info, rec, px4, _report(api, state))
    else:
        rec.note(px4=px4)
    flight.timing["loop_start"] = time.perf_counter()
    try:
        return _loop(flight, hil, api, state, events, px4)
    finally:
        px4["counts"] = {"actuator_controls": state.actuators, "lockstep": state.lockstep,
                         "statustexts": len(state.texts), "bytes_in": hil.bytes_in}
        rec.note(px4=px4)


def _check_px4(heartbeat, where: str) -> None:
    if heartbeat is not None and heartbeat.autopilot != mavlink.MAV_AUTOPILOT_PX4:
        raise LinkError(f"the autopilot on {where} is not PX4: its HEARTBEAT says "
                        f"{_enum('MAV_AUTOPILOT', heartbeat.autopilot)} (give --autopilot pil "
                        f"for pil-fw or the C firmware)")


def _api_session(flight: Flight, rec) -> HostSession:
    """SITL: PX4's API link. The bench binds where PX4 sends (14540) and sends where PX4
    listens (14580); with the emulation the bench started, wherever its banner says."""
    opt = flight.opt
    tcp = getattr(flight.link, "inner", flight.link)  # under FaultyLink when faults are on
    banner = tcp.banner() if hasattr(tcp, "banner") else ""
    if banner and " api on udp " in banner:  # "pil-fw: px4-sitl api on udp HOST:PORT, ..."
        peer = banner.split(" api on udp ", 1)[1].split(",", 1)[0]
        link = UdpLink(bind="127.0.0.1", peer=peer)
    else:
        link = UdpLink(bind=opt.api_bind, peer=opt.api_peer)
    link.open(None)
    flight.others.append(link)
    return HostSession(link, rec, opt.answer_timeout, opt.retries, component=MISSIONPLANNER,
                       heartbeat_type=mavlink.MAV_TYPE_GCS)


def _reported(info: dict, rec, px4: dict, reported: dict) -> None:
    px4["reported"] = info["controller"]["reported"] = reported
    rec.note(controller=info["controller"], px4=px4)


def _report(api: HostSession, state: Px4State) -> dict:
    """What PX4 says it is: its HEARTBEAT and (HITL) SYS_HITL, read by name. A HITL flight with
    SYS_HITL 0 is refused: PX4 would ignore every HIL_SENSOR."""
    hb = state.first_heartbeat
    mav = api.encoder.mav
    for _ in range(3):
        ask = mav.param_request_read_encode(FW_SYSID, FW_COMPID, P.SYS_HITL.encode(), -1)
        api.send_step([ask.pack(mav)])
        end = time.monotonic() + 0.5
        while P.SYS_HITL not in state.params and time.monotonic() < end:
            state.take(api.read(end - time.monotonic()), api)
        if P.SYS_HITL in state.params:
            break
    sys_hitl = state.params.get(P.SYS_HITL)
    if sys_hitl == 0:
        raise LinkError("PX4 reports SYS_HITL = 0: it is not in HITL mode and ignores the "
                        "bench's sensors (set SYS_HITL to 1 in QGroundControl, reboot; "
                        "docs/pixhawk.md)")
    out = _identity(hb, state)
    out["params"] = {P.SYS_HITL: sys_hitl if sys_hitl is not None else "not reported"}
    return out


def _identity(hb, state: Px4State) -> dict:
    return {"autopilot": _enum("MAV_AUTOPILOT", hb.autopilot),
            "vehicle": _enum("MAV_TYPE", hb.type), "mode": state.mode()}


def _due(k: int, hz: float, plant_rate: float) -> bool:
    """Whether step k starts a new period of a stream at ``hz``."""
    if hz <= 0.0:
        return False
    return k == 0 or math.floor(k * hz / plant_rate) > math.floor((k - 1) * hz / plant_rate)


def _loop(flight: Flight, hil: HostSession, api: HostSession, state: Px4State, events: Events,
          px4: dict) -> tuple[str, str]:
    opt, plan, rec, world = flight.opt, flight.plan, flight.rec, flight.world
    x = plan.extra
    hitl, plant_rate, sp_rate = x["hitl"], x["plant_rate"], x["setpoint_rate"]
    dt, steps, decimation = plan.dt, plan.steps, x["decimation"]
    p = world.params
    silent_s = opt.answer_timeout * max(opt.retries, 1)
    encoder = hil.encoder
    rates = _rates(state, plant_rate, sp_rate)
    if hitl:
        rates = _budget(flight, rates, events)["granted"]
    asked = dict(state.intervals)
    state.last_rx = time.perf_counter()
    nan4 = [math.nan] * 4
    mission_from = (0.0, 0)  # perf_counter and actuator count at the mission's start
    s = world.state
    phase, command, k0 = "preflight", None, None
    step_name = "estimator" if hitl else "api"  # the preflight's sub-step
    waited = 0.0
    t_start = time.perf_counter() + 0.05
    lockstep = False
    last_actuators = 0
    progress = opt.progress
    k = 0
    while True:
        t_sim = k * dt
        events.t_sim = t_sim
        # 1. what PX4 sent: at wall pace until it answers in lockstep (SITL), always in HITL
        if not lockstep:
            _poll(state, hil, api, t_start + k * dt, hitl)
            if not hitl and state.lockstep:
                lockstep = True
                events.add("lockstep", "PX4 answers in lockstep")
                if k > 0:  # the sensors sent at wall pace are answered before the next one
                    _await_answer(state, hil, int(round(k * 1e6 / plant_rate)), silent_s,
                                  t_sim - dt, flight.link.describe())
        # the link's silence limit counts from PX4's first answer: before it PX4 may still be
        # starting its modules (its clock starts with the first HIL_SENSOR), given as long as
        # its first HEARTBEAT was (--handshake); a cable lost before it is said all the same
        limit = silent_s if state.actuators else max(silent_s, opt.handshake_timeout)
        if time.perf_counter() - state.last_rx > limit:
            raise LinkError(f"lost the link to PX4: nothing received for {limit:g} s at "
                            f"t={t_sim:.2f} s ({flight.link.describe()})")
        late = max(time.perf_counter() - (t_start + k * dt), 0.0) if not lockstep else 0.0
        # 2. the command of this step: the latest, motors at zero unless PX4 says armed
        armed = bool(state.actuator_mode & ARMED)
        c = state.controls
        cmd = [c[0], c[1], c[2], c[3]] if armed else [0.0, 0.0, 0.0, 0.0]
        missed = 0 if state.actuators > last_actuators else 1
        last_actuators = state.actuators
        # 3. the mission
        t = (k - k0) * dt if k0 is not None else 0.0
        if phase == "preflight":
            was = step_name
            step_name, command, done = _preflight(step_name, command, state, api, t_sim, opt)
            if step_name != was:
                if was == "api":
                    _check_px4(state.first_heartbeat, api.link.describe())
                    _reported(flight.info, rec, px4, _identity(state.first_heartbeat, state))
                _phase(px4, rec, events, step_name, t_sim, PREFLIGHT_SAY[step_name])
            if done:
                phase, k0, t = "mission", k, 0.0
                _phase(px4, rec, events, "mission", t_sim,
                       f"mission: {plan.steps * dt:g} s of {flight.info['scenario']['name']}")
                # the outputs show the rows, from the mission on; PX4's parameters are PX4's
                # (a ground station reads them from PX4), not the bench's to report
                flight.start_outputs("not reported", "realtime" if hitl else "lockstep")
                mission_from = (time.perf_counter(), state.actuators)
        elif phase == "mission":
            if not state.armed or state.custom_mode != P.custom_mode(P.MAIN_OFFBOARD):
                words = state.words(t_sim - 1.0)
                return "failed", (f"PX4 left the mission at t={t:.2f} s: "
                                  f"{state.mode()}, {'armed' if state.armed else 'disarmed'}"
                                  + (f" ({words})" if words else ""))
            if k - k0 >= steps:
                _actuator_rate(px4, events, mission_from, state, hitl)
                phase = "end"
                _phase(px4, rec, events, "end", t_sim, f"scenario flown; {opt.px4_end}")
                command = _end(opt.px4_end, api, state, t_sim)
                waited = t_sim
        if phase == "end":
            finished = _ended(opt.px4_end, command, state, t_sim, waited)
            if finished:
                return "completed", (f"all {steps} plant steps flown ({plan.rows} rows); "
                                     f"{finished}")
        # 4. the sensors and the reference, at the rates PX4 asked for within the budget
        if state.intervals != asked:
            asked = dict(state.intervals)
            rates = _regrant(flight, _rates(state, plant_rate, sp_rate), events) if hitl \
                else _rates(state, plant_rate, sp_rate)
        wind, dist, m = sense(world, s, cmd, t)
        ref = world.reference(min(k - k0, steps - 1) if k0 is not None else 0)
        rp, rv, ra, ryaw, ryaw_rate = ref
        time_usec = int(round((k + 1) * 1e6 / plant_rate))  # 0 is "never" to PX4
        frames = []
        if _due(k, rates["HIL_GPS"], plant_rate):
            frames.append(encoder.hil_gps(time_usec, m))
        hz = rates.get("HIL_STATE_QUATERNION", 0.0)
        if _due(k, hz, plant_rate):
            frames.append(encoder.hil_state(time_usec, m))
        setpoint = []
        if _due(k, sp_rate, plant_rate):
            setpoint.append(api.encoder.set_target(time_usec, rp, rv, ra, ryaw, ryaw_rate))
        if _due(k, 1.0, plant_rate):  # PX4 times its GCS out on its own clock: 1 Hz of it
            setpoint.append(api.encoder.heartbeat(mavlink.MAV_TYPE_GCS))
        if hitl:
            frames += setpoint
        frames.append(encoder.hil_sensor(time_usec, m))
        t_send = hil.send_step(frames)
        if not hitl and setpoint:
            api.send_step(setpoint)
        # 5. SITL: the next step only after PX4's answer to this one
        t_recv = state.t_recv
        if lockstep:  # PX4's clock is the last HIL_SENSOR's time_usec, and so the answer's
            _await_answer(state, hil, time_usec, silent_s, t_sim, flight.link.describe())
            state.take(api.read(0.0), api)
            armed = bool(state.actuator_mode & ARMED)
            c = state.controls
            cmd = [c[0], c[1], c[2], c[3]] if armed else [0.0, 0.0, 0.0, 0.0]
            t_recv = state.t_recv
            missed = 0
            last_actuators = state.actuators
        # 6. the row, at the scenario's rate or every plant step, from the mission on
        if k0 is not None and (k - k0) % decimation == 0:
            row = row_values(t, k - k0, s, m, ref, cmd, nan4, 1.0 if armed else 0.0, wind,
                             dist, p)
            row += _px4_columns(PHASES[phase], state, s)
            if hitl:  # the command's age when applied, in place of a round trip
                rtt = (t_send - t_recv) * 1e3 if math.isfinite(t_recv) else math.nan
            else:
                rtt = (t_recv - t_send) * 1e3
            row += [t_send - t_start, t_recv - t_start, rtt, late * 1e3, 0, missed]
            rec.row(row)
            flight.outputs.step(row)
            if progress is not None and phase == "mission":
                progress(min(k - k0 + 1, steps), steps)
        # 7. the plant to the next step (the reference can be lost in the mission only)
        s, why = advance(world, s, cmd, dist, dt, t, rp if phase == "mission" else None)
        if why:
            return "diverged", why
        k += 1


def _await_answer(state: Px4State, hil: HostSession, time_usec: int, silent_s: float,
                  t_sim: float, where: str) -> None:
    """Read the simulator link until the HIL_ACTUATOR_CONTROLS with the LOCKSTEP flag that
    answers the HIL_SENSOR of ``time_usec`` (PX4's clock under lockstep); a LinkError after
    ``silent_s`` without it."""
    end = time.perf_counter() + silent_s
    while not (state.actuator_time >= time_usec and state.actuator_flags & LOCKSTEP):
        remaining = end - time.perf_counter()
        if remaining <= 0.0:
            raise LinkError(f"PX4 stopped answering: no HIL_ACTUATOR_CONTROLS for the step at "
                            f"t={t_sim:.3f} s within {silent_s:g} s ({where})")
        state.take(hil.read(remaining), hil)


def _actuator_rate(px4: dict, events: Events, since: tuple, state: Px4State,
                   hitl: bool) -> None:
    """HITL: the rate PX4's HIL_ACTUATOR_CONTROLS came at over the mission; well under its 200 Hz
    is a saturated link (PX4's USB instance streams at most 100 kB/s, mavlink_main.cpp)."""
    wall = time.perf_counter() - since[0]
    if not hitl or wall <= 0.0:
        return
    hz = (state.actuators - since[1]) / wall
    px4["actuator_rate_hz"] = hz
    if hz < ACTUATOR_RATE_LOW * P.HITL_ACTUATOR_RATE_HZ:
        events.add("wire", f"PX4 sent HIL_ACTUATOR_CONTROLS at {hz:.0f} Hz, not "
                   f"{P.HITL_ACTUATOR_RATE_HZ:g}: its link is saturated or slow (docs/pixhawk.md)",
                   actuator_rate_hz=hz)


def _rates(state: Px4State, plant_rate: float, sp_rate: float) -> dict[str, float]:
    rates = {"HIL_SENSOR": plant_rate, "HIL_GPS": GPS_RATE_HZ,
             "SET_POSITION_TARGET_LOCAL_NED": sp_rate, "HEARTBEAT": 1.0}
    interval = state.intervals.get(mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION)
    if interval is not None and interval > 0:
        rates["HIL_STATE_QUATERNION"] = min(1e6 / interval, plant_rate)
    return rates


def _budget(flight: Flight, rates: dict[str, float], events: Events) -> dict:
    """The serial line's budget before flying: refused above WIRE_LIMIT of the baud, or thinned
    with --thin; recorded in run.json either way."""
    opt = flight.opt
    want = wire_budget(rates, opt.baud)
    out = {"asked": want, "granted": dict(rates), "thinned": False}
    flight.info["px4"]["wire"] = out
    if want["fraction"] > WIRE_LIMIT:
        if not opt.thin:
            raise ConfigError("--baud", f"the bench's messages need {want['bytes_per_s']:.0f} "
                              f"B/s, {100 * want['fraction']:.0f} % of {opt.baud} baud (the "
                              f"limit is {100 * WIRE_LIMIT:.0f} %): raise --baud, lower "
                              f"--plant-rate, or give --thin to send HIL_STATE_QUATERNION and "
                              f"HIL_GPS less often")
        granted = thinned(rates, opt.baud)
        after = wire_budget(granted, opt.baud)
        out |= {"granted": granted, "thinned": True, "after": after}
        if after["fraction"] > WIRE_LIMIT:
            raise ConfigError("--baud", f"even thinned (HIL_STATE_QUATERNION off, HIL_GPS at "
                              f"{granted['HIL_GPS']:g} Hz) the messages need "
                              f"{100 * after['fraction']:.0f} % of {opt.baud} baud: raise "
                              f"--baud or lower --plant-rate")
    events.add("wire", None, **{k: v for k, v in out.items() if k != "asked"},
               fraction=want["fraction"])
    return out


def _regrant(flight: Flight, rates: dict[str, float], events: Events) -> dict[str, float]:
    """A rate PX4 asks for in flight, within the budget: thinned to fit with --thin, else the
    request is left unserved (and said so)."""
    opt = flight.opt
    if wire_budget(rates, opt.baud)["fraction"] <= WIRE_LIMIT:
        return rates
    if opt.thin:
        return thinned(rates, opt.baud)
    events.add("wire", "PX4 asks for HIL_STATE_QUATERNION, but it does not fit in "
               f"{100 * WIRE_LIMIT:.0f} % of {opt.baud} baud: not sent (--thin thins it)",
               refused="HIL_STATE_QUATERNION")
    return {n: r for n, r in rates.items() if n != "HIL_STATE_QUATERNION"}


def _poll(state: Px4State, hil: HostSession, api: HostSession, until: float,
          hitl: bool) -> None:
    """Read what PX4 sends until perf_counter ``until`` (at least once)."""
    while True:
        remaining = until - time.perf_counter()
        state.take(hil.read(max(remaining, 0.0)), hil)
        if not hitl:
            state.take(api.read(0.0), api)
        if remaining <= 0.0:
            return


def _phase(px4: dict, rec, events: Events, name: str, t_sim: float, say: str) -> None:
    px4["phases"][name] = t_sim
    events.add("phase", say, phase=name)
    rec.note(px4=px4)


def _preflight(step: str, command: Command | None, state: Px4State, api: HostSession,
               t_sim: float, opt: RunOptions):
    """One step of the way to the mission: (sub-step, command in flight, done)."""
    if step == "api":  # SITL: HEARTBEAT and the origin, as the handshake sends them
        if id(api) in state.heard:
            api.send_step([api.encoder.origin(*HOME)])
            return "estimator", None, False
        if t_sim > opt.handshake_timeout:
            raise LinkError(f"no HEARTBEAT from PX4 on its API link ({api.link.describe()}) "
                            f"within {opt.handshake_timeout:g} s{api.heard()}")
        if command is None or t_sim - command >= HANDSHAKE_RESEND_S:
            api.send_step([api.encoder.heartbeat(mavlink.MAV_TYPE_GCS),
                           api.encoder.origin(*HOME)])
            return step, t_sim, False
        return step, command, False
    if step == "estimator":
        if state.position_at is not None:
            return "setpoints", None, False
        if t_sim > opt.ready_timeout:
            words = state.words(0.0)
            raise LinkError(f"PX4's estimator reported no position (LOCAL_POSITION_NED) within "
                            f"{opt.ready_timeout:g} s" + (f"; PX4 said: {words}" if words else ""))
        return step, None, False
    if step == "setpoints":
        if t_sim - state.position_at < SETPOINT_LEAD_S:
            return step, None, False
        return "offboard", Command(api, state, t_sim, mavlink.MAV_CMD_DO_SET_MODE,
                                   P.CUSTOM_MODE_ENABLED, P.MAIN_OFFBOARD), False
    want = {"offboard": (lambda: state.custom_mode == P.custom_mode(P.MAIN_OFFBOARD), "OFFBOARD"),
            "arm": (lambda: state.armed, "to arm")}[step]
    result = command.result(t_sim)
    if result is None:
        return step, command, False
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise command.refused(want[1], result)
    if not want[0]():
        if t_sim - command.first_at > MODE_SEEN_S:
            raise LinkError(f"PX4 accepted {want[1]} but its HEARTBEAT still says "
                            f"{state.mode()}, {'armed' if state.armed else 'disarmed'} after "
                            f"{MODE_SEEN_S:g} s")
        return step, command, False
    if step == "offboard":
        return "arm", Command(api, state, t_sim, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0), False
    return step, None, True


def _end(end: str, api: HostSession, state: Px4State, t_sim: float) -> Command | None:
    if end == "land":
        return Command(api, state, t_sim, mavlink.MAV_CMD_DO_SET_MODE, P.CUSTOM_MODE_ENABLED,
                       P.MAIN_AUTO, P.SUB_AUTO_LAND)
    if end == "disarm":
        return Command(api, state, t_sim, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, P.FORCE)
    return None


def _ended(end: str, command: Command | None, state: Px4State, t_sim: float,
           since: float) -> str:
    """"" while the end is under way; what happened once it is over."""
    if command is None:
        return "PX4 left as it flies (--px4-end none)"
    result = command.result(t_sim)
    if result is None:
        return ""
    if result != mavlink.MAV_RESULT_ACCEPTED:
        raise command.refused("to land" if end == "land" else "to disarm", result)
    if end == "land" and state.armed:
        if t_sim - since > LAND_TIMEOUT_S:
            raise LinkError(f"PX4 is still armed {LAND_TIMEOUT_S:g} s after the end "
                            f"({state.mode()})")
        return ""
    how = "landed and disarmed itself" if end == "land" else "disarmed (forced)"
    return f"PX4 {how} {t_sim - since:.1f} s after the scenario's end"


def _px4_columns(phase: int, state: Px4State, s: list) -> list:
    """COLUMNS_PX4 of a row: PX4's view beside the truth (z and vz altitude up, as the log's)."""
    roll, pitch, yaw, rs, ps, ys = state.attitude
    px, py, pz, vx, vy, vz = state.position
    bm = state.base_mode if state.base_mode is not None else math.nan
    cm = state.custom_mode if state.custom_mode is not None else math.nan
    return [phase, 1.0 if state.armed else 0.0, bm, cm, roll, pitch, yaw, rs, ps, ys,
            px, py, -pz, vx, vy, -vz, px - s[0], py - s[1], -pz + s[2], roll - s[6],
            pitch - s[7], _wrap(yaw - s[8])]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi if math.isfinite(a) else a
