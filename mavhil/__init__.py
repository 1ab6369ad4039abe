"""mavhil: the MAVLink HIL contract that the bench (``pil_bench``) and every autopilot
(``firmware_stub``, the C firmware of ``firmware/``, a Pixhawk) speak, owned by neither side.
docs/link.md says it in prose; this package is its executable form. It imports pymavlink and the
standard library only (pyserial when a serial port is opened).

- ``mavhil.mavlink``: the dialect, MAVLink 2 common, through pymavlink;
- ``contract``: system and component ids, HIL_SENSOR's fields_updated groups, the mode and flag
  bits, the DEBUG_FLOAT_ARRAY layout, the handshake's and heartbeat's periods;
- ``params``: the parameters an autopilot reports after the handshake;
- ``framing``: packing with sequence numbers, packing again, what both ends refuse;
- ``signing``: MAVLink 2 signing keys, set up the same way on both sides;
- ``ports``: waiting for a readable descriptor, and the autopilot's UDP and serial ports;
- ``cache``: the folder where the bench's tools keep what they make once (builds, samples).
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

__all__ = ["mavlink"]


def __getattr__(name: str):
    """``mavhil.mavlink``, imported when first asked for: a command that never touches a MAVLink
    byte (``pil-run --help``) does not pay for pymavlink's dialect."""
    if name == "mavlink":
        from pymavlink.dialects.v20 import common

        globals()["mavlink"] = common
        return common
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
