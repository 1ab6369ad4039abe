"""The C firmware against the Python reference over the real link (issue 20, point 5b): ISE per
axis (eq. 86) of each flight control system with its default set on both scenarios, disturbed,
at 25 Hz, and of FCS4 with the paper's §4.2 gains at 50 Hz, flown by pil-fw in C over UDP and by
firmware_stub in process (whose rows equal its UDP rows, tests/test_e2e.py). The judgement goes
to JSON; the markdown table is rendered from it.

    python tools/c_equivalence.py --out runs/equivalence      # every flight, table on stdout
    python tools/c_equivalence.py --controllers fcs1 --scenarios scenario2

The host C's rows equal QEMU's bit for bit (tests/test_firmware_link.py), so this holds for the
Cortex-M4F image too.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pil_bench.bench import RunOptions, run  # noqa: E402
from pil_bench.recorder import write_json  # noqa: E402
from pil_bench.scenario import load_scenario  # noqa: E402

TOLERANCE = 0.01  # issue 20: ISE per axis within 1 % of the Python reference
AXES = ("x", "y", "z")
SCENARIOS = ("scenario1", "scenario2")
DEFAULTS = ("fcs1", "fcs2", "fcs3", "fcs4")
PAPER_AT_50 = ("fcs4", "paper", 50.0)  # §4.2's gains at the paper's 50 Hz


def flights(controllers, scenarios) -> list[dict]:
    """(scenario, controller, param_set, rate) of every comparison asked for."""
    plan = [{"scenario": s, "controller": c, "param_set": None, "rate": 25.0}
            for s in scenarios for c in DEFAULTS if c in controllers]
    fcs, pset, rate = PAPER_AT_50
    if fcs in controllers:
        plan += [{"scenario": s, "controller": fcs, "param_set": pset, "rate": rate}
                 for s in scenarios]
    return plan


def float32_gains(sc, controller: str, param_set: str | None) -> dict:
    """Every parameter of the set flown, rounded to float32 as the C holds it: flown by the
    Python reference, the yardstick of how much a rounding of that size moves the ISE."""
    import numpy as np

    from firmware_stub.fcs import lookup

    fcs = lookup(controller)
    sc_set, sc_params = sc.controller_choice(controller)
    chosen = param_set or sc_set or fcs.default_set
    values = dict(fcs.parameter_sets[chosen]) | dict(sc_params)
    return {k: float(np.float32(v)) for k, v in values.items()}


def _ratio(a, b):
    return a / b if a and b is not None else None


def judge(flight: dict, python, c, python32) -> dict:
    """One comparison as data: each axis's ISE both ways, the ratio and whether it is within
    the tolerance; a flight that did not complete is not judged equal. Beside it, the ratio of
    the Python reference flown with its gains rounded to float32 (``python32``, if flown)."""
    row = dict(flight, python_status=python.status, c_status=c.status,
               python32_status=python32.status if python32 else None, axes={})
    for axis in AXES:
        p, q = python.metrics.get("ise", {}).get(axis), c.metrics.get("ise", {}).get(axis)
        p32 = python32.metrics.get("ise", {}).get(axis) if python32 else None
        ratio = _ratio(q, p)
        row["axes"][axis] = {"python": p, "c": q, "ratio": ratio,
                             "within": ratio is not None and abs(ratio - 1.0) <= TOLERANCE,
                             "python_float32_gains": p32, "ratio_float32_gains": _ratio(p32, p)}
    # judged where the Python reference flies; a C flight that fails there is not equal
    row["flies"] = python.status == "completed"
    row["equal"] = (c.status == "completed" and all(a["within"] for a in row["axes"].values())
                    if row["flies"] else None)
    return row


def compare(controllers=DEFAULTS, scenarios=SCENARIOS, out: Path = Path("runs"),
            plan: list[dict] | None = None, yardstick: bool = True) -> dict:
    rows = []
    for flight in plan or flights(controllers, scenarios):
        sc = load_scenario(flight["scenario"])
        opt = dict(controller=flight["controller"], param_set=flight["param_set"],
                   rate=flight["rate"], out=out)
        python = run(sc, RunOptions(link="inproc", **opt))
        c = run(sc, RunOptions(link="udp", firmware="c", **opt))
        python32 = None
        if yardstick:
            gains = float32_gains(sc, flight["controller"], flight["param_set"])
            python32 = run(sc, RunOptions(link="inproc", params=gains, **opt))
        rows.append(judge(flight, python, c, python32)
                    | {"runs": [str(r.run_dir) for r in (python, c, python32) if r]})
    return {"tolerance": TOLERANCE, "comparisons": rows}


VERDICT = {True: "yes", False: "no", None: "not flown (the Python flight does not complete)"}


def _cell(ratio) -> str:
    return f"{ratio:.5f}" if ratio is not None else "—"


def render(result: dict) -> str:
    lines = ["| scenario | controller | set | rate | ISE x C/Py | ISE y C/Py | ISE z C/Py | "
             "within 1 % | Py(float32 gains)/Py x, y, z |", "|---|---|---|---|---|---|---|---|---|"]
    for r in result["comparisons"]:
        cells = [_cell(r["axes"][a]["ratio"]) for a in AXES]
        yard = ", ".join(_cell(r["axes"][a]["ratio_float32_gains"]) for a in AXES)
        lines.append(f"| {r['scenario']} | {r['controller']} | {r['param_set'] or 'default'} | "
                     f"{r['rate']:g} Hz | {' | '.join(cells)} | "
                     f"{VERDICT[r['equal']]} | {yard} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", default=",".join(DEFAULTS))
    p.add_argument("--scenarios", default=",".join(SCENARIOS))
    p.add_argument("--out", type=Path, default=Path("runs") / "equivalence")
    a = p.parse_args(argv)
    result = compare(a.controllers.split(","), a.scenarios.split(","), a.out)
    a.out.mkdir(parents=True, exist_ok=True)
    write_json(a.out / "equivalence.json", result)
    print(render(result))
    return 0 if all(r["equal"] is not False for r in result["comparisons"]) else 1


if __name__ == "__main__":
    sys.exit(main())
