"""One flight control system's periods replayed from a real flight, this tree against a checkout
beside it: the estimates, setpoints and achieved wrenches its update saw in one in-process
flight of this tree are recorded, then fed, open loop, to each tree's controller (each tree in
a process of its own, the trees alternated, medians taken), for each parameter set asked for.
Prints the CPU per period (update + allocated, perf_counter) and whether the two trees' outputs
(the wrench and every internal value, each period) are the same bit for bit, or where they
first differ: a change meant to make a controller faster, not different, is checked on the
inputs of a flight rather than of a hover (benchmarks/fcs_update.py). Asserts nothing.

    python benchmarks/fcs_replay.py --base /work/wt/prev                   # fcs4, every set
    python benchmarks/fcs_replay.py --base ../main-ab --controller fcs1 --scenario scenario1
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np
from speed import alternated, in_tree, load  # benchmarks/speed.py: a tree's code in its process

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE))

from firmware_stub.fcs import lookup  # noqa: E402  (this tree's registry: sets and internals)

RECORD = """if True:
    import json, pickle, sys, tempfile
    from pathlib import Path
    from firmware_stub.fcs import lookup
    from firmware_stub.signals import Setpoint, StateEstimate
    from pil_bench.bench import RunOptions, run
    from pil_bench.scenario import load_scenario

    args = json.loads(sys.argv[1])
    cls = lookup(args["controller"])
    periods = []
    update, allocated = cls.update, cls.allocated

    def recorded_update(self, est, sp, out):
        periods.append([[getattr(est, n) for n in StateEstimate.__slots__],
                        [getattr(sp, n) for n in Setpoint.__slots__], None])
        return update(self, est, sp, out)

    def recorded_allocated(self, achieved):
        periods[-1][2] = list(achieved)
        return allocated(self, achieved)

    cls.update, cls.allocated = recorded_update, recorded_allocated
    scenario = load_scenario(args["scenario"])
    with tempfile.TemporaryDirectory() as out:
        r = run(scenario, RunOptions(link="inproc", controller=args["controller"],
                                     duration=args["duration"], out=Path(out)))
    with open(args["inputs"], "wb") as fh:
        pickle.dump(periods, fh)
    print(json.dumps({"status": r.status, "periods": len(periods)}))
"""

REPLAY = """if True:
    import json, pickle, struct, sys, time
    from firmware_stub.airframe import Airframe
    from firmware_stub.fcs import lookup
    from firmware_stub.signals import Setpoint, StateEstimate, Wrench
    from pil_bench.bench import firmware_airframe
    from pil_bench.scenario import load_scenario

    args = json.loads(sys.argv[1])
    scenario = load_scenario(args["scenario"])
    airframe = Airframe.from_mapping(firmware_airframe(scenario.vehicle))
    cls = lookup(args["controller"])
    with open(args["inputs"], "rb") as fh:
        periods = pickle.load(fh)
    est_names, sp_names = StateEstimate.__slots__, Setpoint.__slots__

    def replay(param_set, out=None):
        fcs = cls(airframe, scenario.dt, param_set)
        est, sp, wrench = StateEstimate(), Setpoint(), Wrench()
        internals = [0.0] * len(cls.internals)
        row = struct.Struct(f"<{4 + len(internals)}d")
        spent = 0.0
        for e, s, achieved in periods:
            for name, v in zip(est_names, e):
                setattr(est, name, v)
            for name, v in zip(sp_names, s):
                setattr(sp, name, v)
            t0 = time.perf_counter()
            fcs.update(est, sp, wrench)
            if achieved is not None:
                fcs.allocated(achieved)
            spent += time.perf_counter() - t0
            if out is not None:
                fcs.internal_values(internals)
                out.write(row.pack(wrench.u_z, wrench.u_phi, wrench.u_theta, wrench.u_psi,
                                   *internals))
        return spent / len(periods) * 1e6

    result = {}
    for param_set in args["sets"]:
        with open(args["outputs"] + "." + param_set, "wb") as fh:
            replay(param_set, fh)
        result[param_set] = [replay(param_set) for _ in range(args["inner"])]
    print(json.dumps(result))
"""


def first_difference(a: np.ndarray, b: np.ndarray, columns: list[str]) -> str:
    """Where two replays' outputs first differ (float64 bit patterns), as text."""
    if a.shape != b.shape:
        return f"different shapes {a.shape} and {b.shape}"
    diff = np.argwhere(a.view(np.uint64) != b.view(np.uint64))
    if not len(diff):
        return "the same bit for bit"
    k, c = diff[0]
    rows = len(np.unique(diff[:, 0]))
    return (f"DIFFERENT: first at period {k}, {columns[c]} ({float(a[k, c])!r} against "
            f"{float(b[k, c])!r}); {rows} of {len(a)} periods differ")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--base", type=Path, required=True, help="the other tree (a checkout of main)")
    p.add_argument("--controller", default="fcs4")
    p.add_argument("--sets", default=None, help="parameter sets, comma-separated (default: all)")
    p.add_argument("--scenario", default="scenario2")
    p.add_argument("--duration", type=float, default=400.0, help="s of the recorded flight")
    p.add_argument("--repeat", type=int, default=5, help="processes per tree, alternated")
    p.add_argument("--inner", type=int, default=3, help="replays per process")
    a = p.parse_args()
    if not (a.base / "firmware_stub").is_dir():
        raise SystemExit(f"--base {a.base}: no firmware_stub there (not a checkout of the bench)")
    if a.base.resolve() == HERE:
        raise SystemExit(f"--base {a.base} is this tree: give a checkout beside it")
    try:
        cls = lookup(a.controller)
    except ValueError as err:
        raise SystemExit(f"--controller: {err}") from None
    sets = a.sets.split(",") if a.sets else list(cls.parameter_sets)
    unknown = [s for s in sets if s not in cls.parameter_sets]
    if unknown:
        raise SystemExit(f"--sets: {a.controller} has no set {', '.join(unknown)} "
                         f"(it has {', '.join(cls.parameter_sets)})")
    columns = ["u_z", "u_phi", "u_theta", "u_psi", *cls.internals]
    trees = {"base": a.base.resolve(), "here": HERE}
    with tempfile.TemporaryDirectory() as tmp:
        inputs = str(Path(tmp) / "inputs.pickle")
        got = in_tree(HERE, RECORD, {"controller": a.controller, "scenario": a.scenario,
                                     "duration": a.duration, "inputs": inputs})
        print(f"{a.controller}: {got['periods']} periods of {a.scenario} recorded in this tree "
              f"({got['status']}); replayed {a.repeat} x {a.inner} times a tree ({load()})")
        outputs = {tree: str(Path(tmp) / name) for name, tree in trees.items()}
        runs = alternated(trees, a.repeat, lambda tree: in_tree(tree, REPLAY, {
            "controller": a.controller, "scenario": a.scenario, "sets": sets, "inputs": inputs,
            "inner": a.inner, "outputs": outputs[tree]}))
        print(f"{'set':10s} {'base us/period':>15s} {'here us/period':>15s} {'here/base':>10s}"
              f"   outputs")
        for s in sets:
            us = {name: statistics.median(t for r in runs[name] for t in r[s]) for name in trees}
            read = {name: np.fromfile(outputs[tree] + "." + s).reshape(-1, len(columns))
                    for name, tree in trees.items()}
            print(f"{s:10s} {us['base']:15.1f} {us['here']:15.1f} {us['here'] / us['base']:10.2f}"
                  f"   {first_difference(read['base'], read['here'], columns)}")
    print(f"({load()})")


if __name__ == "__main__":
    main()
