"""The C firmware against the Python reference (issue 20, point 5b): ISE per axis (eq. 86) of
each flight control system with its default set on both scenarios, disturbed, at 25 Hz, and of
FCS4 with the paper's §4.2 gains at 50 Hz. The judgement goes to JSON; the tables are rendered
from it (docs/firmware.md states the criterion and its derivation).

    python tools/c_equivalence.py --out runs/equivalence      # every flight, tables on stdout
    python tools/c_equivalence.py --controllers fcs1 --scenarios scenario2

Per configuration:
- ``python``: firmware_stub in process, the reference;
- ``c``: pil-fw in C over UDP, float32 (its rows equal QEMU's bit for bit,
  tests/test_firmware_link.py, so this holds for the Cortex-M4F image too);
- ``c_core``: the same float32 C core (estimator, controller, mixer) in process behind
  firmware_stub's endpoint (binding.CoreEndpoint), linked with the host's libm where pil-fw in
  C has newlib's: shown beside ``c``, not judged (the same source, math routines that differ
  in the last bit);
- ``c_double``: the same C controllers in their diagnostic double build, in process in place of
  the Python ones: the port operation for operation, which must fly the Python flight exactly;
- ``draws``: the Python flight with its estimate moved by +-u = 6e-8 relative at every step,
  one seed each: the population of flights one ulp of their inputs away from the reference;
- ``blocks`` (only where C is more than 1 % off): the Python flight with one kind of block's
  state rounded to float32 after every update (firmware.twin.blocks).

Each axis is accepted within 1 % of the Python ISE, or, where float32 decides, inside the
prediction interval of the draws: |C - mean| <= t(1 - ALPHA/2, n) s sqrt(1 + 1/(n + 1)) over the
n + 1 Python flights (the reference and its n draws), the interval that holds one more flight of
the same population with probability 1 - ALPHA. A configuration is accepted when its double
build flies the Python flight exactly and every axis is.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pil_bench.bench import RunOptions, firmware_airframe, run  # noqa: E402
from pil_bench.recorder import write_json  # noqa: E402
from pil_bench.scenario import load_scenario  # noqa: E402

TOLERANCE = 0.01  # issue 20: ISE per axis within 1 % of the Python reference
# The band's two-sided false-alarm rate per axis: a correct port fails one of the 30 judged axes
# with probability <= 30 ALPHA = 3 % (Bonferroni).
ALPHA = 0.001
DRAWS = 6  # perturbed Python flights per configuration
AXES = ("x", "y", "z")
SCENARIOS = ("scenario1", "scenario2")
DEFAULTS = ("fcs1", "fcs2", "fcs3", "fcs4")
PAPER_AT_50 = ("fcs4", "paper", 50.0)  # §4.2's gains at the paper's 50 Hz


def flights(controllers=DEFAULTS, scenarios=SCENARIOS) -> list[dict]:
    """(scenario, controller, param_set, rate) of every configuration asked for."""
    plan = [{"scenario": s, "controller": c, "param_set": None, "rate": 25.0}
            for s in scenarios for c in DEFAULTS if c in controllers]
    fcs, pset, rate = PAPER_AT_50
    if fcs in controllers:
        plan += [{"scenario": s, "controller": fcs, "param_set": pset, "rate": rate}
                 for s in scenarios]
    return plan


@contextmanager
def autopilot(kind: str, arg=None):
    """The in-process autopilot of the bench's inproc link for one flight: firmware_stub's
    endpoint with the controller of ``kind`` ("python", "c_double", "draw" with a seed, "block"
    with a block kind), or the C core's endpoint ("c_core")."""
    import functools

    import firmware_stub.endpoint as endpoint
    from firmware import binding, twin

    saved = endpoint.lookup, endpoint.Endpoint
    if kind == "c_core":
        endpoint.Endpoint = binding.CoreEndpoint
    elif kind == "c_double":
        endpoint.lookup = functools.partial(binding.controller_class, precision="double")
    elif kind == "draw":
        endpoint.lookup = functools.partial(twin.perturbed_class, seed=arg)
    elif kind == "block":
        endpoint.lookup = functools.partial(twin.rounded_class, kind=arg)
    try:
        yield
    finally:
        endpoint.lookup, endpoint.Endpoint = saved


def fly(flight: dict, kind: str, arg, out: Path) -> dict:
    """One flight (in a worker): its status, reason, ISE per axis and run folder."""
    # the C over UDP as a user flies it; the in-process flights over the direct link (inproc's
    # rows bit for bit without their bytes, tests/test_direct.py) and lean: only ISE is read
    how = {"link": "udp", "firmware": "c"} if kind == "c" else {"link": "direct", "lean": True}
    opt = RunOptions(controller=flight["controller"], param_set=flight["param_set"],
                     rate=flight["rate"], out=out, internals=False, **how)
    with autopilot(kind, arg):
        r = run(load_scenario(flight["scenario"]), opt)
    return {"status": r.status, "reason": r.reason, "ise": r.metrics.get("ise", {}),
            "run": str(r.run_dir)}


