"""How fast campaigns fly. Prints figures; asserts nothing.

1. Where one step of an in-process FCS4 flight (scenario 2, 25 Hz) goes, over ``inproc`` (every
   value as MAVLink bytes through mavhil.codec) and ``direct`` (the values without the bytes, as
   campaigns fly): the step loop's time per step split among its parts (each timed around its
   call; the rest is the loop's own work).
2. A campaign of N flights of 60 s of scenario 2 with FCS4 at 25 Hz (``pil-campaign``, lean
   direct flights) on a LocalCluster of --jobs workers: the wall time from the command's start
   to its end (cluster start, scheduling, the table and the report included), steps per second
   across the workers, and the engine's cost per flight: the workers' time not spent inside
   flights, per flight.

    python benchmarks/campaign_speed.py                        # both; 1000 flights on 2 workers
    python benchmarks/campaign_speed.py --flights 100 --jobs 2
    python benchmarks/campaign_speed.py --steps-only
"""

from __future__ import annotations

import argparse
import collections
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CAMPAIGN = """
name = "speed"
seed = 1
samples = {flights}
scenarios = ["scenario2"]
duration = 60.0
rate = 25.0

[[controllers]]
name = "fcs4"
param_set = "25hz"

[dispersions."wind.w20"]
distribution = "uniform"
low = 5.0
high = 25.0
"""


def where_steps_go(repeats: int) -> None:
    import firmware_stub.endpoint as endpoint
    import pil_bench.bench as bench
    import pil_bench.hil as hil
    import pil_bench.link.direct_session as direct
    import pil_bench.recorder as recorder
    import pil_bench.sensors as sensors
    import pil_bench.session as session
    import pil_bench.wind as wind
    from mavhil import codec
    from pil_bench.scenario import load_scenario

    spent = collections.Counter()

    def timed(owner, name, part):
        f = getattr(owner, name)
        clock = time.perf_counter

        def wrapper(*a, **k):
            t = clock()
            try:
                return f(*a, **k)
            finally:
                spent[part] += clock() - t
        setattr(owner, name, wrapper)

    pack, parse = ("MAVLink pack (host and autopilot, mavhil.codec)",
                   "MAVLink parse (host and autopilot, mavhil.codec)")
    parts = [(endpoint.Endpoint, "control", "autopilot: FCS4 update, mixer"),
             (codec.Packer, "pack", pack),
             (endpoint, "parse_buffer", parse), (session, "parse_buffer", parse),
             (hil.HostEncoder, "fill", "host: fill the messages"),
             (direct, "wire", "direct: fields through their payload structs"),
             (bench.plant, "step", "plant integration"),
             (sensors.Sensors, "measure", "sensors"),
             (wind.DrydenWind, "sample", "wind"),
             (recorder.Recorder, "row", "row to steps.bin"),
             (recorder.Recorder, "tlog", "tlog")]
    for owner, name, part in parts:
        timed(owner, name, part)
    sc = load_scenario("scenario2")
    with tempfile.TemporaryDirectory() as out:
        for link in ("inproc", "direct"):
            bench.run(sc, bench.RunOptions(link=link, controller="fcs4", param_set="25hz",
                                           duration=4, out=Path(out), lean=True))
            loops = []
            spent.clear()
            for k in range(repeats):
                r = bench.run(sc, bench.RunOptions(link=link, controller="fcs4",
                                                   param_set="25hz", duration=60, seed=k,
                                                   out=Path(out), internals=False,
                                                   lean=link == "direct"))
                loops.append(r.timing["loop_s"] / r.timing["steps_flown"])
            steps = repeats * 1500
            loop_us = statistics.median(loops) * 1e6
            print(f"\n{link}: {loop_us:.0f} us per step in the loop (median of {repeats} flights "
                  f"of 1500 steps; {1e6 / loop_us:.0f} steps/s on one core)")
            total = sum(spent.values())
            for part, s in spent.most_common():
                print(f"  {part:48s} {s / steps * 1e6:7.1f} us")
            rest = statistics.mean(loops) * 1e6 - total / steps * 1e6
            print(f"  {'the rest (the loop, messages handled, bookkeeping)':48s} {rest:7.1f} us")


def campaign(flights: int, jobs: int) -> None:
    from pil_bench.campaign import table

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "speed.toml"
        path.write_text(CAMPAIGN.format(flights=flights))
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", "import sys; from pil_bench.campaign.cli "
                               "import main; sys.exit(main(sys.argv[1:]))", str(path), "--jobs",
                               str(jobs), "--out", tmp, "--quiet"], capture_output=True,
                              text=True)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            sys.exit(f"pil-campaign failed:\n{done.stderr[-2000:]}")
        rows = table.read(Path(tmp) / "campaign-speed")
    steps = sum(r["steps"] for r in rows)
    inside = sum(r["worker_s"] for r in rows)
    print(f"\n{len(rows)} flights of 60 s, scenario 2, FCS4 at 25 Hz, on {jobs} workers "
          f"({os.cpu_count()} cores): {wall:.0f} s wall from start to end, {steps / wall:.0f} "
          f"steps/s across the workers")
    print(f"  one flight on its worker: median {statistics.median(r['wall_s'] for r in rows):.3f}"
          f" s (bench.run's wall), {statistics.median(r['steps_per_s'] for r in rows):.0f} "
          f"steps/s in its loop")
    setup = statistics.median(r["worker_s"] - r["loop_s"] for r in rows)
    print(f"  a flight's own cost outside its step loop (set-up, metrics, its row): median "
          f"{setup * 1e3:.0f} ms")
    print(f"  the engine's cost per flight (the workers' time outside fly(): cluster start, "
          f"scheduling, transfers, spread over the flights): "
          f"{(wall * jobs - inside) / len(rows) * 1e3:.0f} ms")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--flights", type=int, default=1000)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3, help="flights per link in part 1")
    p.add_argument("--steps-only", action="store_true")
    a = p.parse_args()
    where_steps_go(a.repeats)
    if not a.steps_only:
        campaign(a.flights, a.jobs)


if __name__ == "__main__":
    main()
