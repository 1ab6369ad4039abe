"""The contract's codec against pymavlink, paired in one run (issue 19.2): microseconds to pack
each per-step message and to parse one step's frames, by ``mavhil.codec`` and by pymavlink
(``msg.pack`` with the sequence number advanced, ``MAVLink.parse_buffer``), the two cases
alternated, medians over --repeat rounds; a parse both into pymavlink's objects and into the
StepMessages both ends of a step read (``records=True``). Every case is first checked to give
pymavlink's bytes and messages (a StepMessage: its fields). Prints figures and the machine's load
average; asserts nothing.

    python benchmarks/codec_speed.py --repeat 9 --n 2000
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from mavhil import codec, mavlink
from mavhil.framing import frame

# One step's frames in the order the bench sends them (docs/link.md), and the answer's.
HOST = (mavlink.MAVLink_hil_sensor_message, mavlink.MAVLink_hil_gps_message,
        mavlink.MAVLink_hil_state_quaternion_message,
        mavlink.MAVLink_set_position_target_local_ned_message)
ANSWER = (mavlink.MAVLink_debug_float_array_message, mavlink.MAVLink_hil_actuator_controls_message)


def fields(cls) -> tuple:
    """Field values in *_encode order, every number non-zero (zeros would be cheap to parse)."""
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    types = dict(zip(cls.fieldnames, cls.fieldtypes))
    out = []
    for i, name in enumerate(cls.fieldnames):
        kind, n = types[name], lengths.get(name, 0)
        if kind == "char":
            value = b"fcs4"[: n or 1]
        else:
            one = (0.5 + i) if kind in ("float", "double") else (3 + i)
            value = [one] * n if n else one
        out.append(value)
    return tuple(out)


def timed(f, n: int) -> float:
    t = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t) / n * 1e6


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=9)
    p.add_argument("--n", type=int, default=2000, help="operations per timed round")
    a = p.parse_args()
    cases = {}
    for cls in HOST + ANSWER:
        values = fields(cls)
        ours, theirs = mavlink.MAVLink(None), mavlink.MAVLink(None)
        packer = codec.Packer(cls)
        assert packer.pack(ours, *values) == frame(cls(*values), theirs), cls.msgname
        cases[f"pack {cls.msgname}"] = (lambda pk=packer, m=ours, v=values: pk.pack(m, *v),
                                        lambda c=cls, m=theirs, v=values: frame(c(*v), m))
    for name, group in (("host step", HOST), ("answer", ANSWER)):
        sender = mavlink.MAVLink(None)
        data = b"".join(frame(c(*fields(c)), sender) for c in group)
        got = codec.parse_buffer(mavlink.MAVLink(None), data)
        want = mavlink.MAVLink(None).parse_buffer(data)
        assert [m.get_msgbuf() for m in got] == [m.get_msgbuf() for m in want], name
        records = codec.parse_buffer(mavlink.MAVLink(None), data, records=True)
        assert [[getattr(r, f) for f in r.fieldnames] for r in records] == [
            [tuple(v) if isinstance(v, list) else v for v in (getattr(m, f) for f in m.fieldnames)]
            for m in want], name
        for kind, as_records in (("objects", False), ("StepMessages", True)):
            ours, theirs = mavlink.MAVLink(None), mavlink.MAVLink(None)
            cases[f"parse {name} ({len(group)} frames, {len(data)} B), {kind}"] = (
                lambda m=ours, d=data, r=as_records: codec.parse_buffer(m, d, records=r),
                lambda m=theirs, d=data: m.parse_buffer(d))
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    rounds = {k: ([], []) for k in cases}
    for _ in range(a.repeat):
        for k, (ours, theirs) in cases.items():
            rounds[k][0].append(timed(ours, a.n))
            rounds[k][1].append(timed(theirs, a.n))
    print(f"{'operation':62s} {'mavhil.codec':>13s} {'pymavlink':>10s} {'ratio':>6s}")
    total = [0.0, 0.0]
    for k, (ours, theirs) in rounds.items():
        o, t = statistics.median(ours), statistics.median(theirs)
        ratio = statistics.median(x / y for x, y in zip(ours, theirs))
        if not k.endswith("objects"):  # a step parses into StepMessages
            total[0] += o
            total[1] += t
        print(f"{k:62s} {o:10.2f} us {t:7.2f} us {ratio:6.2f}")
    print(f"{'a step: the six packs and the two parses (StepMessages)':62s} {total[0]:10.2f} us "
          f"{total[1]:7.2f} us {total[0] / total[1]:6.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f} (medians of {a.repeat} rounds of "
          f"{a.n}; ratio: the median of the rounds' ratios, the last line the sums' ratio)")


if __name__ == "__main__":
    main()