def block_kinds(flight: dict) -> list[str]:
    """The kinds of block of the controller flown (firmware.twin.blocks), in the order it holds
    them, after the estimate it is given (firmware.twin.ESTIMATE)."""
    from firmware.twin import ESTIMATE, blocks
    from firmware_stub.airframe import Airframe
    from firmware_stub.fcs import lookup

    sc = load_scenario(flight["scenario"])
    airframe = Airframe.from_mapping(firmware_airframe(sc.vehicle))
    return [ESTIMATE, *blocks(lookup(flight["controller"])(airframe, 1.0 / flight["rate"],
                                                          flight["param_set"]))]


def band(python: float, draws: list[float], alpha: float = ALPHA) -> dict:
    """The prediction interval of one more flight of the population {python, *draws}: Student's
    t with n = len(draws) degrees of freedom (n + 1 flights, mean and sample deviation)."""
    from scipy import stats

    pop = [python, *draws]
    n = len(pop)
    mean = sum(pop) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in pop) / (n - 1))
    half = float(stats.t.ppf(1.0 - alpha / 2.0, n - 1)) * sd * math.sqrt(1.0 + 1.0 / n)
    return {"mean": mean, "sd": sd, "half_width": half, "lo": mean - half, "hi": mean + half}


def judge(flight: dict, python: dict, c: dict, c_double: dict, draws: list[dict],
          c_core: dict | None = None, blocks: dict | None = None) -> dict:
    """One configuration as data: per axis the ISE of each flight, C's ratio to the Python
    reference, within 1 %, the draws' prediction interval and whether C lies in it (no band
    without draws); whether the double build flew the Python flight exactly; the verdict."""
    completed = [f["status"] == "completed" for f in (python, c, c_double, *draws)]
    row = dict(flight, statuses={"python": python["status"], "c": c["status"],
                                 "c_double": c_double["status"],
                                 "draws": [d["status"] for d in draws]},
               reasons={k: f["reason"] for k, f in (("python", python), ("c", c),
                                                    ("c_double", c_double))
                        if f["status"] != "completed"},
               axes={}, flies=python["status"] == "completed")
    if not row["flies"]:  # judged only where the Python reference flies
        row.update(exact=None, accepted=None)
        return row
    for a in AXES:
        p, q = python["ise"][a], c["ise"].get(a)
        ratio = q / p if q is not None else None
        within = ratio is not None and abs(ratio - 1.0) <= TOLERANCE
        b = band(p, [d["ise"][a] for d in draws]) if draws and all(completed[3:]) else None
        in_band = b is not None and q is not None and b["lo"] <= q <= b["hi"]
        row["axes"][a] = {
            "python": p, "c": q, "ratio": ratio, "c_double": c_double["ise"].get(a),
            "c_core_ratio": (c_core["ise"][a] / p if c_core and c_core["status"] == "completed"
                             else None),
            "draws": [d["ise"].get(a) for d in draws], "band": b,
            "band_ratio": (b["lo"] / p, b["hi"] / p) if b else None,
            "within_1_percent": within, "in_band": in_band,
            "blocks": {k: f["ise"].get(a) / p if f["status"] == "completed" else None
                       for k, f in (blocks or {}).items()}}
    row["exact"] = c_double["ise"] == python["ise"]
    row["accepted"] = (all(completed) and row["exact"]
                       and all(v["within_1_percent"] or v["in_band"]
                               for v in row["axes"].values()))
    return row


def compare(plan: list[dict], out: Path, draws: int = DRAWS, jobs: int | None = None,
            blocks: bool = True, core: bool = True, every_band: bool = True) -> dict:
    """Fly every configuration of ``plan``, ``jobs`` flights at once (default: one per core),
    and judge each; with ``blocks``, the block-rounded flights where C is more than 1 % off;
    with ``core``, the in-process C core's flight (shown, not judged). Without ``every_band``
    the draws are flown only where C is more than 1 % off on some axis, the one place the
    judgement reads their band: the same verdicts, the table's band column empty elsewhere."""
    jobs = jobs or os.cpu_count() or 1
    with ProcessPoolExecutor(jobs) as pool:
        sub = {}

        def fly_draws(i):
            for s in range(1, draws + 1):
                sub[i, "draw", s] = pool.submit(fly, plan[i], "draw", s, out)

        for i, flight in enumerate(plan):
            sub[i, "c"] = pool.submit(fly, flight, "c", None, out)  # first: it waits on UDP
            sub[i, "python"] = pool.submit(fly, flight, "python", None, out)
            sub[i, "c_double"] = pool.submit(fly, flight, "c_double", None, out)
            if core:
                sub[i, "c_core"] = pool.submit(fly, flight, "c_core", None, out)
            if every_band:
                fly_draws(i)
        first = {k: sub[k].result() for k in list(sub) if k[1] in ("c", "python")}
        outside = [i for i in range(len(plan)) if first[i, "python"]["status"] == "completed"
                   and not _within(first[i, "python"], first[i, "c"])]
        if not every_band:
            for i in outside:
                fly_draws(i)
        rounded = {(i, k): pool.submit(fly, plan[i], "block", k, out)
                   for i in (outside if blocks else ()) for k in block_kinds(plan[i])}
        got = {k: f.result() for k, f in sub.items()}
        got_blocks = {k: f.result() for k, f in rounded.items()}
    rows = []
    for i, flight in enumerate(plan):
        kinds = {k: f for (j, k), f in got_blocks.items() if j == i}
        flown = [got[i, "draw", s] for s in range(1, draws + 1) if (i, "draw", s) in got]
        rows.append(judge(flight, got[i, "python"], got[i, "c"], got[i, "c_double"], flown,
                          got.get((i, "c_core")), kinds))
    return {"tolerance": TOLERANCE, "alpha": ALPHA, "draws": draws, "comparisons": rows}


