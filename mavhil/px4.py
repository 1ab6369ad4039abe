"""Stock PX4's side of HIL and of its MAVLink command interface, as PX4's own source states it.
The bench's ``px4`` profile (pil_bench/autopilot/px4.py) speaks to it and the PX4 emulation
(``pil-fw --behave px4-hitl|px4-sitl``, firmware_stub/px4.py) imitates it; docs/pixhawk.md says
which file and function each number comes from. Paths are PX4-Autopilot's.
"""

from __future__ import annotations

from . import mavlink

# src/modules/commander/px4_custom_mode.h: enum PX4_CUSTOM_MAIN_MODE, PX4_CUSTOM_SUB_MODE_AUTO.
MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD = 1, 2, 3, 4, 5, 6
MAIN_STABILIZED = 7
SUB_AUTO_READY, SUB_AUTO_TAKEOFF, SUB_AUTO_LOITER, SUB_AUTO_MISSION = 1, 2, 3, 4
SUB_AUTO_RTL, SUB_AUTO_LAND = 5, 6
MAIN_NAMES = {MAIN_MANUAL: "MANUAL", MAIN_ALTCTL: "ALTCTL", MAIN_POSCTL: "POSCTL",
              MAIN_AUTO: "AUTO", MAIN_ACRO: "ACRO", MAIN_OFFBOARD: "OFFBOARD",
              MAIN_STABILIZED: "STABILIZED"}
AUTO_NAMES = {SUB_AUTO_READY: "READY", SUB_AUTO_TAKEOFF: "TAKEOFF", SUB_AUTO_LOITER: "LOITER",
              SUB_AUTO_MISSION: "MISSION", SUB_AUTO_RTL: "RTL", SUB_AUTO_LAND: "LAND"}


def custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode of a PX4 mode: union px4_custom_mode {uint16 reserved; uint8
    main_mode; uint8 sub_mode}, little-endian."""
    return (main << 16) | (sub << 24)


def split_mode(custom: int) -> tuple[int, int]:
    """(main_mode, sub_mode) of a HEARTBEAT.custom_mode."""
    return (custom >> 16) & 0xFF, (custom >> 24) & 0xFF


def mode_name(custom: int) -> str:
    """"OFFBOARD", "AUTO.LAND", ... as QGroundControl names PX4's modes."""
    main, sub = split_mode(custom)
    name = MAIN_NAMES.get(main, f"main {main}")
    if main == MAIN_AUTO:
        name += "." + AUTO_NAMES.get(sub, str(sub))
    return name


# Commander::handle_command, VEHICLE_CMD_COMPONENT_ARM_DISARM: param2 = 21196 skips the checks
# (arming) or the landed test (disarming).
FORCE = 21196.0
# MAV_CMD_DO_SET_MODE: param1 = base mode with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 the
# custom main mode, param3 the sub mode (Commander::handle_command, VEHICLE_CMD_DO_SET_MODE).
CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

# SITL ports. ROMFS/px4fmu_common/init.d-posix/px4-rc.simulator: simulator_mavlink start -c
# $((4560+px4_instance)), PX4 the TCP client (SimulatorMavlink::run). px4-rc.mavlink: the API /
# offboard link, PX4 listening on UDP 14580 and sending to 14540.
SIM_TCP_PORT = 4560
API_PX4_PORT = 14580
API_HOST_PORT = 14540

# SimulatorMavlink::request_hil_state_quaternion: MAV_CMD_SET_MESSAGE_INTERVAL, param1 = 115,
# param2 = 5000 us (ground truth at 200 Hz), sent once connected.
HIL_STATE_QUATERNION_INTERVAL_US = 5000.0
# Mavlink::set_hil_enabled: HIL_ACTUATOR_CONTROLS streamed at 200 Hz once HIL is on (SYS_HITL),
# on links faster than 5000 B/s.
HITL_ACTUATOR_RATE_HZ = 200.0
# px4-rc.simulator: "Simulator IMU data provided at 250 Hz" (IMU_INTEG_RATE 250; jMAVSim -r 250).
SIM_IMU_RATE_HZ = 250.0
# SimulatorMavlink::actuator_controls_from_outputs: flags |= 1 with ENABLE_LOCKSTEP_SCHEDULER.
# streams/HIL_ACTUATOR_CONTROLS.hpp (HITL): flags bit i set when HIL_ACT_FUNCi is a motor, so
# on a quadrotor bit 0 is motor 1, not lockstep (contract.LOCKSTEP, the same bit).
QUAD_MOTOR_FLAGS = 0b1111

# src/modules/commander/commander_params.c: COM_OF_LOSS_T (offboard signal timeout, s),
# COM_DISARM_LAND (auto-disarm after landing, s). mc_pos_control: MPC_LAND_SPEED (m/s).
COM_OF_LOSS_T = 1.0
COM_DISARM_LAND = 2.0
MPC_LAND_SPEED = 0.7
# src/modules/ekf2/EKF/aid_sources/gnss/gnss_checks.hpp, GnssChecks::Params: a GNSS fix is
# used once it has passed these for min_health_time_us (10 s).
GPS_REQ_FIX, GPS_REQ_NSATS, GPS_REQ_EPH_M, GPS_REQ_EPV_M = 3, 6, 3.0, 5.0
GPS_MIN_HEALTH_S = 10.0

# Commander::arm / disarm, the words a refusal is sent with (STATUSTEXT, severity CRITICAL).
ARM_DENIED_HEALTH = "Arming denied: Resolve system health failures first"
DISARM_DENIED_NOT_LANDED = "Disarming denied: not landed"
# The parameter that puts PX4 in HITL (1) or not (0): read back before a HITL flight.
SYS_HITL = "SYS_HITL"

