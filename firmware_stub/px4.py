"""The PX4 emulation behind ``pil-fw --behave px4-hitl|px4-sitl``: a stand-in for stock PX4 that
keeps the rules PX4's source states, so the bench's ``px4`` profile can be flown end to end where
no PX4 build is possible. It flies FCS1 (PX4's multicopter cascade, fcs/fcs1_px4.py) with PX4's
default gains on the InertialEstimator; what it is not, docs/pixhawk.md says.

Two shapes, as PX4 has them (paths are PX4-Autopilot's):

- ``hitl``: one MAVLink link (the Pixhawk's USB), HIL on (SYS_HITL = 1). HIL_SENSOR, HIL_GPS
  are taken on arrival with the autopilot's own clock (MavlinkReceiver::handle_message_hil_sensor
  stamps hrt_absolute_time(); time_usec is ignored); the controller runs on each HIL_SENSOR; the
  latest outputs go out as HIL_ACTUATOR_CONTROLS at 200 Hz (Mavlink::set_hil_enabled), stamped
  with the outputs' time, ``flags`` the motor bitmask and ``mode`` as
  streams/HIL_ACTUATOR_CONTROLS.hpp fills them;
- ``sitl``: the simulator link (simulator_mavlink, TCP, PX4 the client) carrying HIL only, and the
  API link (UDP, px4-rc.mavlink's offboard instance) carrying commands, setpoints and telemetry.
  On connecting it sends a HEARTBEAT and asks for HIL_STATE_QUATERNION at 200 Hz
  (SimulatorMavlink::run, send_heartbeat, request_hil_state_quaternion); its clock is the
  time_usec of the last HIL_SENSOR (handle_message_hil_sensor: px4_clock_settime), and each
  HIL_SENSOR is answered by one HIL_ACTUATOR_CONTROLS with the LOCKSTEP flag
  (actuator_controls_from_outputs). HIL_STATE_QUATERNION is ground truth there, never flown on.

The commander's rules: the nav state starts in POSCTL, which needs manual control (there is none:
mode_requirements.cpp), so arming there is refused; OFFBOARD needs the offboard signal,
SET_POSITION_TARGET_LOCAL_NED within COM_OF_LOSS_T (OffboardChecks::checkAndReport), and a valid
local position for a position setpoint; arming needs the current mode's requirements and the
sensors (Commander::arm, canArm); a refused arm is answered TEMPORARILY_REJECTED with "Arming
denied: Resolve system health failures first" (STATUSTEXTs go out only while a MAV_TYPE_GCS
HEARTBEAT is heard, in chunks of 50 characters); a refused mode switch TEMPORARILY_REJECTED, with
"Switching to <mode> is currently not available" only to a sender of component 190
(Commander::printRejectMode); disarming in the air needs the force code (Commander::disarm);
AUTO.LAND descends at MPC_LAND_SPEED and disarms COM_DISARM_LAND after touch-down; a vehicle armed
on the ground that does not take off is disarmed after COM_DISARM_PRFLT; losing the offboard
signal in OFFBOARD switches to AUTO.LAND (COM_OBL_RC_ACT's fallback without RC).
"""

from __future__ import annotations

import math
import struct

from mavhil import mavlink
from mavhil import px4 as P
from mavhil.contract import ARMED, FW_COMPID, FW_SYSID, HIL_MODE, LOCKSTEP
from mavhil.framing import frame, refusal, statustext

from .airframe import Airframe
from .fcs import lookup
from .inertial import InertialEstimator
from .mixer import Mixer
from .signals import Setpoint, Wrench

