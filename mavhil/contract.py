"""The numbers both ends of the link agree on (docs/link.md): who is who, which bits mean what,
how the controller's internals travel, how often the handshake and the heartbeat repeat."""

from __future__ import annotations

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

# Optional (docs/link.md, "the autopilot's instruction budget"): before HIL_ACTUATOR_CONTROLS, a
# DEBUG_FLOAT_ARRAY of this name (array_id 0) with the instructions the step cost the autopilot:
# data[0] parsing, data[1] the control law, data[2] packing; the other slots NaN.
BUDGET_ARRAY = "fw_budget"
