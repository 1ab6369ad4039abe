"""Ground-station ports (``pil-run --gcs URL``, repeatable): the simulated vehicle as an
autopilot shows itself to QGroundControl, MAVSDK or MAVProxy, on MAVLink ports of its own
(docs/outputs.md).

Each port streams the vehicle (``vehicle.Vehicle``, PX4's GCS rates in simulated time) and
answers what a ground station asks: HEARTBEAT-based discovery, COMMAND_LONG / COMMAND_INT with
COMMAND_ACK (REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES, SET_MESSAGE_INTERVAL and
GET_MESSAGE_INTERVAL carried out; commands that would steer the vehicle refused), the mission
protocol (the scenario's reference as a read-only mission), the parameter protocol (the
parameters the autopilot reported, read-only: a gain is set on the autopilot before its
flight, never here) and TIMESYNC. Ports are read once a step without waiting; nothing a
ground station sends reaches the simulator link, and a port that fails is closed, the flight
flying on.
"""

from __future__ import annotations

from mavhil import mavlink
from mavhil.codec import pack_message
from mavhil.contract import FW_COMPID, FW_SYSID
from mavhil.framing import refusal, statustext
from mavhil.params import FCS_ID, PARAM_ID_LEN, PARAM_TYPE, RATE_HZ, char_field
from mavhil.ports import MavlinkPort, check_gcs_url

from . import __version__
from .errors import ConfigError
from .outputs import Flight, Output
from .vehicle import (
    END_SEVERITY,
    END_STATE,
    OFFBOARD,
    STREAM_HZ,
    Schedule,
    Vehicle,
    mission,
    mission_item,
    new_mav,
)

# commands that would take the vehicle from the scenario: refused, and the user told why
STEERING = frozenset(getattr(mavlink, name) for name in (
    "MAV_CMD_COMPONENT_ARM_DISARM", "MAV_CMD_DO_SET_MODE", "MAV_CMD_NAV_TAKEOFF",
    "MAV_CMD_NAV_LAND", "MAV_CMD_NAV_RETURN_TO_LAUNCH", "MAV_CMD_NAV_LOITER_UNLIM",
    "MAV_CMD_DO_REPOSITION", "MAV_CMD_MISSION_START", "MAV_CMD_DO_SET_HOME",
    "MAV_CMD_DO_CHANGE_SPEED", "MAV_CMD_DO_FLIGHTTERMINATION", "MAV_CMD_DO_MOTOR_TEST",
    "MAV_CMD_DO_PAUSE_CONTINUE", "MAV_CMD_NAV_GUIDED_ENABLE", "MAV_CMD_DO_SET_MISSION_CURRENT",
    "MAV_CMD_PREFLIGHT_CALIBRATION", "MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN",
    "MAV_CMD_DO_ORBIT", "MAV_CMD_DO_CHANGE_ALTITUDE"))
# messages that would steer the vehicle: dropped and counted
STEERING_MESSAGES = frozenset((
    "SET_MODE", "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
    "SET_ATTITUDE_TARGET", "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "SET_ACTUATOR_CONTROL_TARGET",
    "SET_GPS_GLOBAL_ORIGIN", "MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT",
    "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST", "PARAM_SET"))
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
READ_ONLY = ("pil-bench: the scenario flies this vehicle; {what} refused (set a gain on the "
             "autopilot before its flight: pil-fw --gcs, --param)")


def check_urls(urls: list[str]) -> list[str]:
    """--gcs values, each a pymavlink connection string (ConfigError naming the bad one)."""
    for url in urls:
        try:
            check_gcs_url(url)
        except ValueError as err:
            raise ConfigError("--gcs", str(err)) from None
    return list(urls)


def param_table(reported: dict | str) -> list[tuple[str, float]]:
    """What the bench's ports answer to the parameter protocol: the parameters the autopilot
    reported, then FW_FCS_ID and FW_RATE_HZ, in the order it reported them (none if it
    reported none)."""
    if not isinstance(reported, dict):
        return []
    table = list(reported["params"].items())
    if reported.get("fcs_id") is not None:
        table.append((FCS_ID, float(reported["fcs_id"])))
    if reported.get("rate_hz") is not None:
        table.append((RATE_HZ, float(reported["rate_hz"])))
    return table


def _version(text: str) -> int:
    """MAVLink's flight_sw_version: major, minor, patch, type (255: a release)."""
    parts = [int(p) if p.isdigit() else 0 for p in text.split(".")[:3]] + [0, 0, 0]
    return (parts[0] << 24) | (parts[1] << 16) | (parts[2] << 8) | 255


