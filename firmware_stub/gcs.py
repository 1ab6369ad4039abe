"""pil-fw's ground-station port (``pil-fw --gcs URL``): a MAVLink instance of its own beside the
simulator's, as PX4 keeps its GCS link apart from its simulator link.

On it the autopilot sends its HEARTBEAT (1 Hz; armed while it flies) and answers the parameter
protocol: PARAM_REQUEST_LIST and PARAM_REQUEST_READ always, PARAM_SET only before a simulator
has shaken hands (between flights: once the simulator has read what it flies, its gains stay;
refusals answered with the value in force and counted as ``param_set_in_session``, or
``param_set_in_flight``). A COMMAND_LONG or COMMAND_INT is answered COMMAND_ACK unsupported.
Nothing received here reaches the simulator's channel: this port has its own parser and
sequence numbers, and never steers the controller.
"""

from __future__ import annotations

from mavhil import mavlink
from mavhil.contract import FW_COMPID, FW_SYSID, HIL_MODE
from mavhil.framing import frame, refusal

PARAMS = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")


class GcsChannel:
    """The ground station's side of one endpoint: bytes in, bytes out."""

    def __init__(self, endpoint) -> None:
        self.ep = endpoint
        self.mav = mavlink.MAVLink(None, srcSystem=FW_SYSID, srcComponent=FW_COMPID)
        self.mav.robust_parsing = True
        self.received = 0  # messages taken from ground stations

    def heartbeat(self) -> bytes:
        flying = self.ep.steps > 0
        state = mavlink.MAV_STATE_ACTIVE if flying else mavlink.MAV_STATE_STANDBY
        base = HIL_MODE | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if flying else 0)
        return frame(self.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR,
                                               mavlink.MAV_AUTOPILOT_GENERIC, base, 0, state),
                     self.mav)

    def receive(self, data: bytes) -> bytes:
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # a frame robust parsing let through: the buffer is dropped
            return b""
        out = []
        for msg in msgs:
            if refusal(msg):
                continue
            self.received += 1
            mtype = msg.get_type()
            if getattr(msg, "target_system", FW_SYSID) not in (0, FW_SYSID):
                continue
            if mtype in PARAMS:
                out.append(self.ep._param(mtype, msg, self.mav, from_gcs=True))
            elif mtype in ("COMMAND_LONG", "COMMAND_INT"):
                out.append(frame(self.mav.command_ack_encode(
                    msg.command, mavlink.MAV_RESULT_UNSUPPORTED, 0, 0, msg.get_srcSystem(),
                    msg.get_srcComponent()), self.mav))
        return b"".join(out)