def _within(python: dict, c: dict) -> bool:
    return c["status"] == "completed" and all(
        abs(c["ise"][a] / python["ise"][a] - 1.0) <= TOLERANCE for a in AXES)


VERDICT = {True: "yes", False: "no", None: "not judged (the Python flight does not complete)"}


def _how(row: dict) -> str:
    if not row["accepted"]:
        return VERDICT[row["accepted"]]
    if all(v["within_1_percent"] for v in row["axes"].values()):
        return "yes, within 1 %"
    return "yes, float32's band"


def render(result: dict) -> str:
    """The equivalence table and, for the rows outside 1 %, the blocks' table."""
    lines = ["| scenario | FCS | set | rate | ISE C/Python x, y, z | C double = Python "
             "| band of the draws (C/Python), x; y; z | accepted | in-process C core (host "
             "libm)/Python x, y, z |", "|---|---|---|---|---|---|---|---|---|"]
    for r in result["comparisons"]:
        head = f"| {r['scenario']} | {r['controller']} | {r['param_set'] or 'default'} | " \
               f"{r['rate']:g} Hz |"
        if not r["flies"]:
            lines.append(f"{head} — | — | — | {VERDICT[None]} | — |")
            continue
        ratios = ", ".join(_num(r["axes"][a]["ratio"]) for a in AXES)
        bands = "; ".join(_interval(r["axes"][a]["band_ratio"]) for a in AXES)
        core = ", ".join(_num(r["axes"][a]["c_core_ratio"]) for a in AXES)
        lines.append(f"{head} {ratios} | {'yes' if r['exact'] else 'no'} | {bands} | "
                     f"{_how(r)} | {core} |")
    with_blocks = [r for r in result["comparisons"] if r["flies"]
                   and any(v["blocks"] for v in r["axes"].values())]
    if with_blocks:
        lines += ["", "| scenario | FCS | set | rate | ISE C/Python x, y, z | Python with one kind "
                  "of block rounded to float32 after every update / Python, x, y, z |",
                  "|---|---|---|---|---|---|"]
        for r in with_blocks:
            c = ", ".join(_num(r["axes"][a]["ratio"]) for a in AXES)
            cells = "; ".join(f"{k} {', '.join(_num(r['axes'][a]['blocks'][k]) for a in AXES)}"
                              for k in r["axes"]["x"]["blocks"])
            lines.append(f"| {r['scenario']} | {r['controller']} | {r['param_set'] or 'default'}"
                         f" | {r['rate']:g} Hz | {c} | {cells} |")
    return "\n".join(lines)


def _num(v) -> str:
    return f"{v:.4f}" if v is not None else "—"


def _interval(iv) -> str:
    return f"{iv[0]:.3f}–{iv[1]:.3f}" if iv else "—"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", default=",".join(DEFAULTS))
    p.add_argument("--scenarios", default=",".join(SCENARIOS))
    p.add_argument("--draws", type=int, default=DRAWS)
    p.add_argument("--jobs", type=int, default=None, help="flights at once (default: cores)")
    p.add_argument("--out", type=Path, default=Path("runs") / "equivalence")
    a = p.parse_args(argv)
    if a.draws < 2:
        p.error("--draws must be at least 2 (a deviation needs two flights beside the reference)")
    a.out.mkdir(parents=True, exist_ok=True)
    result = compare(flights(a.controllers.split(","), a.scenarios.split(",")), a.out, a.draws,
                     a.jobs)
    write_json(a.out / "equivalence.json", result)
    print(render(result))
    return 0 if all(r["accepted"] is not False for r in result["comparisons"]) else 1


if __name__ == "__main__":
    sys.exit(main())
