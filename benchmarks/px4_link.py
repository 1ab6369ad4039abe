"""The px4 profile against the PX4 emulation the bench starts: how fast SITL's lockstep steps
(plant steps per wall-clock second during the mission, the round trip of each step), and in
HITL over a pseudo-terminal the rate HIL_ACTUATOR_CONTROLS arrives at and the age of the command
each step applies. Medians over ``--repeat`` flights; figures only, no verdict.

    PYTHONPATH=. python benchmarks/px4_link.py --duration 5 --repeat 3
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

from pil_bench.bench import RunOptions, run
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario


def mission_wall(run_dir: Path) -> float:
    """Wall-clock seconds from the mission's start to the scenario's end (events.jsonl)."""
    at = {}
    for line in (run_dir / "events.jsonl").read_text().splitlines():
        e = json.loads(line)
        if e["kind"] == "phase":
            at[e["phase"]] = e["t_wall"]
    return at["end"] - at["mission"]


def fly(link: str, duration: float, out: Path) -> dict:
    r = run(load_scenario("scenario1").nominal(),
            RunOptions(link=link, autopilot="px4", duration=duration, out=out,
                       emulation_gps_check=0.3, px4_end="disarm", log_rows="every-step"))
    if not r.ok:
        raise SystemExit(f"{link}: {r.status}: {r.reason}")
    info = json.loads((r.run_dir / "run.json").read_text())
    c = read_steps(r.run_dir, ["rtt_ms", "phase"])
    rtt = c["rtt_ms"][c["phase"] == 1]
    return {"steps_per_s": duration * info["px4"]["plant_rate_hz"] / mission_wall(r.run_dir),
            "rtt_p50": float(statistics.median(rtt)),
            "rtt_p99": float(sorted(rtt)[int(0.99 * (len(rtt) - 1))]),
            "actuator_hz": info["px4"].get("actuator_rate_hz")}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--duration", type=float, default=5.0, help="seconds of scenario per flight")
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for link, name in (("tcp", "SITL over TCP, lockstep"), ("serial", "HITL over a pty")):
            runs = [fly(link, a.duration, Path(tmp)) for _ in range(a.repeat)]
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]
                   if runs[0][k] is not None}
            print(f"{name}: median of {a.repeat} flights of {a.duration:g} s: "
                  f"{med['steps_per_s']:.0f} plant steps per wall second, "
                  f"{'round trip' if link == 'tcp' else 'command age'} p50 "
                  f"{med['rtt_p50']:.2f} ms, p99 {med['rtt_p99']:.2f} ms"
                  + (f", HIL_ACTUATOR_CONTROLS at {med['actuator_hz']:.0f} Hz"
                     if "actuator_hz" in med else ""))


if __name__ == "__main__":
    main()
