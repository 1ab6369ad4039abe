"""The numbers both ends of the link agree on (docs/link.md): who is who, which bits mean what,
how the controller's internals travel, how often the handshake and the heartbeat repeat."""

from __future__ import annotations

import secrets

from . import mavlink

HOST_SYSID, HOST_COMPID = 250, 1  # the simulator
FW_SYSID, FW_COMPID = 1, mavlink.MAV_COMP_ID_AUTOPILOT1  # the autopilot

# PX4's HIL_SENSOR groups: accel 0x7, gyro 0x38, mag 0x1C0, baro (abs, alt, temp) 0x1A00,
# diff 0x400. The host sets them all in every step.
FIELDS_ALL = 0x7 | 0x38 | 0x1C0 | 0x1A00 | 0x400
# SET_POSITION_TARGET_LOCAL_NED: position, velocity, acceleration, yaw and yaw rate are all set:
# no POSITION_TARGET_TYPEMASK bit ignores any of them.
TARGET_TYPEMASK = 0

# HIL_ACTUATOR_CONTROLS.mode: HIL always, armed once the estimator has everything it needs.
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
HIL_MODE = mavlink.MAV_MODE_FLAG_HIL_ENABLED
ARMED_MODE = ARMED | HIL_MODE
# HIL_ACTUATOR_CONTROLS.flags: the answer belongs to the HIL_SENSOR whose time_usec it echoes.
LOCKSTEP = mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP

# DEBUG_FLOAT_ARRAY (name = controller, array_id counting from 0) carries the controller's
# internal signals in the order of its ``internals``, this many per array. Unused slots of the
# last array are NaN, "no signal", not 0: pymavlink strips a MAVLink 2 payload's trailing zero
# bytes one at a time in Python, which for a 12-signal array is 184 bytes and doubled the cost
# of packing it (19 -> 9 us per array, timeit on this machine).
DEBUG_ARRAY_LEN = 58
NO_SIGNAL = float("nan")
DEBUG_NAME_LEN = 10  # DEBUG_FLOAT_ARRAY.name is char[10]

HANDSHAKE_RESEND_S = 0.25  # HEARTBEAT and the origin, again, until the autopilot answers
HEARTBEAT_PERIOD_S = 1.0  # both ways, in wall-clock time, once shaken hands

# STATUSTEXT (severity WARNING) an autopilot sends, at most once a second, to a simulator it does
# not hear because it is locked to another one (docs/link.md, "One session per autopilot start").
LOCKED_TEXT = "autopilot locked to another simulator"
LOCKED_NOTICE_S = 1.0

# The session's time base (docs/link.md, "One control step"): the host draws T0 per run,
# uniform over whole microseconds in [2^40, 2^52) (13 days to 143 years: never 0, never near
# uint64's end, exact in a float64), and step k carries time_usec = T0 + round(k 1e6 / rate).
# The autopilot echoes it; an answer whose time_usec is not one of this session's steps is
# refused, so the answers recorded from another session cannot stand in for this one's.
TIME_BASE_MIN, TIME_BASE_MAX = 2**40, 2**52


def new_time_base() -> int:
    return TIME_BASE_MIN + secrets.randbelow(TIME_BASE_MAX - TIME_BASE_MIN)


def step_usec(time_base: int, k: int, rate: float) -> int:
    """time_usec of step k."""
    return time_base + round(k * 1e6 / rate)


def step_of(time_base: int, time_usec: int, rate: float) -> int | None:
    """The step k whose time_usec this is, or None if it is none of the session's."""
    if time_usec < time_base:
        return None
    k = round((time_usec - time_base) * rate / 1e6)
    return k if step_usec(time_base, k, rate) == time_usec else None


def may_be_simulator(heartbeat) -> bool:
    """Whether a HEARTBEAT may come from the simulator the autopilot is to take as its peer: a
    ground station's (type MAV_TYPE_GCS: QGroundControl, MAVSDK, MAVProxy) never does."""
    return heartbeat.type != mavlink.MAV_TYPE_GCS


# Optional (docs/link.md, "the autopilot's instruction budget"): before HIL_ACTUATOR_CONTROLS, a
# DEBUG_FLOAT_ARRAY of this name (array_id 0) with the instructions the step cost the autopilot:
# data[0] parsing, data[1] the control law, data[2] packing; the other slots NaN.
BUDGET_ARRAY = "fw_budget"
