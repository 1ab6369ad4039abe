"""The cost of the parts of a step that record it, this tree against a checkout beside it: the
row written to steps.bin (``Recorder.row``), the step's frames appended to the tlog
(``Recorder.tlog``), and the GCS stream every run's tlog carries (``TlogStream.step``). Each
tree flies one in-process flight in a process of its own, keeping the rows and the tlog's
frames as they were handed over; then each part is called again on them alone, timed
(perf_counter), the trees alternated, medians taken. Prints figures; asserts nothing.

    python benchmarks/step_parts.py --base /tmp/main-before
    python benchmarks/step_parts.py --base ../main-ab --controller fcs4 --repeat 9
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from speed import in_tree, load  # benchmarks/speed.py: a tree's code in its own process

HERE = Path(__file__).resolve().parents[1]

REPLAY = """if True:
    import json, statistics, sys, tempfile, time
    from pathlib import Path
    from pil_bench.bench import RunOptions, run
    from pil_bench.recorder import Recorder
    from pil_bench.scenario import load_scenario
    from pil_bench.vehicle import TlogStream

    args = json.loads(sys.argv[1])
    rows, batches, flights = [], [], []
    start, step, tlog = TlogStream.start, TlogStream.step, Recorder.tlog

    def kept_start(self, flight):
        flights.append(flight)
        start(self, flight)

    def kept_step(self, row):
        rows.append(list(row))
        step(self, row)

    def kept_tlog(self, frames, t=None):
        batches.append((list(frames), t))
        tlog(self, frames, t)

    TlogStream.start, TlogStream.step, Recorder.tlog = kept_start, kept_step, kept_tlog
    with tempfile.TemporaryDirectory() as out:
        run(load_scenario(args["scenario"]), RunOptions(
            link="inproc", controller=args["controller"], duration=args["duration"],
            out=Path(out)))
        TlogStream.start, TlogStream.step, Recorder.tlog = start, step, tlog
        flight = flights[0]
        flight.tlog = lambda frames, t=None: None  # the stream alone, not the file under it
        rec = Recorder(Path(out) / ".", [f"c{i}" for i in range(len(rows[0]))], {}, dt=0.04)

        def stream():
            s = TlogStream()
            s.start(flight)
            for r in rows:
                s.step(r)

        def write_rows():
            for r in rows:
                rec.row(r)

        def write_tlog():
            for frames, t in batches:
                rec.tlog(frames, t)

        out_ = {}
        for name, part, n in (("TlogStream.step", stream, len(rows)),
                              ("Recorder.row", write_rows, len(rows)),
                              ("Recorder.tlog", write_tlog, len(rows))):
            times = []
            for _ in range(args["inner"]):
                t0 = time.perf_counter()
                part()
                times.append((time.perf_counter() - t0) / n * 1e6)
            out_[name] = statistics.median(times)
    print(json.dumps(out_))
"""


def replay(tree: Path, a) -> dict:
    return in_tree(tree, REPLAY, {"scenario": a.scenario, "controller": a.controller,
                                  "duration": a.duration, "inner": 5})


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", type=Path, required=True, help="the checkout to compare against")
    p.add_argument("--scenario", default="scenario2")
    p.add_argument("--controller", default="fcs1")
    p.add_argument("--duration", type=float, default=40.0, help="s of the flight replayed")
    p.add_argument("--repeat", type=int, default=5, help="processes per tree, alternated")
    p.add_argument("--each", action="store_true", help="print each process's figures too")
    a = p.parse_args()
    trees = {"base": a.base.resolve(), "here": HERE}
    got: dict[str, list[dict]] = {k: [] for k in trees}
    for _ in range(a.repeat):
        for name, tree in trees.items():
            got[name].append(replay(tree, a))
            if a.each:  # a process slowed whole (another load on the machine) shows here
                print(name, {k: round(v, 2) for k, v in got[name][-1].items()})
    print(f"{a.scenario} {a.controller}, {a.duration:g} s in-process, replayed; base {a.base}, "
          f"medians of {a.repeat} processes (each the median of 5 passes), us per step")
    print(f"{'part':18s} {'base':>8s} {'here':>8s} {'here/base':>10s}")
    for part in got["here"][0]:
        b = statistics.median(r[part] for r in got["base"])
        h = statistics.median(r[part] for r in got["here"])
        print(f"{part:18s} {b:8.2f} {h:8.2f} {h / b:9.2f}x")
    print(f"({load()})")


if __name__ == "__main__":
    main()