class GcsLink:
    """One ground station's port: its own MAVLink channel (sequence numbers), stream rates and
    counts."""

    def __init__(self, url: str, out: GcsOutput) -> None:
        self.url, self.out = url, out
        self.port = MavlinkPort(url, *out.ids)
        self.mav = new_mav()
        self.parser = new_mav()
        self.schedule = Schedule(STREAM_HZ)
        self.told: set[str] = set()  # refusals the user was already told of, by kind

    def send(self, msgs: list) -> None:
        if msgs:
            self.port.send(b"".join(pack_message(m, self.mav) for m in msgs))

    def poll(self, v: dict) -> None:
        """Answer whatever the ground station sent since the last step."""
        data = self.port.recv()
        if not data:
            return
        msgs = self.parser.parse_buffer(data) or []
        out = []
        for msg in msgs:
            out += self.answer(msg, v)
        self.send(out)

    def answer(self, msg, v: dict) -> list:
        counts = self.out.received
        if refusal(msg):
            counts["refused_frames"] = counts.get("refused_frames", 0) + 1
            return []
        mtype = msg.get_type()
        counts[mtype] = counts.get(mtype, 0) + 1
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.mav.srcSystem):
            return []
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if mtype in ("COMMAND_LONG", "COMMAND_INT"):
            return self.command(msg, src, v)
        if mtype == "PARAM_REQUEST_LIST":
            table = self.out.params
            return [self.out.param_value(table, i) for i in range(len(table))]
        if mtype == "PARAM_REQUEST_READ":
            i = self.out.param_index(char_field(msg.param_id), msg.param_index)
            return [] if i is None else [self.out.param_value(self.out.params, i)]
        if mtype in ("MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST"):
            return self.mission(mtype, msg, src)
        if mtype == "TIMESYNC" and msg.tc1 == 0:  # a request: answered with our clock (ns)
            return [mavlink.MAVLink_timesync_message(int(round(v["t"] * 1e9)), msg.ts1)]
        if mtype in STEERING_MESSAGES:
            self.out.refused += 1
            return self.refuse(mtype, msg, src)
        return []

    def refuse(self, mtype: str, msg, src: tuple) -> list:
        out = []
        if mtype == "PARAM_SET":  # the protocol's answer: the value still in force
            i = self.out.param_index(char_field(msg.param_id), -1)
            if i is not None:
                out.append(self.out.param_value(self.out.params, i))
        elif mtype.startswith("MISSION_"):
            out.append(mavlink.MAVLink_mission_ack_message(
                src[0], src[1], mavlink.MAV_MISSION_DENIED, getattr(msg, "mission_type", 0)))
        elif mtype == "SET_MODE":
            out.append(mavlink.MAVLink_command_ack_message(
                mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_RESULT_DENIED, 0, 0, *src))
        return out + self.tell(mtype, "parameters are read-only here" if mtype == "PARAM_SET"
                               else mtype)

    def tell(self, kind: str, what: str) -> list:
        if kind in self.told:
            return []
        self.told.add(kind)
        return self.out.text(mavlink.MAV_SEVERITY_WARNING, READ_ONLY.format(what=what))

    def command(self, msg, src: tuple, v: dict) -> list:
        cmd, p1, p2 = msg.command, msg.param1, msg.param2
        result, extra = mavlink.MAV_RESULT_UNSUPPORTED, []
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            reply = self.out.requested(int(p1), v)
            result = mavlink.MAV_RESULT_ACCEPTED if reply is not None else \
                mavlink.MAV_RESULT_UNSUPPORTED
            extra = [] if reply is None else [reply]
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            result, extra = mavlink.MAV_RESULT_ACCEPTED, [self.out.autopilot_version()]
        elif cmd in (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL):
            name = self.out.stream_name(int(p1))
            if name is None:
                result = mavlink.MAV_RESULT_DENIED
            else:
                if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:  # us; -1 stops it, 0 default
                    self.schedule.set_rate(name, 0.0 if p2 < 0 else STREAM_HZ[name] if p2 == 0
                                           else 1e6 / p2)
                hz = self.schedule.rates[name]
                extra = [mavlink.MAVLink_message_interval_message(
                    int(p1), int(round(1e6 / hz)) if hz > 0 else -1)]
                result = mavlink.MAV_RESULT_ACCEPTED
        elif cmd in STEERING:
            self.out.refused += 1
            result = mavlink.MAV_RESULT_DENIED
            extra = self.tell("command", "commands are")
        ack = mavlink.MAVLink_command_ack_message(cmd, result, 0, 0, *src)
        return [ack] + extra

    def mission(self, mtype: str, msg, src: tuple) -> list:
        kind = getattr(msg, "mission_type", mavlink.MAV_MISSION_TYPE_MISSION)
        items = self.out.mission if kind == mavlink.MAV_MISSION_TYPE_MISSION else []
        if mtype == "MISSION_REQUEST_LIST":
            return [mavlink.MAVLink_mission_count_message(src[0], src[1], len(items), kind)]
        if not 0 <= msg.seq < len(items):
            return [mavlink.MAVLink_mission_ack_message(
                src[0], src[1], mavlink.MAV_MISSION_INVALID_SEQUENCE, kind)]
        return [mission_item(msg.seq, items[msg.seq], src,
                             as_int=mtype == "MISSION_REQUEST_INT")]


