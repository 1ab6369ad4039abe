"""metrics.chatter on real flights: FCS1-FCS4 on both scenarios at the scenario's rate with
their default sets, as written, with the sensor errors off (gyro and position: what is left is
switching, not noise passed through) and with every source off, per input the switching and
the broadband part (fractions of the input's authority), the largest line ratio and the
verdict. The figures are the report's: metrics.chatter on the commanded wrench against the
rotors' authority of the run's vehicle, as the study's judge.activity and the campaign's
table compute them. Prints one table; asserts nothing.

    python benchmarks/chatter_flights.py                     # 24 flights, 1.5 min on 2 shared cores
    python benchmarks/chatter_flights.py --read runs/chatter # the table again from the folders

Each flight is what `pil-run SCENARIO --controller FCS` flies, plus for the variants
`--set sensors.gyro.enabled=false --set sensors.position.enabled=false` (sensors-off) or
`--nominal` (nominal).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pil_bench import plant  # noqa: E402
from pil_bench.metrics import WRENCH, chatter, wrench  # noqa: E402
from pil_bench.runs import load_run  # noqa: E402

CONTROLLERS = ("fcs1", "fcs2", "fcs3", "fcs4")
SCENARIOS = ("scenario1", "scenario2")
SENSORS = ("sensors.gyro", "sensors.position")
VARIANTS = {"as-flown": lambda sc: sc, "sensors-off": lambda sc: sc.without(*SENSORS),
            "nominal": lambda sc: sc.nominal()}


def fly(out: Path, variants: list[str]) -> None:
    from pil_bench.bench import RunOptions, run
    from pil_bench.scenario import load_scenario

    for name in SCENARIOS:
        for variant in variants:
            sc = VARIANTS[variant](load_scenario(name))
            for c in CONTROLLERS:
                r = run(sc, RunOptions(controller=c, out=out / variant))
                print(f"{name} {variant} {c}: {r.status} ({r.reason}) {r.run_dir}",
                      file=sys.stderr)


def table(out: Path) -> None:
    """One row per flight; per input the switching / broadband parts in % of the authority and
    (in brackets) the Nyquist line's power over the continuum's; **chattering** in bold."""
    print("| scenario | sources | FCS (set) | status | seed | rate Hz | "
          + " | ".join(WRENCH) + " |")
    print("|---" * (6 + len(WRENCH)) + "|")
    runs = [(run_json.parent.parent.name, load_run(run_json.parent))
            for run_json in out.glob("*/*/run.json")]
    runs.sort(key=lambda vr: (vr[1].scenario, list(VARIANTS).index(vr[0]), vr[1].controller))
    for variant, r in runs:
        full = dict(zip(WRENCH, plant.authority(plant.PlantParams.from_vehicle(
            r.info["vehicle"]["resolved"]))))
        parts = {u: chatter(wrench(r.cols, u), full[u]) for u in WRENCH}
        cells = []
        for u in WRENCH:
            p = parts[u]
            cell = f"{100 * p['switching']:.3g} / {100 * p['broadband']:.3g}"
            cells.append((f"**{cell}**" if p["chattering"] else cell)
                         + f" ({p['line_ratio']:.3g})")
        print(f"| {r.scenario} | {variant} | {r.label} | {r.status} | {r.seed} | {r.rate:g} | "
              + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/chatter"))
    ap.add_argument("--read", type=Path, help="print the table of these flights, fly none")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    a = ap.parse_args()
    if a.read is None:
        fly(a.out, a.variants.split(","))
    table(a.read or a.out)


if __name__ == "__main__":
    main()
