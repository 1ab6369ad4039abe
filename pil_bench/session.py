"""The host's MAVLink session over a link: handshake, the parameters the autopilot reports, one
exchange per control step, heartbeats. The rules are mavhil's (docs/link.md).

Parameters (``parameters``, right after the handshake): PARAM_SET for each value the host must
give an external autopilot, each confirmed by the PARAM_VALUE it answers; then
PARAM_REQUEST_LIST, collecting the identity STATUSTEXT and the PARAM_VALUEs until the line has
been quiet ``PARAM_QUIET_S``, and PARAM_REQUEST_READ for each index still missing, up to
``PARAM_TRIES`` rounds. An autopilot that answers none of it is recorded as "not reported".

Pacing:
- lockstep: the host waits for the HIL_ACTUATOR_CONTROLS whose echoed time_usec matches the step;
  if none comes within ``answer_timeout`` it sends the step again (a counted retry); after
  ``retries`` retries the controller is declared silent and the run ends.
- realtime: each step's answer must arrive by its deadline; a late or missing answer is a counted
  miss and the previous command holds.

Who is heard: only frames that pymavlink parses as MAVLink 2 of the common dialect, from the
autopilot's system and component id (and, on UDP, from its address: the link drops the rest);
with a signing key, only frames signed with it, newer than any seen in an earlier session
(mavhil.signing.SigningStamps); and only answers to this session's steps, whose time_usec
counts from a time base drawn for this run (mavhil.contract.new_time_base). Everything else is
counted in ``rejected`` by reason (garbage_bytes, bad_frames, mavlink1, unknown_message,
foreign_id, unsigned, bad_signature, replayed, replayed_session) and in ``refused`` by source,
and when the autopilot falls silent the error says what was heard instead.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from mavhil import mavlink
from mavhil.codec import parse_buffer
from mavhil.contract import (
    BUDGET_ARRAY,
    FW_COMPID,
    FW_SYSID,
    HANDSHAKE_RESEND_S,
    HEARTBEAT_PERIOD_S,
    HOST_COMPID,
    LOCKED_TEXT,
    new_time_base,
    step_of,
    step_usec,
)
from mavhil.framing import drop_partial, frame, refusal, repack
from mavhil.params import (
    FCS_ID,
    PARAM_TYPE,
    RATE_HZ,
    char_field,
    float32_decimal,
    parse_identity,
)
from mavhil.signing import SigningStamps, enable
from mavhil.sources import RefusedSources, frame_ids

from .errors import LinkError
from .hil import HostEncoder, parser
from .link import Link

PARAM_FIRST_S = 0.5  # s to wait for the first answer to a parameter request
PARAM_QUIET_S = 0.2  # s without a new PARAM_VALUE: what has not come is asked again
PARAM_TRIES = 4  # rounds of requests before the parameters are taken as they came
NOT_REPORTED = "not reported"
# The link is "flooded" when more units (datagrams from other addresses, frames refused) were
# refused than the autopilot's frames were heard, and at least this many.
FLOOD_MIN = 100

REASONS = {"garbage_bytes": "bytes of garbage", "bad_frames": "corrupt frames",
           "mavlink1": "MAVLink 1 frames (the bench speaks MAVLink 2)",
           "unknown_message": "frames of an unknown message (another dialect?)",
           "foreign_id": "frames from another system/component id",
           "unsigned": "unsigned frames", "bad_signature": "frames with a wrong signature",
           "replayed": "signed frames replayed (timestamp not newer than one already seen, "
                       "in this session or an earlier one)",
           "replayed_session": "answers to steps this session never sent (replayed from "
                               "another session)",
           "foreign_address": "datagrams from another address",
           "foreign_dropped": "datagrams from another address the system dropped unread (the "
                              "bench's socket for them was full)"}


@dataclass
class Answer:
    controls: tuple  # 16 floats of HIL_ACTUATOR_CONTROLS
    mode: int
    flags: int
    internals: list  # floats of DEBUG_FLOAT_ARRAY for this step (may be empty)
    t_recv: float  # perf_counter when the answer was complete
    budget: list = field(default_factory=list)  # mavhil's BUDGET_ARRAY (link/qemu.py), if sent
    whole: bool = True  # False: the link lost some of the DEBUG_FLOAT_ARRAYs sent before it


class HostSession:
    def __init__(self, link: Link, recorder, answer_timeout: float = 0.2, retries: int = 10,
                 signing_key: bytes | None = None, rate: float = 25.0,
                 signing_stamps: SigningStamps | None = None, component: int = HOST_COMPID,
                 heartbeat_type: int = mavlink.MAV_TYPE_GENERIC):
        self.link = link
        self.recorder = recorder
        self.encoder = HostEncoder(component)
        self.heartbeat_type = heartbeat_type
        self.peer_heartbeat = None  # the autopilot's first HEARTBEAT, once shaken hands
        self._backlog: list = []
        self.mav = parser()
        self.signing = signing_key is not None
        if signing_key is not None:
            enable(self.encoder.mav, signing_key)
            enable(self.mav, signing_key)
        self.stamps = signing_stamps
        if signing_stamps is not None:
            signing_stamps.apply(self.encoder.mav, self.mav)
        self.rate = rate
        self.time_base = new_time_base()
        self.refused = RefusedSources()
        self.answer_timeout = answer_timeout
        self.retries = retries
        self.retries_used = 0
        self.rejected = 0  # frames from anyone but the autopilot, or corrupt
        self.rejected_by: dict[str, int] = {}  # the same, by reason (garbage counted in bytes)
        self.bytes_in = 0
        self.frames_in = 0  # the autopilot's frames heard
        self.stale = 0  # answers for an earlier step that arrived late
        self.peer_heartbeats = 0
        self._internals: dict[int, dict[int, list]] = {}  # time_usec -> array_id -> floats
        self._budget: dict[int, list] = {}
        # the most DEBUG_FLOAT_ARRAYs (internals; budget) an answer has come with: an answer
        # with fewer lost some on the link, and lockstep asks for it again (exchange_lockstep)
        self._arrays = 0
        self._budgeted = False
        self._last_hb = 0.0

    # -- handshake --------------------------------------------------------------------------
    def handshake(self, origin, timeout: float = 15.0) -> None:
        """HEARTBEAT both ways, and the local origin, before the first step."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            # packed afresh each time: a signed frame sent twice is refused as a replay
            hello = [self.encoder.heartbeat(self.heartbeat_type), self.encoder.origin(*origin)]
            self.link.send(b"".join(hello))
            self.recorder.tlog(hello)
            end = time.monotonic() + HANDSHAKE_RESEND_S
            while time.monotonic() < end:
                msgs = self._read(end - time.monotonic())
                for i, msg in enumerate(msgs):
                    if (msg.get_type() == "STATUSTEXT"
                            and char_field(msg.text) == LOCKED_TEXT):
                        raise LinkError(f"the autopilot on {self.link.describe()} is locked to "
                                        f"another simulator: it hears only the one it shook "
                                        f"hands with (or the one pil-fw --peer names); start it "
                                        f"again for this bench")
                    if msg.get_type() == "HEARTBEAT":
                        self._backlog = msgs[i + 1:]  # what came with it, for read()
                        self.peer_heartbeats += 1
                        self.peer_heartbeat = msg
                        # the origin once more, now that the autopilot listens to us
                        again = self.encoder.origin(*origin)
                        self.link.send(again)
                        self.recorder.tlog([again])
                        self._last_hb = time.monotonic()
                        return
            if not self.link.peer_alive():
                raise LinkError(f"the loopback firmware exited during the handshake "
                                f"({self.link.peer_exit()})")
        raise LinkError(f"no HEARTBEAT from the autopilot within {timeout:g} s "
                        f"on {self.link.describe()}{self.heard()}")

    # -- parameters --------------------------------------------------------------------------
    def parameters(self, to_set: dict[str, float] | None = None) -> dict | str:
        """PARAM_SET each of ``to_set``, then what the autopilot reports it flies: {"identity"
        (controller, param_set, impl of its STATUSTEXT, or None), "statustext", "params" (each
        value as the shortest decimal of its float32), "fcs_id", "rate_hz", "param_count",
        "missing" (the indices that never came), "requests" (how many were sent)}; NOT_REPORTED
        if it answers no parameter request."""
        for name, value in (to_set or {}).items():
            self._set_param(name, value)
        table: dict[int, tuple[str, float]] = {}
        got = {"count": None, "text": None}
        requests = 0
        for _ in range(PARAM_TRIES):
            missing = ([] if got["count"] is None else
                       [i for i in range(got["count"]) if i not in table])
            if got["count"] is not None and not missing and got["text"] is not None:
                break
            if got["count"] is None or (got["text"] is None and requests < 2):
                ask = [mavlink.MAVLink_param_request_list_message(FW_SYSID, FW_COMPID)]
            elif missing:
                ask = [mavlink.MAVLink_param_request_read_message(FW_SYSID, FW_COMPID, b"", i)
                       for i in missing]
            else:  # every value, and no STATUSTEXT after asking twice: it sends none
                break
            requests += 1
            frames = [frame(m, self.encoder.mav) for m in ask]
            self.link.send(b"".join(frames))
            self.recorder.tlog(frames)
            self._collect_params(table, got)
        if got["count"] is None:
            return NOT_REPORTED
        named = {name: float32_decimal(value) for name, value in table.values()}
        return {"identity": parse_identity(got["text"]) if got["text"] else None,
                "statustext": got["text"],
                "params": {k: v for k, v in named.items() if k not in (FCS_ID, RATE_HZ)},
                "fcs_id": int(named[FCS_ID]) if FCS_ID in named else None,
                "rate_hz": named.get(RATE_HZ), "param_count": got["count"],
                "missing": [i for i in range(got["count"]) if i not in table],
                "requests": requests}

    def _collect_params(self, table: dict, got: dict) -> None:
        """Read PARAM_VALUEs (and the STATUSTEXT) into ``table`` until the line is quiet."""
        end = time.monotonic() + PARAM_FIRST_S
        while time.monotonic() < end:
            for msg in self._read(end - time.monotonic()):
                mtype = msg.get_type()
                if mtype == "PARAM_VALUE" and 0 <= msg.param_index < msg.param_count:
                    table[msg.param_index] = (char_field(msg.param_id), msg.param_value)
                    got["count"] = msg.param_count
                    end = time.monotonic() + PARAM_QUIET_S
                elif mtype == "STATUSTEXT" and parse_identity(char_field(msg.text)):
                    got["text"] = char_field(msg.text)
                elif mtype == "HEARTBEAT":
                    self.peer_heartbeats += 1
            if got["count"] is not None and len(table) == got["count"] and got["text"]:
                return

    def _set_param(self, name: str, value: float) -> None:
        """PARAM_SET, confirmed by the PARAM_VALUE of that name holding the value (as float32)."""
        want = float32_decimal(value)
        for _ in range(PARAM_TRIES):
            msg = mavlink.MAVLink_param_set_message(FW_SYSID, FW_COMPID, name.encode(), value,
                                                    PARAM_TYPE)
            data = frame(msg, self.encoder.mav)
            self.link.send(data)
            self.recorder.tlog([data])
            end = time.monotonic() + PARAM_FIRST_S
            while time.monotonic() < end:
                for answer in self._read(end - time.monotonic()):
                    if (answer.get_type() == "PARAM_VALUE"
                            and char_field(answer.param_id) == name):
                        held = float32_decimal(answer.param_value)
                        if held != want:
                            raise LinkError(f"the autopilot refused {name} = {value:g}: it "
                                            f"holds {held:g}")
                        return
        raise LinkError(f"the autopilot did not confirm {name} = {value:g} (PARAM_SET, "
                        f"{PARAM_TRIES} tries): it has no such parameter, or no parameter "
                        f"protocol{self.heard()}")

    def rejections(self) -> dict:
        out = dict(self.rejected_by)
        if self.link.foreign:
            out["foreign_address"] = self.link.foreign
        dropped = self._foreign_dropped()
        if dropped:
            out["foreign_dropped"] = dropped
        return out

    def _foreign_dropped(self) -> int:
        """Datagrams from other addresses that the system dropped unread (0 where it does not
        say, or where they shared the autopilot's socket)."""
        return self.link.dropped().get("others") or 0

    def refused_sources(self) -> list[dict]:
        """Every refused source (mavhil.sources), the link's and the session's, most first."""
        rows = self.refused.as_list() + (self.link.refused.as_list() if self.link.refused
                                         else [])
        return sorted(rows, key=lambda r: -r["count"])

    def flood(self) -> dict:
        """Whether the link is flooded so far (FLOOD_MIN), and by whom: {"flooded", "refused"
        (units), "heard" (the autopilot's frames), "by" (the three most refused sources)}."""
        refused = self.rejected + self.link.foreign + self._foreign_dropped()
        return {"flooded": refused >= FLOOD_MIN and refused > self.frames_in,
                "refused": refused, "heard": self.frames_in,
                "by": self.refused_sources()[:3]}

    def flooded_by(self) -> str:
        """" (the link was flooded: N units refused, most from ...)" for a reason, or ""."""
        f = self.flood()
        if not f["flooded"]:
            return ""
        who = ", ".join(f"{r['source']}" + (f" (ids {r['sysid']}/{r['compid']})"
                                            if r.get("sysid") is not None else "")
                        + f": {r['count']} {r.get('reason', 'refused')}" for r in f["by"])
        return (f" (the link was flooded: {f['refused']} units refused against "
                f"{f['heard']} frames heard; most from {who})")

    def stamp(self, k: int) -> int:
        """time_usec of step k in this session."""
        return step_usec(self.time_base, k, self.rate)

    def save_stamps(self) -> str | None:
        """Persist the signing timestamps; why they could not be, or None."""
        if self.stamps is None:
            return None
        self.stamps.save(self.encoder.mav, self.mav)
        return self.stamps.error

    def heard(self) -> str:
        """What arrived that was not the autopilot's, and what the link was told of the
        autopilot's address, for an error message ("" if nothing)."""
        rej = self.rejections()
        if not rej:
            got = "" if self.bytes_in else "; nothing at all was received"
        else:
            got = "; received instead: " + ", ".join(
                f"{n} {REASONS.get(k, k)}" for k, n in sorted(rej.items(), key=lambda kv: -kv[1]))
        return got + self.link.unreachable()

    def _reject(self, reason: str, n: int = 1, ids: tuple | None = None) -> None:
        self.rejected_by[reason] = self.rejected_by.get(reason, 0) + n
        self.refused.add(reason, self.link.source(), ids, n)
        if reason != "garbage_bytes":
            self.rejected += 1

    def read(self, timeout: float) -> list:
        """The autopilot's messages that arrived within ``timeout`` s (each frame to the tlog,
        anything refused counted), those that came with the handshake's HEARTBEAT first."""
        if self._backlog:
            msgs, self._backlog = self._backlog, []
            return msgs
        return self._read(timeout)

    def _read(self, timeout: float):
        data = self.link.recv(timeout)
        if not data:
            return []
        self.bytes_in += len(data)
        try:
            msgs = parse_buffer(self.mav, data, records=True)
        except Exception:  # pymavlink raised on a frame robust parsing let through
            self._reject("bad_frames")
            return []
        good = []
        frames = []
        for msg in msgs or ():
            refused = refusal(msg, self.mav.signing.secret_key)
            if refused:
                self._reject(*refused, frame_ids(msg))
                continue
            if msg.get_srcSystem() != FW_SYSID or msg.get_srcComponent() != FW_COMPID:
                self._reject("foreign_id", ids=_ids(msg))
                continue
            good.append(msg)
            frames.append(bytes(msg.get_msgbuf()))
        if frames:
            self.frames_in += len(frames)
            self.recorder.tlog(frames)
        return good

    # -- one control step -------------------------------------------------------------------
    def send_step(self, frames: list[bytes], meanwhile: Callable[[], None] | None = None) -> float:
        """Send the step's frames; the time (perf_counter) they went. ``meanwhile`` runs once
        they are on their way, before they are logged: the step loop's bookkeeping of the step
        before, which the autopilot's answer does not wait for, and whose frames go to the tlog
        before these (in time order). An autopilot that answers inside the send (inproc) has
        it run first: nothing overlaps in one process."""
        now = time.monotonic()
        if now - self._last_hb >= HEARTBEAT_PERIOD_S:  # in wall-clock time
            # after the step's frames: packed after them, it must follow them, or with signing
            # its newer timestamp would make the autopilot refuse them as replays
            frames = frames + [self.encoder.heartbeat(self.heartbeat_type)]
            self._last_hb = now
            if self.stamps is not None and self.stamps.due():
                self.save_stamps()
        if meanwhile is not None and self.link.answers_in_send:
            meanwhile()
            meanwhile = None
        self.link.send(b"".join(frames))
        sent = time.perf_counter()
        if meanwhile is not None:
            meanwhile()
        self.recorder.tlog(frames)
        return sent

    def wait_answer(self, time_usec: int, deadline: float, whole: bool = False) -> Answer | None:
        """Read until the answer to ``time_usec`` is complete or perf_counter passes deadline.
        With ``whole``, an answer whose HIL_ACTUATOR_CONTROLS came without all the
        DEBUG_FLOAT_ARRAYs an answer has carried is held until they come or the deadline passes
        (then returned with ``whole`` False)."""
        held = None
        while True:
            remaining = deadline - time.perf_counter()
            if remaining <= 0.0:
                return self._answer(held) if held is not None else None
            for msg in self._read(remaining):
                mtype = msg.get_type()
                if mtype == "HIL_ACTUATOR_CONTROLS":
                    if msg.time_usec == time_usec:
                        held = msg
                    elif msg.time_usec < time_usec and step_of(self.time_base, msg.time_usec,
                                                               self.rate) is not None:
                        self.stale += 1  # an earlier step's, late
                    else:
                        self._reject("replayed_session", ids=_ids(msg))
                elif mtype == "DEBUG_FLOAT_ARRAY" and msg.name == BUDGET_ARRAY:
                    if msg.time_usec == time_usec:
                        self._budget[time_usec] = list(msg.data)
                elif mtype == "DEBUG_FLOAT_ARRAY":
                    if msg.time_usec == time_usec:  # a resent array replaces its first copy
                        self._internals.setdefault(time_usec, {})[msg.array_id] = msg.data
                elif mtype == "HEARTBEAT":
                    self.peer_heartbeats += 1
            if held is not None and (not whole or self._whole(time_usec)):
                return self._answer(held)
            if not self.link.peer_alive():
                raise LinkError(f"the loopback firmware exited during the run "
                                f"({self.link.peer_exit()})")

    def _whole(self, time_usec: int) -> bool:
        return (len(self._internals.get(time_usec, ())) >= self._arrays
                and (time_usec in self._budget or not self._budgeted))

    def _answer(self, msg) -> Answer:
        whole = self._whole(msg.time_usec)
        arrays = self._internals.pop(msg.time_usec, {})
        budget = self._budget.pop(msg.time_usec, [])
        self._arrays = max(self._arrays, len(arrays))
        self._budgeted = self._budgeted or bool(budget)
        internals = []
        for _, data in sorted(arrays.items()):  # by array_id
            internals += data
        return Answer(tuple(msg.controls), msg.mode, msg.flags, internals, time.perf_counter(),
                      budget, whole)

    def exchange_lockstep(self, time_usec: int, frames: list[bytes],
                          meanwhile: Callable[[], None] | None = None) -> tuple[Answer, float]:
        """The step's answer, whole: sent again after ``answer_timeout`` without it (the
        autopilot answers a step it has seen from its cache), up to ``retries`` times; an
        answer whose internals the link cut short is asked for again as well, and taken as
        it is once the retries are spent. ``meanwhile``: as for send_step, at the first send."""
        t_send = self.send_step(frames, meanwhile)
        partial = None
        for attempt in range(self.retries + 1):
            if attempt:
                self.retries_used += 1
                n = drop_partial(self.mav)  # no answer in time: a half-read frame is garbage
                if n:
                    self._reject("garbage_bytes", n)
                if self.signing:  # a signed frame sent twice would be refused as a replay
                    frames = self._repack(frames)
                self.send_step(frames)
            ans = self.wait_answer(time_usec, time.perf_counter() + self.answer_timeout,
                                   whole=True)
            if ans is not None and ans.whole:
                return ans, t_send
            partial = ans or partial
        if partial is not None:
            return partial, t_send
        t = (time_usec - self.time_base) / 1e6  # the step's time in the flight
        raise LinkError(f"the autopilot did not answer step t={t:.3f} s within "
                        f"{self.answer_timeout:g} s, {self.retries} retries "
                        f"({self.link.describe()}){self.heard()}")

    def _repack(self, frames: list[bytes]) -> list[bytes]:
        """The same messages with a fresh sequence number and signature."""
        return [repack(data, self.encoder.mav) for data in frames]


def _ids(msg) -> tuple[int, int]:
    return msg.get_srcSystem(), msg.get_srcComponent()
