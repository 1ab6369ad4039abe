"""The direct link's session: the step's values handed to the in-process autopilot as each
message's payload struct carries them (pil_bench.link.direct says what crosses and what is
skipped). Apart from DirectLink so that naming the link (pil-run --help) imports no MAVLink."""

from __future__ import annotations

import operator
import struct
import time

from mavhil.contract import LOCKSTEP, new_time_base, step_usec
from mavhil.params import float32_decimal, identity_text, param_list, parse_identity

from ..errors import LinkError
from ..hil import GPS, SENSOR, STATE, TARGET, HostEncoder
from ..session import Answer
from .direct import DirectLink

CONTROLS = struct.Struct("<16f")  # HIL_ACTUATOR_CONTROLS.controls: float[16]


def wire(msg, fields: tuple) -> None:
    """``msg`` holds ``fields`` (in the order of its class's fields) as its frame carries them:
    packed by its payload struct in the wire order (``ordered_fieldnames``) and unpacked again,
    arrays regrouped by their lengths."""
    names, get, arrays = _LAYOUTS.get(type(msg)) or _layout(type(msg))
    struct_ = msg.unpacker
    if not arrays:
        msg.__dict__.update(zip(names, struct_.unpack(struct_.pack(*get(fields)))))
        return
    flat = []
    for v, n in zip(get(fields), arrays):
        if n:
            flat.extend(v)
        else:
            flat.append(v)
    values = struct_.unpack(struct_.pack(*flat))
    i = 0
    for name, n in zip(names, arrays):
        if n:
            setattr(msg, name, list(values[i:i + n]))
            i += n
        else:
            setattr(msg, name, values[i])
            i += 1


_LAYOUTS: dict = {}


def _layout(cls) -> tuple:
    """(wire-order field names, a getter of them from the fields in the class's order, their
    array lengths or () if none)."""
    names = tuple(cls.ordered_fieldnames)
    lengths = tuple(cls.array_lengths)
    order = [cls.fieldnames.index(n) for n in names]
    _LAYOUTS[cls] = (names, operator.itemgetter(*order), lengths if any(lengths) else ())
    return _LAYOUTS[cls]


def float32(values) -> list:
    """Each value rounded to float32, as a float field of a frame carries it."""
    return list(struct.unpack(f"<{len(values)}f", struct.pack(f"<{len(values)}f", *values)))


class DirectSession:
    """HostSession's part in a flight (handshake, parameters, one exchange per step), on the
    endpoint's values."""

    retries_used = rejected = stale = frames_in = 0

    def __init__(self, link: DirectLink, recorder, rate: float = 25.0) -> None:
        self.link = link
        self.recorder = recorder
        self.encoder = DirectEncoder()
        self.peer_heartbeats = 0
        self._answer: Answer | None = None
        self.rate = rate
        self.time_base = new_time_base()  # step k's time_usec, as HostSession's (docs/link.md)

    def stamp(self, k: int) -> int:
        """time_usec of step k in this session."""
        return step_usec(self.time_base, k, self.rate)

    def handshake(self, origin, timeout: float = 15.0) -> None:
        """The origin, as SET_GPS_GLOBAL_ORIGIN carries it (int32 1e-7 deg, mm)."""
        lat, lon, alt = origin
        self.link.endpoint.estimator.on_origin(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                               int(round(alt * 1000)))
        self.peer_heartbeats = 1

    def parameters(self, to_set: dict | None = None) -> dict:
        """What the autopilot reports over the parameter protocol (session.HostSession's
        dict), from its own table: each value as its PARAM_VALUE's float32 carries it."""
        if to_set:
            raise LinkError("--link direct flies the loopback autopilot, started with its "
                            "parameters: nothing to PARAM_SET")
        ep = self.link.endpoint
        table = param_list(ep.fcs.params, ep.fcs_id, 1.0 / ep.dt)
        values = float32([v for _, v in table])
        named = {name: float32_decimal(v) for (name, _), v in zip(table, values)}
        text = identity_text(ep.controller, ep.fcs.param_set, ep.impl)
        return {"identity": parse_identity(text), "statustext": text,
                "params": {k: named[k] for k, _ in table[:-2]},
                "fcs_id": int(named[table[-2][0]]), "rate_hz": named[table[-1][0]],
                "param_count": len(table), "missing": [], "requests": 0}

    def send_step(self, msgs, meanwhile=None) -> float:
        """The step's messages to the autopilot, which answers at once; ``meanwhile``
        (HostSession.send_step's) first, as over inproc: nothing overlaps in one process."""
        if meanwhile is not None:
            meanwhile()
        t_send = time.perf_counter()
        ep = self.link.endpoint
        gps, state, target, sensor = msgs
        est = ep.estimator
        est.on_gps(gps)
        est.on_attitude(state)
        est.on_target(target)
        ep.sensor(sensor)
        mode = ep.control(sensor.time_usec)
        internals = float32(ep.internals) if ep.internals else []
        controls = CONTROLS.unpack(CONTROLS.pack(*ep.controls))
        self._answer = Answer(controls, mode, LOCKSTEP, internals, time.perf_counter())
        return t_send

    def wait_answer(self, time_usec: int, deadline: float) -> Answer | None:
        ans, self._answer = self._answer, None
        return ans

    def exchange_lockstep(self, time_usec: int, msgs, meanwhile=None) -> tuple[Answer, float]:
        t_send = self.send_step(msgs, meanwhile)
        return self.wait_answer(time_usec, 0.0), t_send

    # nothing crosses but the endpoint's values: nothing is refused, nothing floods, nothing is
    # signed (HostSession's counterparts, for run.json and the failsafe's reason)
    def rejections(self) -> dict:
        return {}

    def refused_sources(self) -> list:
        return []

    def flood(self) -> dict:
        return {"flooded": False, "refused": 0, "heard": 0, "by": []}

    def flooded_by(self) -> str:
        return ""

    def save_stamps(self) -> None:
        return None

    def heard(self) -> str:
        return ""


class DirectEncoder(HostEncoder):
    """The host's messages as pymavlink's message objects, one per type refilled each step with
    the fields HostEncoder packs as their frames carry them (wire), never framed."""

    def __init__(self) -> None:
        super().__init__()
        self.msgs = tuple(p.cls(*[0] * len(p.cls.fieldnames)) for p in (GPS, STATE, TARGET, SENSOR))

    def step(self, time_usec: int, m, ref_pos, ref_vel, ref_acc, ref_yaw: float,
             ref_yaw_rate: float) -> tuple:
        msgs = self.msgs
        for msg, fields in zip(msgs, self.fill(time_usec, m, ref_pos, ref_vel, ref_acc, ref_yaw,
                                               ref_yaw_rate)):
            wire(msg, fields)
        return msgs
