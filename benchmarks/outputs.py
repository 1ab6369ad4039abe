"""What the outputs cost the step loop (docs/outputs.md): the tlog's GCS position stream that every
run now carries, a ground station (--gcs), FlightGear (--flightgear) and the live view, in
lockstep (steps per second, and the time of the loop's one hook call per step) and at realtime
pacing (lateness, round trip, misses, FlightGear's packets per second of wall-clock time over
the step loop), against a checkout of main beside this tree. Every case in
a process of its own, cases alternated. Prints figures; asserts nothing.

    python benchmarks/outputs.py                          # scenario 2, FCS1, 25 Hz
    python benchmarks/outputs.py --main /work/main --repeat 5 --realtime 20
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

WORKER = r"""
import io, json, socket, sys, tempfile, time
from pathlib import Path
from pil_bench.bench import RunOptions, run
from pil_bench.scenario import load_scenario
spec = json.loads(sys.argv[1])
sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # a ground station that never reads
sink.bind(("127.0.0.1", 0))
where = f"127.0.0.1:{sink.getsockname()[1]}"
outputs, hook = [], []
if spec["tree"] == "here":
    from pil_bench import outputs as o
    step = o.Outputs.step
    def timed(self, row):
        t = time.perf_counter()
        step(self, row)
        hook.append(time.perf_counter() - t)
    o.Outputs.step = timed
    for name in spec["outputs"]:
        if name == "gcs":
            from pil_bench.gcs import GcsOutput
            outputs.append(GcsOutput(["udpout:" + where]))
        elif name == "flightgear":
            from pil_bench.flightgear import FlightGearOutput
            outputs.append(FlightGearOutput(where))
        elif name == "live":
            from rich.console import Console
            from pil_bench.live import LiveView
            outputs.append(LiveView(Console(file=io.StringIO(), force_terminal=True, width=120)))
kw = {"outputs": outputs} if spec["tree"] == "here" else {}
with tempfile.TemporaryDirectory() as d:
    r = run(load_scenario(spec["scenario"]), RunOptions(
        link="inproc", controller=spec["controller"], pace=spec["pace"],
        duration=spec["duration"], out=Path(d), **kw))
t = r.timing
hook.sort()
print(json.dumps({"status": r.status, "steps_per_s": t["steps_per_s"],
                  "rtt_ms": t.get("rtt_ms"), "late_ms": t.get("late_ms"),
                  "misses": t["misses"],
                  "flightgear_hz": r.outputs["flightgear"]["packets"] / t["loop_s"]
                  if "flightgear" in getattr(r, "outputs", {}) else None,
                  "hook_us": [hook[len(hook) // 2] * 1e6, hook[int(len(hook) * 0.99)] * 1e6]
                  if hook else None}))
"""

CASES = [("main", ()), ("here", ()), ("here", ("gcs",)), ("here", ("flightgear",)),
         ("here", ("live",)), ("here", ("gcs", "flightgear", "live"))]


def _label(tree: str, outs: tuple) -> str:
    if tree == "main":
        return "main: no outputs"
    return "here: tlog stream" + "".join(" + " + o for o in outs)


def one(tree: Path, spec: dict) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", WORKER, json.dumps(spec)], env=env,
                         capture_output=True, text=True, cwd=tree, timeout=1800)
    if out.returncode:
        raise SystemExit(f"{spec}: {out.stderr.strip().splitlines()[-1]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="scenario2")
    p.add_argument("--controller", default="fcs1")
    p.add_argument("--main", type=Path, default=Path("/work/main"),
                   help="a checkout of main (default /work/main)")
    p.add_argument("--repeat", type=int, default=5, help="lockstep runs per case (median)")
    p.add_argument("--lockstep", type=float, default=60.0, help="s flown in lockstep")
    p.add_argument("--realtime", type=float, default=10.0, help="s flown at realtime pacing")
    a = p.parse_args()
    trees = {"main": a.main.resolve(), "here": HERE}
    base = {"scenario": a.scenario, "controller": a.controller}
    print(f"{a.scenario} {a.controller} inproc, lockstep {a.lockstep:g} s x {a.repeat} "
          f"(medians), realtime {a.realtime:g} s; main = {trees['main']}")
    results: dict = {c: [] for c in CASES}
    for _ in range(a.repeat):  # alternated, so that a busy moment falls on every case alike
        for tree, outs in CASES:
            spec = base | {"tree": tree, "outputs": list(outs), "pace": "lockstep",
                           "duration": a.lockstep}
            results[(tree, outs)].append(one(trees[tree], spec))
    print(f"\n{'lockstep':34} {'steps/s':>9} {'hook p50 us':>12} {'hook p99 us':>12}")
    for (tree, outs), rs in results.items():
        hook = [r["hook_us"] for r in rs if r["hook_us"]]
        times = (f"{statistics.median(h[0] for h in hook):12.1f} "
                 f"{statistics.median(h[1] for h in hook):12.1f}") if hook else f"{'-':>12}"
        print(f"{_label(tree, outs):34} {statistics.median(r['steps_per_s'] for r in rs):9.0f} "
              f"{times}")
    print(f"\n{'realtime':34} {'late p50/p99 ms':>16} {'rtt p50/p99 ms':>16} {'misses':>7} "
          f"{'hook p50/p99 us':>16} {'FlightGear Hz':>13}")
    for tree, outs in CASES:
        r = one(trees[tree], base | {"tree": tree, "outputs": list(outs), "pace": "realtime",
                                     "duration": a.realtime})
        late, rtt, hook = r["late_ms"], r["rtt_ms"], r["hook_us"]
        print(f"{_label(tree, outs):34} {late['p50']:7.3f}/{late['p99']:<8.3f} "
              f"{rtt['p50']:7.3f}/{rtt['p99']:<8.3f} {r['misses']:7d} "
              + (f"{hook[0]:7.1f}/{hook[1]:<8.1f}" if hook else f"{'-':16}")
              + (f" {r['flightgear_hz']:13.1f}" if r["flightgear_hz"] else ""))


if __name__ == "__main__":
    main()