MODES = ("hitl", "sitl")
# Groups of HIL_SENSOR.fields_updated (SimulatorMavlink.hpp, enum SensorSource); a group counts
# only when all its bits are set: (fields_updated & GROUP) == GROUP.
ACCEL, GYRO, MAG, BARO = 0b111, 0b111000, 0b111000000, 0b1101000000000
SENSOR_STALE_S = 0.5  # s without a sample before a sensor counts as missing (arming checks)
COM_DISARM_PRFLT = 10.0  # s: commander_params.c, disarm when armed and not taken off
MISSIONPLANNER = 190  # MAV_COMP_ID_MISSIONPLANNER: printRejectMode answers this sender only
# Telemetry streams, Hz: mavlink_main.cpp streams_mode_config (the USB instance, HITL) and
# streams_mode_onboard (the SITL API instance).
STREAMS = {"hitl": {"ATTITUDE": 50.0, "LOCAL_POSITION_NED": 30.0, "EXTENDED_SYS_STATE": 2.0,
                    "HEARTBEAT": 1.0},
           "sitl": {"ATTITUDE": 100.0, "LOCAL_POSITION_NED": 30.0, "EXTENDED_SYS_STATE": 5.0,
                    "HEARTBEAT": 1.0}}
LANDED_ALT_M, LANDED_SPEED_M_S, LANDED_S = 0.2, 0.2, 0.5  # this emulation's land detector
# MavlinkStreamStatustext::send: only while is_gcs_connected(), a MAV_TYPE_GCS HEARTBEAT within
# telemetry_status' HEARTBEAT_TIMEOUT_US
GCS_TIMEOUT_S = 2.5
NAV_OFFBOARD = P.custom_mode(P.MAIN_OFFBOARD)
NAV_POSCTL = P.custom_mode(P.MAIN_POSCTL)
NAV_LAND = P.custom_mode(P.MAIN_AUTO, P.SUB_AUTO_LAND)
NAV_LOITER = P.custom_mode(P.MAIN_AUTO, P.SUB_AUTO_LOITER)
# the parameters it answers by name: int32 ones travel bytewise, as PX4's parameter protocol
PARAMS = {"hitl": {P.SYS_HITL: 1, "COM_OF_LOSS_T": P.COM_OF_LOSS_T, "MAV_SYS_ID": FW_SYSID},
          "sitl": {P.SYS_HITL: 0, "COM_OF_LOSS_T": P.COM_OF_LOSS_T, "MAV_SYS_ID": FW_SYSID}}


