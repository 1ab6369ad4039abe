"""The step file's cost per row: producing it at a run's end from steps.bin, and reading it back
(pil-report, pil-compare), this tree against a checkout of main beside it. Every case in a
process of its own on a fresh copy of one flight's rows, cases alternated, CPU time of the call
alone (imports before the clock starts; their cost printed apart). Prints figures; asserts
nothing.

    python benchmarks/step_file.py                       # scenario 2, FCS4, 50 s at 400 Hz
    python benchmarks/step_file.py --main /work/main --repeat 5

Targets (issue 19.3, 19.5): producing the step file <= 5 us per step; reading it in a fraction of
main's 47.5 us per row.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

# name -> (tree, the timed statement, the file it reads, the file whose size is shown); ``d`` is
# the run folder
CASES = {
    "produce: main, steps.csv (%.17g)": ("main", "write_csv(d, cols)", "steps.bin", "steps.csv"),
    "produce: here, steps.parquet": ("here", "write_parquet(d, cols)", "steps.bin",
                                     "steps.parquet"),
    "produce: here, pil-export's steps.csv (Arrow)": ("here", "export_csv(d)", "steps.bin",
                                                      "steps.csv"),
    "read: main, steps.csv, every column": ("main", "read_steps(d)", "steps.csv", "steps.csv"),
    "read: here, steps.parquet, every column": ("here", "read_steps(d)", "steps.parquet",
                                                "steps.parquet"),
    "read: here, steps.parquet, run_metrics' columns": (
        "here", "read_steps(d, METRICS)", "steps.parquet", "steps.parquet"),
    "read: here, an earlier folder's steps.csv, every column": (
        "here", "read_steps(d)", "steps.csv", "steps.csv"),
}
SETUP = {
    "main": "import numpy\nfrom pil_bench.recorder import read_steps, write_csv",
    "here": "import numpy, pyarrow, pyarrow.csv, pyarrow.parquet\n"
            "from pil_bench.recorder import export_csv, read_steps, write_parquet\n"
            "METRICS = ('t', 'x', 'y', 'z', 'ref_x', 'ref_y', 'ref_z', 'u_z', 'u_phi', "
            "'u_theta', 'u_psi', 'cmd_u_z', 'cmd_u_phi', 'cmd_u_theta', 'cmd_u_psi')",
}
TIMED = """if True:
    import json, sys, time
    from pathlib import Path
    t0 = time.process_time()
    {setup}
    imports = time.process_time() - t0
    d = Path(sys.argv[1])
    cols = json.loads((d / "columns.json").read_text())
    t0, w0 = time.process_time(), time.perf_counter()
    {statement}
    print(json.dumps({{"cpu": time.process_time() - t0, "wall": time.perf_counter() - w0,
                       "imports": imports}}))
"""


def flight(out: Path, scenario: str, controller: str, rate: float, duration: float) -> Path:
    """One flight of this tree; its folder gets steps.bin (the rows as the bench streams them)
    and steps.csv as main writes it, beside its steps.parquet."""
    sys.path.insert(0, str(HERE))
    import numpy as np

    from pil_bench.bench import RunOptions, run
    from pil_bench.recorder import read_steps
    from pil_bench.scenario import load_scenario

    r = run(load_scenario(scenario), RunOptions(controller=controller, rate=rate,
                                                duration=duration, out=out))
    if not r.ok:
        raise SystemExit(f"the flight did not complete: {r.reason}")
    cols = read_steps(r.run_dir)
    data = np.column_stack(list(cols.values()))
    data.tofile(r.run_dir / "steps.bin")
    with open(r.run_dir / "steps.csv", "w") as fh:  # main's format, for its reader
        fh.write(",".join(cols) + "\n")
        fmt = ",".join(["%.17g"] * len(cols)) + "\n"
        for row in data.tolist():
            fh.write(fmt % tuple(row))
    return r.run_dir


SHIPPED = """if True:
    import pickle, sys
    from pathlib import Path
    from pil_bench import figures
    from pil_bench.compare import load_run
    r = load_run(Path(sys.argv[1]))
    jobs = figures.figure_jobs([(f"run {i}", r.cols) for i in range(4)], Path(sys.argv[2]))
    sizes = [len(pickle.dumps(job)) for job in jobs]
    print(sum(sizes), len(sizes))