class GcsOutput(Output):
    """The bench's ground-station ports, one ``GcsLink`` per connection string."""

    name = "gcs"

    def __init__(self, urls: list[str]) -> None:
        self.urls = check_urls(urls)
        self.links: list[GcsLink] = []
        self.received: dict[str, int] = {}  # by message type, over every port
        self.refused = 0  # commands and messages that would have steered the vehicle
        self.ids = (FW_SYSID, FW_COMPID)  # the vehicle is the autopilot's system
        self.text_id = 0  # STATUSTEXT.id of the last text (0 would say "the only chunk")

    def start(self, flight: Flight) -> None:
        self.flight = flight
        self.mission = mission(flight)
        self.vehicle = Vehicle(flight, self.mission)
        self.params = param_table(flight.reported)
        self.t_index = flight.columns.index("t")
        self.links = [GcsLink(url, self) for url in self.urls]
        hello = self.text(mavlink.MAV_SEVERITY_INFO, f"pil-bench: {flight.title}, "
                          f"{flight.pace}: following the scenario (Offboard)")
        for link in self.links:
            link.send(hello)

    def text(self, severity: int, text: str) -> list:
        """STATUSTEXTs of ``text``, whole: in chunks of a new id when longer than 50 bytes."""
        self.text_id = self.text_id % 0xFFFF + 1
        return statustext(severity, text, self.text_id)

    def step(self, row: list) -> None:
        vehicle = self.vehicle
        vehicle.count(row)
        v = vehicle.values(row)
        for link in self.links:
            link.poll(v)
            due = link.schedule.due(v["t"])
            if due:
                link.send([vehicle.message(n, v) for n in due])

    def end(self, status: str, reason: str) -> None:
        text = f"pil-bench: {status}: {reason}"
        severity = END_SEVERITY.get(status, mavlink.MAV_SEVERITY_CRITICAL)
        last = self.vehicle.heartbeat(False, OFFBOARD, END_STATE.get(status,
                                                                     mavlink.MAV_STATE_CRITICAL))
        bye = self.text(severity, text)
        for link in self.links:
            link.send(bye + [last])
            link.port.close()

    def summary(self) -> dict:
        return {"ports": self.urls, "received": dict(sorted(self.received.items())),
                "refused": self.refused,
                "sent_bytes": sum(link.port.sent for link in self.links)}

    # -- what the ports answer --------------------------------------------------------------
    def param_index(self, name: str, index: int) -> int | None:
        table = self.params
        if index >= 0:
            return index if index < len(table) else None
        for i, (n, _) in enumerate(table):
            if n == name[:PARAM_ID_LEN]:
                return i
        return None

    def param_value(self, table: list, i: int):
        name, value = table[i]
        return mavlink.MAVLink_param_value_message(name.encode(), value, PARAM_TYPE, len(table),
                                                   i)

    def stream_name(self, msg_id: int) -> str | None:
        for name in STREAM_HZ:
            if getattr(mavlink, f"MAVLINK_MSG_ID_{name}") == msg_id:
                return name
        return None

    def requested(self, msg_id: int, v: dict):
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self.autopilot_version()
        name = self.stream_name(msg_id)
        return None if name is None else self.vehicle.message(name, v)

    def autopilot_version(self):
        sw = _version(__version__)
        return mavlink.MAVLink_autopilot_version_message(
            CAPABILITIES, sw, sw, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)
