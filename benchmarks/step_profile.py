"""Where a lockstep step goes: one flight under cProfile (the standard library's deterministic
profiler), and the share of the step loop's time spent inside each of the functions that make a
step, callees included. cProfile charges every call a little, so parts made of many small calls
read somewhat larger than they are; the shares are for finding where a step goes, not timings.
Prints; asserts nothing.

    python benchmarks/step_profile.py                             # scenario2, fcs1, in-process
    python benchmarks/step_profile.py --controller fcs4 --link udp --duration 200
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pil_bench.bench import RunOptions, run  # noqa: E402
from pil_bench.scenario import load_scenario  # noqa: E402

# (file under the repository, function) of the step's parts, in the order a step calls them
PARTS = (
    ("pil_bench/autopilot/base.py", "sense"),
    ("pil_bench/hil.py", "step"),
    ("pil_bench/session.py", "exchange_lockstep"),
    ("pil_bench/session.py", "send_step"),
    ("firmware_stub/endpoint.py", "receive"),
    ("firmware_stub/endpoint.py", "control"),
    ("firmware_stub/endpoint.py", "pack_answer"),
    ("pil_bench/session.py", "wait_answer"),
    ("mavhil/codec.py", "parse_buffer"),
    ("mavhil/codec.py", "step_message"),
    ("mavhil/codec.py", "pack"),
    ("pil_bench/recorder.py", "row"),
    ("pil_bench/recorder.py", "tlog"),
    ("pil_bench/outputs.py", "step"),
    ("pil_bench/autopilot/base.py", "advance"),
)
LOOP = ("pil_bench/autopilot/pil.py", "step_loop")  # what the shares are of


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="scenario2")
    p.add_argument("--controller", default="fcs1")
    p.add_argument("--link", default="inproc")
    p.add_argument("--duration", type=float, default=400.0, help="s of flight")
    a = p.parse_args()
    scenario = load_scenario(a.scenario)  # read (and its libraries imported) before profiling
    prof = cProfile.Profile()
    with tempfile.TemporaryDirectory() as out:
        prof.enable()
        r = run(scenario, RunOptions(link=a.link, controller=a.controller, duration=a.duration,
                                     out=Path(out)))
        prof.disable()
    stats = pstats.Stats(prof).stats  # (file, line, name) -> (cc, nc, tottime, cumtime, callers)
    wanted = {(str((ROOT / rel).resolve()), fn): (rel, fn) for rel, fn in PARTS + (LOOP,)}
    by_part = {}
    for (path, _, name), (_, calls, _, cum, _) in stats.items():
        part = wanted.get((str(Path(path).resolve()), name))
        if part is not None:
            got = by_part.setdefault(part, [0, 0.0])
            got[0] += calls
            got[1] += cum
    loop = by_part.get(LOOP)
    if not loop:
        sys.exit("the step loop did not run: nothing to profile")
    steps = r.timing["steps_flown"]
    print(f"{a.scenario} {a.controller} over {a.link}, {steps} steps ({r.status}); the step "
          f"loop {loop[1] / steps * 1e6:.0f} us a step under cProfile")
    print(f"{'part':48s} {'calls/step':>10s} {'share of the loop':>18s}")
    for rel, fn in PARTS:
        calls, cum = by_part.get((rel, fn), (0, 0.0))
        print(f"{rel + ' ' + fn:48s} {calls / steps:10.2f} {100 * cum / loop[1]:17.1f} %")


if __name__ == "__main__":
    main()
