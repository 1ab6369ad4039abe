"""Who was refused, source by source, on either side of the link: where the refused bytes came
from (an address, a device), the system and component ids they claimed, why they were refused,
how many, and when the first came. Both sides keep one; run.json records the host's and the
autopilot's (docs/reliability.md, "Who is heard").

The address filter and the ids are not authentication (anyone on the network can send from any
address and claim any ids); this record is what makes a spoofing attempt visible. Only signing
authenticates. A flood from many addresses cannot grow it without bound: past ``MAX_SOURCES``
distinct sources the rest are counted together."""

from __future__ import annotations

import time
from datetime import UTC, datetime

MAX_SOURCES = 64


def claimed_ids(data: bytes) -> tuple[int, int] | None:
    """The (system, component) ids the first MAVLink frame in ``data`` claims, as pymavlink
    parses it (not checked: the sender may lie, and a signed frame is read without the key);
    None when no frame can be read."""
    from . import mavlink  # pymavlink, at the first refusal: not when a port is named (--help)

    reader = mavlink.MAVLink(None)
    reader.robust_parsing = True
    try:
        for msg in reader.parse_buffer(bytes(data)) or ():
            if msg.get_type() != "BAD_DATA":
                return msg.get_srcSystem(), msg.get_srcComponent()
    except Exception:  # pymavlink raised on a frame robust parsing let through: no ids
        return None
    return None


def frame_ids(msg) -> tuple[int, int] | None:
    """The ids a parsed message claims; for a frame pymavlink refused whole (a signature it
    does not accept), the ids of its bytes; None for garbage."""
    if msg.get_type() != "BAD_DATA":
        return msg.get_srcSystem(), msg.get_srcComponent()
    if getattr(msg, "reason", "") == "Invalid signature":
        return claimed_ids(msg.data)
    return None


class RefusedSources:
    """Counts of refused units by (source, ids, reason), with the time of the first of each."""

    def __init__(self) -> None:
        self.by: dict[tuple, list] = {}  # (source, sysid, compid, reason) -> [count, first]
        self.others = 0  # units from sources past MAX_SOURCES
        self._ids: dict[str, tuple | None] = {}  # what each address's first datagram claimed

    def add(self, reason: str, source: str, ids: tuple[int, int] | None = None,
            n: int = 1) -> None:
        key = (source, *(ids or (None, None)), reason)
        entry = self.by.get(key)
        if entry is not None:
            entry[0] += n
        elif len(self.by) < MAX_SOURCES:
            self.by[key] = [n, time.time()]
        else:
            self.others += n

    def add_datagram(self, reason: str, address: tuple, data: bytes) -> None:
        """A datagram refused for where it came from: the ids its first datagram claimed are
        read once per address, so a flood costs a dictionary look-up a datagram."""
        source = f"{address[0]}:{address[1]}"
        if source not in self._ids:
            self._ids[source] = claimed_ids(data) if len(self._ids) < MAX_SOURCES else None
        self.add(reason, source, self._ids[source])

    def total(self) -> int:
        return sum(entry[0] for entry in self.by.values()) + self.others

    def as_list(self) -> list[dict]:
        """The refused sources, most refused first: {"source", "sysid", "compid", "reason",
        "count", "first"} (first: ISO 8601 UTC), then {"source": "others", "count"} if the table
        was full."""
        rows = [{"source": s, "sysid": sysid, "compid": compid, "reason": reason, "count": n,
                 "first": datetime.fromtimestamp(first, UTC).isoformat(timespec="milliseconds")}
                for (s, sysid, compid, reason), (n, first) in self.by.items()]
        rows.sort(key=lambda r: -r["count"])
        if self.others:
            rows.append({"source": "others", "count": self.others})
        return rows
