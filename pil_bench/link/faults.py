"""Fault injection for every transport, in one place: a Link wrapped around any other Link.

``FaultyLink(inner, faults, seed)`` applies, independently in each direction (host -> autopilot on
``send``, autopilot -> host on ``recv``), per *unit* -- one write of the host (a step's bundle of
frames, a heartbeat, the handshake), or one read of the inner link (on UDP the datagrams that
arrived; on a serial stream the bytes that arrived):

- ``loss``: the unit is dropped, with this probability;
- ``duplicate``: the unit is delivered twice;
- ``reorder``: the unit is held back and delivered right after the next unit of its direction;
- ``delay_ms`` and ``jitter_ms``: the unit is delivered ``delay_ms`` plus a uniform draw in
  ``[-jitter_ms, +jitter_ms]`` (never below zero) later, in real time. On a byte stream (serial)
  delivery stays first-in first-out, as on a wire; on datagrams jitter may reorder, as on a network;
- ``corrupt``: each byte has one random bit flipped with this probability (a noisy serial line;
  on UDP the kernel's checksum would drop such a datagram, here the MAVLink CRC must).

Delay is real wall-clock delay, in every transport and both paces (lockstep simply waits longer,
and stays deterministic; realtime sees late answers as misses). A unit whose delivery time has
come goes out the next time the host calls ``send`` or ``recv`` -- the host is always in ``recv``
while it waits for an answer, so within a step delivery is on time.

The draws come from ``pil_bench.rng.stream(seed, "link.faults.up" | "link.faults.down")``: a run
with the same seed and the same sequence of writes meets the same faults. (Handshake retries and
lockstep resends depend on timing, so the sequence of writes can differ between two runs; the
rows of a lockstep run do not, see docs/reliability.md.)
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

from ..errors import ConfigError
from .base import FirmwareSpec, Link

if TYPE_CHECKING:  # numpy when faults are on, not for FAULT_FIELDS (pil-run --help)
    import numpy as np

# name: (minimum, maximum, what it is) -- the one table the scenario schema and the CLI share
FAULT_FIELDS = {
    "loss": (0.0, 1.0, "probability that a unit (write or read) is lost"),
    "duplicate": (0.0, 1.0, "probability that a unit is delivered twice"),
    "reorder": (0.0, 1.0, "probability that a unit is delivered after the next one"),
    "delay_ms": (0.0, 60000.0, "delay of every unit, ms, each direction"),
    "jitter_ms": (0.0, 60000.0, "uniform +- spread of the delay, ms"),
    "corrupt": (0.0, 1.0, "probability that a byte has one bit flipped"),
}


@dataclass(frozen=True)
class Faults:
    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    corrupt: float = 0.0

    @property
    def active(self) -> bool:
        return any(v > 0.0 for v in asdict(self).values())

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_mapping(cls, values: dict, key_prefix: str = "") -> Faults:
        """From a validated ``[faults]`` table or CLI values; refuses what is out of range."""
        out = {}
        for name, value in values.items():
            if name not in FAULT_FIELDS:
                raise ConfigError(f"{key_prefix}{name}", f"unknown fault (known: "
                                  f"{', '.join(FAULT_FIELDS)})")
            lo, hi, _ = FAULT_FIELDS[name]
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or not lo <= value <= hi:
                raise ConfigError(f"{key_prefix}{name}",
                                  f"must be a number from {lo:g} to {hi:g}, got {value!r}")
            out[name] = float(value)
        return cls(**out)

    def merged(self, **overrides) -> Faults:
        """These faults with the given (not None) values replaced, e.g. from the command line."""
        data = self.as_dict()
        data.update({k: v for k, v in overrides.items() if v is not None})
        return Faults.from_mapping(data)


class _Direction:
    """The faults of one direction: a queue of units with their delivery times."""

    def __init__(self, faults: Faults, rng: np.random.Generator, fifo: bool) -> None:
        self.f = faults
        self.rng = rng
        self.fifo = fifo
        self.queue: list = []  # heap of (due, n, data)
        self.n = 0
        self.held: bytes | None = None
        self.last_due = 0.0
        self.counts = {"units": 0, "lost": 0, "duplicated": 0, "reordered": 0,
                       "corrupted_bytes": 0, "delayed": 0}

    def push(self, data: bytes, now: float) -> None:
        f, c = self.f, self.counts
        c["units"] += 1
        u_loss, u_dup, u_reorder, u_jitter = self.rng.random(4)  # always four: reproducible
        if f.corrupt > 0.0 and data:
            data = self._corrupt(data)
        if u_loss < f.loss:
            c["lost"] += 1
            return
        copies = 2 if u_dup < f.duplicate else 1
        if copies == 2:
            c["duplicated"] += 1
        delay = f.delay_ms + f.jitter_ms * (2.0 * u_jitter - 1.0)
        due = now + max(delay, 0.0) * 1e-3
        if f.delay_ms > 0.0 or f.jitter_ms > 0.0:
            c["delayed"] += 1
        held, self.held = self.held, None
        if held is None and u_reorder < f.reorder:
            c["reordered"] += 1
            self.held = data * copies
            return
        self._schedule(due, data * copies)
        if held is not None:
            self._schedule(due, held)  # after this unit: same due time, later sequence number

    def _corrupt(self, data: bytes) -> bytes:
        import numpy as np

        hit = np.flatnonzero(self.rng.random(len(data)) < self.f.corrupt)
        if hit.size == 0:
            return data
        buf = bytearray(data)
        bits = self.rng.integers(0, 8, size=hit.size)
        for i, b in zip(hit.tolist(), bits.tolist()):
            buf[i] ^= 1 << b
        self.counts["corrupted_bytes"] += hit.size
        return bytes(buf)

    def _schedule(self, due: float, data: bytes) -> None:
        if self.fifo:  # a byte stream keeps its order whatever the jitter
            due = max(due, self.last_due)
            self.last_due = due
        self.n += 1
        heapq.heappush(self.queue, (due, self.n, data))

    def next_due(self) -> float:
        return self.queue[0][0] if self.queue else math.inf

    def pop_due(self, now: float) -> list[bytes]:
        out = []
        while self.queue and self.queue[0][0] <= now:
            out.append(heapq.heappop(self.queue)[2])
        return out


class FaultyLink(Link):
    """Any Link, with faults. Not in the registry: ``bench.run`` wraps the chosen transport."""

    def __init__(self, inner: Link, faults: Faults, seed: int) -> None:
        from ..rng import stream

        self.inner = inner
        self.faults = faults
        self.name = inner.name
        self.stream = inner.stream
        self.up = _Direction(faults, stream(seed, "link.faults.up"), fifo=inner.stream)
        self.down = _Direction(faults, stream(seed, "link.faults.down"), fifo=inner.stream)

    # -- the Link interface, delegated -------------------------------------------------------
    def open(self, firmware: FirmwareSpec | None) -> None:
        self.inner.open(firmware)

    def close(self) -> None:
        self.inner.close()

    def describe(self) -> str:
        return f"{self.inner.describe()} with faults"

    def peer_alive(self) -> bool:
        return self.inner.peer_alive()

    def peer_exit(self) -> str:
        return self.inner.peer_exit()

    def unreachable(self) -> str:
        return self.inner.unreachable()

    def dropped(self) -> dict:
        return self.inner.dropped()

    def link_info(self) -> dict:
        return getattr(self.inner, "link_info", dict)()

    def autopilot_pid(self) -> int | None:
        return self.inner.autopilot_pid()

    @property
    def foreign(self) -> int:
        return self.inner.foreign

    @property
    def refused(self):
        return self.inner.refused

    def source(self) -> str:
        return self.inner.source()

    def counts(self) -> dict:
        return {"up": dict(self.up.counts), "down": dict(self.down.counts)}

    # -- moving bytes ------------------------------------------------------------------------
    def _pump(self, now: float) -> None:
        for data in self.up.pop_due(now):
            self.inner.send(data)

    def send(self, data: bytes) -> None:
        now = time.monotonic()
        self.up.push(data, now)
        self._pump(now)

    def recv(self, timeout: float) -> bytes:
        end = time.monotonic() + max(timeout, 0.0)
        while True:
            now = time.monotonic()
            self._pump(now)
            ready = self.down.pop_due(now)
            if ready:
                return b"".join(ready)
            wait = max(min(end, self.up.next_due(), self.down.next_due()) - now, 0.0)
            data = self.inner.recv(wait)
            if data:
                self.down.push(data, time.monotonic())
                continue
            if time.monotonic() >= end:
                return b""
            # a link that returns at once when it has nothing (inproc): wait out the interval
            rest = now + wait - time.monotonic()
            if rest > 0.0:
                time.sleep(rest)


__all__ = ["FAULT_FIELDS", "Faults", "FaultyLink"]
