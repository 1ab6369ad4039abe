"""Speed of the bench: steps per second in-process and over UDP lockstep, round-trip times, and
the lateness and misses of a realtime run. Prints figures; asserts nothing.

    python benchmarks/bench_link.py                      # scenario 2, FCS1
    python benchmarks/bench_link.py --controller fcs4 --repeat 5 --realtime 60

Targets on a 2-core machine (issue 2): in-process >= 4000 steps/s; UDP lockstep >= 3000 steps/s
with round-trip p99 < 1 ms; realtime at 25 Hz with zero misses.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from rich.console import Console
from rich.table import Table

from pil_bench.bench import RunOptions, run
from pil_bench.scenario import load_scenario


def pymavlink_reference(n: int = 5000) -> tuple[float, float]:
    """A yardstick of this machine's speed at the moment: microseconds to pack and to
    parse one HIL_SENSOR with pymavlink, the operation a bench step does a dozen times."""
    import time

    from pymavlink.dialects.v20 import common as mavlink

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    t = time.perf_counter()
    for i in range(n):
        buf = mav.hil_sensor_encode(i, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0.2, 0.0, 0.4, 1013.0,
                                    0.0, 0.0, 25.0, 0x1FFF, 0).pack(mav)
    pack = (time.perf_counter() - t) / n * 1e6
    rx = mavlink.MAVLink(None)
    t = time.perf_counter()
    for _ in range(n):
        rx.parse_buffer(buf)
    return pack, (time.perf_counter() - t) / n * 1e6


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="scenario2")
    p.add_argument("--controller", default="fcs1")
    p.add_argument("--repeat", type=int, default=5, help="runs per lockstep case (median taken)")
    p.add_argument("--realtime", type=float, default=60.0,
                   help="seconds of the realtime run (0: skip)")
    p.add_argument("--links", default="inproc,udp", help="lockstep transports, comma-separated")
    a = p.parse_args()
    sc = load_scenario(a.scenario)
    console = Console(width=200)
    table = Table(title=f"{a.scenario} / {a.controller}: medians of {a.repeat} runs "
                        f"of {sc.steps} steps")
    for col in ("case", "steps/s (loop)", "min..max steps/s", "RTT p50 ms", "RTT p99 ms",
                "RTT max ms", "late p50 ms", "late p99 ms", "late max ms", "misses"):
        table.add_column(col, justify="right")
    with tempfile.TemporaryDirectory() as tmp:
        for link in a.links.split(","):
            results = [run(sc, RunOptions(link=link, controller=a.controller, out=Path(tmp)))
                       for _ in range(a.repeat)]
            bad = [r for r in results if not r.ok]
            if bad:
                console.print(f"{link}: {bad[0].status}: {bad[0].reason}")
                continue
            rates = [r.timing["steps_per_s"] for r in results]
            p50 = statistics.median(r.timing["rtt_ms"]["p50"] for r in results)
            p99 = statistics.median(r.timing["rtt_ms"]["p99"] for r in results)
            mx = statistics.median(r.timing["rtt_ms"]["max"] for r in results)
            table.add_row(f"{link} lockstep", f"{statistics.median(rates):.0f}",
                          f"{min(rates):.0f}..{max(rates):.0f}", f"{p50:.3f}", f"{p99:.3f}",
                          f"{mx:.3f}", "-", "-", "-", "-")
        if a.realtime > 0:
            r = run(sc, RunOptions(link="udp", controller=a.controller, pace="realtime",
                                   duration=a.realtime, out=Path(tmp)))
            t = r.timing
            table.add_row(f"udp realtime {a.realtime:g} s @ {sc.rate:g} Hz", "-", "-",
                          f"{t['rtt_ms']['p50']:.3f}", f"{t['rtt_ms']['p99']:.3f}",
                          f"{t['rtt_ms']['max']:.3f}", f"{t['late_ms']['p50']:.3f}",
                          f"{t['late_ms']['p99']:.3f}", f"{t['late_ms']['max']:.3f}",
                          f"{t['misses']} / {t['steps_flown']}")
    console.print(table)
    pack, parse = pymavlink_reference()
    console.print(f"this machine, now: pymavlink packs a HIL_SENSOR in {pack:.1f} us and parses "
                  f"one in {parse:.1f} us")


if __name__ == "__main__":
    main()
