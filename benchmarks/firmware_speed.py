"""Lockstep speed of the C firmware (issue 20, point 6), medians of repeated flights in one
invocation of scenario 2 (disturbed, 25 Hz):

- QEMU (the Cortex-M4F image) on its default channel, semihosting (target: >= 250 steps/s for
  FCS4, 10x real time), and on the emulated USART1;
- pil-fw in C for the host against pil-fw in Python, both over UDP (target: at least as fast);
- the instructions per step the guest counted (p50 / max of the runs' budgets), and the load they
  imply on a 168 MHz Cortex-M4 (instructions, not cycles).

    python benchmarks/firmware_speed.py                      # FCS4, 3 repeats
    python benchmarks/firmware_speed.py --controller fcs1 --repeats 5
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pil_bench.bench import RunOptions, run  # noqa: E402
from pil_bench.scenario import load_scenario  # noqa: E402

CASES = {  # name: (RunOptions fields, seconds of scenario 2 flown)
    "qemu semihosting": ({"firmware": "qemu"}, 40.0),
    "qemu usart": ({"firmware": "qemu", "qemu_channel": "usart"}, 4.0),
    "c host udp": ({"firmware": "c", "link": "udp"}, 40.0),
    "python pil-fw udp": ({"link": "udp"}, 40.0),
}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controller", default="fcs4")
    p.add_argument("--repeats", type=int, default=3)
    a = p.parse_args(argv)
    sc = load_scenario("scenario2")
    speed: dict[str, list[float]] = {name: [] for name in CASES}
    budget = None
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(a.repeats):  # interleaved, so a slow spell of the machine hits all cases
            for name, (opt, duration) in CASES.items():
                r = run(sc, RunOptions(controller=a.controller, duration=duration,
                                       out=Path(tmp), **opt))
                if r.status != "completed":
                    print(f"{name}: {r.status}: {r.reason}")
                    return 1
                speed[name].append(r.timing["steps_per_s"])
                if name == "qemu semihosting":
                    import json

                    budget = json.loads((r.run_dir / "run.json").read_text())["firmware"]["budget"]
    med = {n: statistics.median(v) for n, v in speed.items()}
    print(f"scenario 2, {a.controller}, lockstep, median of {a.repeats} flights")
    print(f"{'case':<20} {'steps/s':>10}   runs")
    for n, v in speed.items():
        print(f"{n:<20} {med[n]:>10.0f}   {', '.join(f'{x:.0f}' for x in v)}")
    print(f"qemu semihosting / 250 steps/s target: {med['qemu semihosting'] / 250:.2f}")
    print(f"qemu usart / qemu semihosting: {med['qemu usart'] / med['qemu semihosting']:.3f}")
    print(f"c host / python pil-fw (udp): {med['c host udp'] / med['python pil-fw udp']:.2f}")
    if budget:
        t = budget["instr_total"]
        print(f"guest instructions per step (instructions, not cycles): p50 {t['p50']:.0f}, "
              f"p99 {t['p99']:.0f}, max {t['max']:.0f}; parse p50 "
              f"{budget['instr_parse']['p50']:.0f}, control p50 "
              f"{budget['instr_control']['p50']:.0f}, pack p50 {budget['instr_pack']['p50']:.0f}")
        load = budget["load_at_168mhz"]
        print(f"load at 168 MHz and 25 Hz: p50 {load['p50']:.2%}, max {load['max']:.2%}; "
              f"flash {budget['flash_bytes']} B, RAM {budget['ram_bytes']} B")
    return 0


if __name__ == "__main__":
    sys.exit(main())