class Px4Emulator:
    """Bytes in on a channel ("sim" or "api"; in HITL both are the one link), bytes out in
    ``outbox``. ``now`` is the caller's monotonic clock in seconds; the emulation's own clock is
    that since boot in HITL and the last HIL_SENSOR's time in SITL."""

    def __init__(self, airframe: Airframe, mode: str, rate: float, controller: str = "fcs1",
                 param_set: str | None = "px4", gps_check_s: float = P.GPS_MIN_HEALTH_S,
                 health_failures: tuple[str, ...] = ()) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.mode = mode
        self.dt = 1.0 / rate
        self.fcs = lookup(controller)(airframe, self.dt, param_set, {})
        self.mixer = Mixer(airframe)
        self.est = InertialEstimator(gps_check_s)
        self.sp = Setpoint()
        self.offboard_sp = Setpoint()
        self.wrench = Wrench()
        self.motors = [0.0, 0.0, 0.0, 0.0]
        self.health_failures = tuple(health_failures)  # what a failing preflight check says
        self.mav = {c: mavlink.MAVLink(None, srcSystem=FW_SYSID, srcComponent=FW_COMPID)
                    for c in ("sim", "api")}
        for m in self.mav.values():
            m.robust_parsing = True
        self.outbox: dict[str, list[bytes]] = {"sim": [], "api": []}
        self.boot: float | None = None  # caller's clock at boot (HITL)
        self.clock = 0.0  # s, the emulation's own clock
        self.armed = False
        self.nav = NAV_POSCTL
        self.offboard_at = -math.inf  # own clock of the last valid offboard setpoint
        self.sensor_at = {ACCEL: -math.inf, GYRO: -math.inf, MAG: -math.inf, BARO: -math.inf}
        self.last_imu: float | None = None
        self.outputs_at: float | None = None  # own clock of the last actuator outputs
        self.outputs_sent: float | None = None
        self.due: dict[str, float] = {}
        self.landed = True
        self.landed_since = 0.0
        self.armed_at = 0.0
        self.taken_off = False
        self.land_xy = (0.0, 0.0)
        self.connected = False
        self.text_id = 0  # STATUSTEXT.id of the next text
        self.gcs_at = -math.inf  # own clock of the last MAV_TYPE_GCS HEARTBEAT
        self.counts = {"hil_sensor": 0, "actuator_controls": 0, "ignored_groups": 0,
                       "hil_state_quaternion": 0, "commands": 0, "rejected": 0}

    # -- the links ----------------------------------------------------------------------------
    def _send(self, channel: str, msg) -> None:
        if self.mode == "hitl":
            channel = "api"  # one link
        self.outbox[channel].append(frame(msg, self.mav[channel]))

    def take(self, channel: str) -> bytes:
        out = b"".join(self.outbox[channel])
        self.outbox[channel].clear()
        return out

    def connect(self, now: float) -> None:
        """SITL: the simulator accepted the TCP connection (SimulatorMavlink::run)."""
        self.connected = True
        self._send("sim", mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0, 3))
        self._send("sim", mavlink.MAVLink_command_long_message(
            0, 0, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
            mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, P.HIL_STATE_QUATERNION_INTERVAL_US,
            0, 0, 0, 0, 0))

    def receive(self, channel: str, data: bytes, now: float) -> None:
        self._set_clock(now)
        mav = self.mav["api" if self.mode == "hitl" else channel]
        try:
            msgs = mav.parse_buffer(data) or ()
        except Exception:  # a corrupt frame robust parsing let through
            self.counts["rejected"] += 1
            return
        for msg in msgs:
            if refusal(msg):
                self.counts["rejected"] += 1
                continue
            if self.mode == "sitl" and channel == "sim":
                self._simulator_message(msg)
            else:
                self._mavlink_message(msg)

    def _set_clock(self, now: float) -> None:
        if self.mode == "hitl":
            if self.boot is None:
                self.boot = now
            self.clock = now - self.boot

    def tick(self, now: float) -> None:
        """HITL: the streams on the own clock (SITL's run on the simulator's, after each step)."""
        if self.mode == "hitl":
            self._set_clock(now)
            self._streams()

    def next_due(self) -> float:
        """Own-clock time of the next stream message (HITL)."""
        return min(self.due.values(), default=self.clock)

    # -- what arrives -------------------------------------------------------------------------
    def _simulator_message(self, msg) -> None:
        """SimulatorMavlink::handle_message: sensors only."""
        mtype = msg.get_type()
        if mtype == "HIL_SENSOR":
            self.clock = msg.time_usec * 1e-6  # px4_clock_settime: the simulator's time
            self._sensor(msg)
            self._streams()
        elif mtype == "HIL_GPS":
            self.est.on_gps(self.clock, msg)
        elif mtype == "HIL_STATE_QUATERNION":
            self.counts["hil_state_quaternion"] += 1  # ground truth only, never flown on

    def _mavlink_message(self, msg) -> None:
        """MavlinkReceiver::handle_message (HIL messages only in HITL)."""
        mtype = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if mtype == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_GCS:
            self.gcs_at = self.clock
        elif mtype == "HIL_SENSOR" and self.mode == "hitl":
            self._sensor(msg)
        elif mtype == "HIL_GPS" and self.mode == "hitl":
            self.est.on_gps(self.clock, msg)
        elif mtype == "HIL_STATE_QUATERNION" and self.mode == "hitl":
            self.counts["hil_state_quaternion"] += 1
        elif mtype == "SET_POSITION_TARGET_LOCAL_NED":
            self._setpoint(msg)
        elif mtype == "SET_GPS_GLOBAL_ORIGIN" and msg.target_system in (0, FW_SYSID):
            self.est.on_origin(msg.latitude, msg.longitude, msg.altitude)
        elif mtype == "COMMAND_LONG":
            self._command(msg, src)
        elif mtype == "PARAM_REQUEST_READ" and msg.target_system == FW_SYSID:
            self._param(msg.param_id if isinstance(msg.param_id, str)
                        else msg.param_id.decode(errors="replace"), msg.param_index)
        elif mtype == "PARAM_REQUEST_LIST" and msg.target_system == FW_SYSID:
            for i in range(len(PARAMS[self.mode])):
                self._param("", i)

    def _sensor(self, msg) -> None:
        self.counts["hil_sensor"] += 1
        f = msg.fields_updated
        for group in self.sensor_at:
            if f & group == group:
                self.sensor_at[group] = self.clock
            elif f & group:
                self.counts["ignored_groups"] += 1  # part of a group: PX4 takes none of it
        if f & (ACCEL | GYRO) != ACCEL | GYRO:
            return
        dt = self.dt if self.last_imu is None else min(max(self.clock - self.last_imu, 0.0),
                                                       0.1)
        self.last_imu = self.clock
        mag = (msg.xmag, msg.ymag, msg.zmag)
        self.est.on_imu(dt, (msg.xgyro, msg.ygyro, msg.zgyro), (msg.xacc, msg.yacc, msg.zacc),
                        mag)
        self._commander()
        self._control()

    def _setpoint(self, msg) -> None:
        """handle_message_set_position_target_local_ned: the offboard signal whatever the mode,
        the setpoint itself only in OFFBOARD."""
        if msg.target_system not in (0, FW_SYSID) or msg.target_component not in (0, FW_COMPID):
            return
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            return
        self.offboard_at = self.clock
        sp = self.offboard_sp
        sp.x, sp.y, sp.z = msg.x, msg.y, msg.z
        sp.vx, sp.vy, sp.vz = msg.vx, msg.vy, msg.vz
        sp.ax, sp.ay, sp.az = msg.afx, msg.afy, msg.afz
        sp.yaw, sp.yaw_rate = msg.yaw, msg.yaw_rate

    # -- the commander ------------------------------------------------------------------------
    def _offboard_signal(self) -> bool:
        return self.clock - self.offboard_at <= P.COM_OF_LOSS_T

    def _sensors_ok(self) -> bool:
        return all(self.clock - t <= SENSOR_STALE_S for t in self.sensor_at.values())

    def _can_run(self, nav: int) -> bool:
        """mode_requirements.cpp for the modes this emulation knows."""
        if not self.est.attitude_valid:
            return False
        if nav == NAV_OFFBOARD:
            return self._offboard_signal() and self.est.position_valid
        if nav in (NAV_LAND, NAV_LOITER):
            return self.est.position_valid
        return False  # POSCTL and the manual modes need manual control, and there is none

    def _command(self, msg, src) -> None:
        if msg.target_system != FW_SYSID or msg.target_component not in (0, FW_COMPID):
            return
        self.counts["commands"] += 1
        cmd = msg.command
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm_disarm(round(msg.param1), round(msg.param2) == P.FORCE)
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            result = self._set_mode(int(msg.param1), int(msg.param2), int(msg.param3), src)
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            result = self._set_mode(P.CUSTOM_MODE_ENABLED, P.MAIN_AUTO, P.SUB_AUTO_LAND, src)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                self._text(mavlink.MAV_SEVERITY_INFO, "Landing at current position")
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = mavlink.MAV_RESULT_ACCEPTED
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self._send("api", mavlink.MAVLink_command_ack_message(cmd, result, 0, 0, src[0], src[1]))

    def _arm_disarm(self, action: int, forced: bool) -> int:
        if action not in (0, 1):
            self._text(mavlink.MAV_SEVERITY_CRITICAL, "Unsupported ARM_DISARM param")
            return mavlink.MAV_RESULT_UNSUPPORTED
        if action == 1:
            if self.armed:
                return mavlink.MAV_RESULT_ACCEPTED
            ok = self._sensors_ok() and not self.health_failures and self._can_run(self.nav)
            if not ok and not forced:
                for text in self.health_failures:
                    self._text(mavlink.MAV_SEVERITY_CRITICAL, text)
                self._text(mavlink.MAV_SEVERITY_CRITICAL, P.ARM_DENIED_HEALTH)
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            self.armed, self.armed_at, self.taken_off = True, self.clock, False
            self.fcs.reset()
            self._text(mavlink.MAV_SEVERITY_INFO, "Armed by external command")
            return mavlink.MAV_RESULT_ACCEPTED
        if not self.armed:
            return mavlink.MAV_RESULT_ACCEPTED
        if not self.landed and not forced:
            self._text(mavlink.MAV_SEVERITY_CRITICAL, P.DISARM_DENIED_NOT_LANDED)
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        self._disarm("external command")
        return mavlink.MAV_RESULT_ACCEPTED

    def _disarm(self, why: str) -> None:
        self.armed = False
        self._text(mavlink.MAV_SEVERITY_INFO, f"Disarmed by {why}")

    def _set_mode(self, base: int, main: int, sub: int, src) -> int:
        if not base & P.CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        wanted = P.custom_mode(main, sub if main == P.MAIN_AUTO else 0)
        if wanted == self.nav:
            return mavlink.MAV_RESULT_ACCEPTED
        if not self._can_run(wanted):
            if src[1] == MISSIONPLANNER:
                name = P.mode_name(wanted).replace("OFFBOARD", "Offboard")
                self._text(mavlink.MAV_SEVERITY_CRITICAL,
                           f"Switching to {name} is currently not available")
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        self._enter(wanted)
        return mavlink.MAV_RESULT_ACCEPTED

    def _enter(self, nav: int) -> None:
        e = self.est.est
        if nav in (NAV_LAND, NAV_LOITER):
            self.land_xy = (e.x, e.y)
            sp = self.sp
            sp.x, sp.y, sp.z, sp.yaw = e.x, e.y, e.z, e.psi
        self.nav = nav

    def _commander(self) -> None:
        """The checks a commander cycle makes: offboard loss, land detection, auto-disarm."""
        e = self.est.est
        on_ground = -e.z < LANDED_ALT_M and abs(e.vz) < LANDED_SPEED_M_S
        if not on_ground:
            self.landed, self.landed_since = False, self.clock
            if self.armed:
                self.taken_off = True
        elif not self.landed and self.clock - self.landed_since >= LANDED_S:
            self.landed = True
            self.landed_since = self.clock
        if not self.armed:
            return
        if self.nav == NAV_OFFBOARD and not self._offboard_signal():
            self._enter(NAV_LAND)
        if self.landed and self.taken_off and self.nav == NAV_LAND \
                and self.clock - self.landed_since >= P.COM_DISARM_LAND:
            self._disarm("landing")
        elif self.landed and not self.taken_off and self.clock - self.armed_at >= COM_DISARM_PRFLT:
            self._disarm("auto preflight disarming")

    def _control(self) -> None:
        """Rate controller, allocator and outputs on each gyro sample (PWMSim::updateOutputs)."""
        if self.armed:
            if self.nav == NAV_OFFBOARD:
                sp = self.offboard_sp
            else:
                sp = self.sp
                if self.nav == NAV_LAND:  # hold x, y; descend at MPC_LAND_SPEED
                    sp.x, sp.y = self.land_xy
                    sp.z, sp.vz = self.est.est.z, P.MPC_LAND_SPEED
                sp.vx = sp.vy = sp.ax = sp.ay = sp.az = sp.yaw_rate = 0.0
            self.fcs.update(self.est.est, sp, self.wrench)
            w = self.wrench
            self.mixer.mix(w.u_z, w.u_phi, w.u_theta, w.u_psi, self.motors)
            self.fcs.allocated(self.mixer.achieved)
        else:  # disarmed: the outputs at their disarmed value, 0 in HIL_ACTUATOR_CONTROLS
            self.motors[0] = self.motors[1] = self.motors[2] = self.motors[3] = 0.0
        self.outputs_at = self.clock
        if self.mode == "sitl":
            self._actuators()

    # -- what goes out ------------------------------------------------------------------------
    def _actuators(self) -> None:
        controls = [0.0] * 16
        controls[0:4] = self.motors
        if self.mode == "sitl":  # SimulatorMavlink::actuator_controls_from_outputs
            mode = 1 | (ARMED if self.armed else 0)
            flags = LOCKSTEP
        else:  # streams/HIL_ACTUATOR_CONTROLS.hpp
            mode = P.CUSTOM_MODE_ENABLED | HIL_MODE | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
            if self.nav in (NAV_LAND, NAV_LOITER):
                mode |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
            if self.armed:
                mode |= ARMED
            flags = P.QUAD_MOTOR_FLAGS
        self.counts["actuator_controls"] += 1
        self._send("sim", mavlink.MAVLink_hil_actuator_controls_message(
            int(round(self.outputs_at * 1e6)), controls, mode, flags))
        self.outputs_sent = self.outputs_at

    def _streams(self) -> None:
        now = self.clock
        if self.mode == "hitl":
            period = 1.0 / P.HITL_ACTUATOR_RATE_HZ
            due = self.due.setdefault("HIL_ACTUATOR_CONTROLS", now)
            if now >= due:
                self.due["HIL_ACTUATOR_CONTROLS"] = max(due + period, now)
                if self.outputs_at is not None and self.outputs_at != self.outputs_sent:
                    self._actuators()  # the stream sends only outputs it has not sent
        for name, hz in STREAMS[self.mode].items():
            due = self.due.setdefault(name, now)
            if now < due:
                continue
            self.due[name] = max(due + 1.0 / hz, now)
            msg = self._telemetry(name)
            if msg is not None:
                self._send("api", msg)

    def _telemetry(self, name: str):
        e, ms = self.est.est, int(self.clock * 1000) & 0xFFFFFFFF
        if name == "HEARTBEAT":
            base = P.CUSTOM_MODE_ENABLED | (HIL_MODE if self.mode == "hitl" else 0)
            if self.nav in (NAV_OFFBOARD, NAV_LAND, NAV_LOITER):
                base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED \
                    | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
            if self.armed:
                base |= ARMED
            state = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
            return mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, self.nav, state, 3)
        if not self.est.attitude_valid:
            return None
        if name == "ATTITUDE":
            return mavlink.MAVLink_attitude_message(ms, e.phi, e.theta, e.psi, e.p, e.q, e.r)
        if name == "LOCAL_POSITION_NED":  # only a valid estimate (LOCAL_POSITION_NED.hpp)
            if not self.est.position_valid:
                return None
            return mavlink.MAVLink_local_position_ned_message(ms, e.x, e.y, e.z, e.vx, e.vy,
                                                              e.vz)
        landed = (mavlink.MAV_LANDED_STATE_ON_GROUND if self.landed
                  else mavlink.MAV_LANDED_STATE_LANDING if self.nav == NAV_LAND
                  else mavlink.MAV_LANDED_STATE_IN_AIR)
        return mavlink.MAVLink_extended_sys_state_message(0, landed)

    def _text(self, severity: int, text: str) -> None:
        """streams/STATUSTEXT.hpp: 50 characters a message, a longer text in chunks of one
        ``id`` (counting from 0) and rising ``chunk_seq``, the last shorter than 50."""
        if self.clock - self.gcs_at > GCS_TIMEOUT_S:
            return  # STATUSTEXT goes out only while a GCS is connected
        for msg in statustext(severity, text, self.text_id):
            self._send("api", msg)
        self.text_id = (self.text_id + 1) & 0xFFFF

    def _param(self, name: str, index: int) -> None:
        names = list(PARAMS[self.mode])
        name = name.split("\x00", 1)[0]
        if index >= 0:
            if index >= len(names):
                return
            name = names[index]
        if name not in PARAMS[self.mode]:
            return  # PX4 answers nothing for a parameter it does not have
        value = PARAMS[self.mode][name]
        if isinstance(value, int):  # bytewise: the int32's bytes in the float field
            raw, ptype = struct.unpack("<f", struct.pack("<i", value))[0], \
                mavlink.MAV_PARAM_TYPE_INT32
        else:
            raw, ptype = value, mavlink.MAV_PARAM_TYPE_REAL32
        self._send("api", mavlink.MAVLink_param_value_message(
            name.encode(), raw, ptype, len(names), names.index(name)))


__all__ = ["MODES", "Px4Emulator"]