"""


def shipped(tree: Path, source: Path, scratch: Path) -> tuple[int, int]:
    """Bytes pickled to the workers for one comparison's figures (four runs, here the same
    run four times): pil-report --jobs N sends each figure task this."""
    d = scratch / "shipped"
    shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(source, d)
    (d / ("steps.parquet" if tree != HERE else "steps.csv")).unlink()
    done = subprocess.run([sys.executable, "-c", SHIPPED, str(d), str(scratch / "figures")],
                          env=dict(os.environ, PYTHONPATH=str(tree)), capture_output=True,
                          text=True, cwd=tree)
    if done.returncode != 0:
        raise SystemExit(f"{tree}: {done.stderr[-2000:]}")
    total, tasks = done.stdout.split()
    return int(total), int(tasks)


def one(case: str, trees: dict, source: Path, scratch: Path) -> dict:
    tree, statement, reads, shown = CASES[case]
    d = scratch / "run"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir()
    shutil.copy(source / "columns.json", d)
    shutil.copy(source / reads, d)
    code = TIMED.format(setup=SETUP[tree].replace("\n", "\n    "), statement=statement)
    env = dict(os.environ, PYTHONPATH=str(trees[tree]))
    done = subprocess.run([sys.executable, "-c", code, str(d)], env=env, capture_output=True,
                          text=True, cwd=trees[tree])
    if done.returncode != 0:
        raise SystemExit(f"{case}: {done.stderr[-2000:]}")
    out = json.loads(done.stdout.strip().splitlines()[-1])
    out["size"] = (d / shown).stat().st_size
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="scenario2")
    p.add_argument("--controller", default="fcs4")
    p.add_argument("--rate", type=float, default=400.0)
    p.add_argument("--duration", type=float, default=50.0)
    p.add_argument("--repeat", type=int, default=5, help="runs per case (median taken)")
    p.add_argument("--main", default="/work/main", help="a checkout of main")
    a = p.parse_args()
    trees = {"here": HERE, "main": Path(a.main).resolve()}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        source = flight(tmp / "flight", a.scenario, a.controller, a.rate, a.duration)
        rows = int(round(a.rate * a.duration))
        ncols = len(json.loads((source / "columns.json").read_text()))
        results = {c: [] for c in CASES}
        for _ in range(a.repeat):
            for case in CASES:  # alternated: drift of the machine hits every case alike
                results[case].append(one(case, trees, source, tmp))
        ships = {name: shipped(tree, source, tmp) for name, tree in trees.items()}
    print(f"{a.scenario} / {a.controller}, {rows} rows of {ncols} columns; medians of {a.repeat}"
          f" (min..max), CPU time of the call; main = {trees['main']}")
    width = max(map(len, CASES))
    print(f"{'case':{width}}  us/row (CPU)      us/row (wall)  imports s  file bytes/row")
    for case, rs in results.items():
        cpu = [r["cpu"] / rows * 1e6 for r in rs]
        wall = statistics.median(r["wall"] for r in rs) / rows * 1e6
        size = statistics.median(r["size"] for r in rs) / rows
        print(f"{case:{width}}  {statistics.median(cpu):6.2f} ({min(cpu):.2f}..{max(cpu):.2f})"
              f"  {wall:8.2f}  {statistics.median(r['imports'] for r in rs):9.3f}  {size:8.0f}")
    for name, (total, tasks) in ships.items():
        print(f"figures of four such runs, {name}: {total / 1e6:.2f} MB pickled to the workers "
              f"for {tasks} figure tasks ({total / tasks / 1e3:.1f} kB a task)")


if __name__ == "__main__":
    main()
