"""The figures of docs/notebooks/2026-12-13-link-reliability.md: how much loss, delay and
corruption scenario 2 with FCS1 survives, in lockstep (with re-sends) and realtime (misses hold
the last command), and how many fuzzed inputs the receive paths took. Prints markdown tables;
asserts nothing.

    python benchmarks/reliability.py                  # about 12 minutes on 2 cores
    python benchmarks/reliability.py --quick          # shorter runs, fewer points (~4 minutes)
    python benchmarks/reliability.py --json out.json  # also the raw figures

"Tracks" means the run completed and the RMS tracking error after the take-off transient
(t > 10 s) stays within the bounds tests/test_e2e.py states for FCS1 on scenario 2:
0.3 m in x and y, 0.1 m in z. Faults are applied in both directions, per write/read
(pil_bench/link/faults.py), seeded by the scenario's seed.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pil_bench.bench import COLUMNS_TIMING, RunOptions, run
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

BOUNDS = {"x": 0.3, "y": 0.3, "z": 0.1}
T_SETTLED = 10.0


def _rms(result) -> dict:
    c = read_steps(result.run_dir)
    s = c["t"] > T_SETTLED
    if not s.any():
        return {a: float("nan") for a in BOUNDS}
    return {a: float(np.sqrt(np.mean((c[a][s] - c[f"ref_{a}"][s]) ** 2))) for a in BOUNDS}


def _same_rows(a, b) -> bool:
    ca, cb = read_steps(a.run_dir), read_steps(b.run_dir)
    return len(ca["t"]) == len(cb["t"]) and all(
        np.array_equal(ca[n], cb[n], equal_nan=True) for n in ca if n not in COLUMNS_TIMING)


def _fly(sc, out, **kw) -> dict:
    t0 = time.perf_counter()
    r = run(sc, RunOptions(out=out, **kw))
    rms = _rms(r)
    tracks = r.ok and all(rms[a] < BOUNDS[a] for a in BOUNDS)
    return {"result": r, "status": r.status, "reason": r.reason, "rms": rms, "tracks": tracks,
            "retries": r.timing.get("retries", 0), "misses": r.timing.get("misses", 0),
            "rejected": r.timing.get("rejected", {}), "wall_s": time.perf_counter() - t0,
            "steps": r.timing.get("steps_flown", 0)}


def _row(label: str, f: dict, extra: str = "") -> str:
    rms = " / ".join(f"{f['rms'][a]:.3f}" for a in BOUNDS)
    status = f["status"] if f["status"] == "completed" else f"{f['status']}: {f['reason'][:60]}"
    return (f"| {label} | {status} | {f['steps']} | {rms} | {'yes' if f['tracks'] else 'no'} | "
            f"{f['retries']} | {f['misses']} | {extra} |")


SECTIONS = ("lockstep_loss", "realtime_loss", "realtime_delay", "lockstep_other", "fuzz",
            "attacks")
HEAD = ("| case | outcome | steps | RMS x / y / z, m (t > 10 s) | tracks | retries | misses | "
        "note |\n|---|---|---|---|---|---|---|---|")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="shorter runs, fewer points")
    p.add_argument("--link", default="udp", help="transport (default udp)")
    p.add_argument("--fuzz", type=int, default=2000, help="fuzz inputs per test (0: skip)")
    p.add_argument("--json", type=Path, default=None, help="write the raw figures here")
    p.add_argument("--only", default=",".join(SECTIONS),
                   help=f"comma-separated sections (default all: {','.join(SECTIONS)})")
    a = p.parse_args()
    only = set(a.only.split(","))
    sc = load_scenario("scenario2")
    lock_s = 20.0 if a.quick else 40.0  # lockstep duration, s
    rt_s = 20.0 if a.quick else 30.0  # realtime duration, s (wall-clock)
    losses = (0.0, 0.1, 0.3, 0.5) if a.quick else (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7)
    rt_losses = (0.0, 0.1, 0.3) if a.quick else (0.0, 0.05, 0.1, 0.2, 0.3, 0.5)
    delays = (0.0, 5.0, 9.0, 12.0) if a.quick else (0.0, 3.0, 6.0, 8.0, 9.0, 10.0, 12.0, 15.0)
    raw: dict = {"link": a.link, "lockstep_s": lock_s, "realtime_s": rt_s}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        clean = _fly(sc, out, link=a.link, duration=lock_s)

        if "lockstep_loss" in only:
            _title(f"Loss, lockstep over {a.link}, {lock_s:g} s of scenario 2 / FCS1",
                   "Re-send after 20 ms without an answer, up to 30 times (`--answer-timeout "
                   "0.02 --retries 30`), and with only 2 retries (the first default; now 10).")
            raw["lockstep_loss"] = []
            for loss in losses:
                for retries in (30, 2):
                    if retries == 2 and loss == 0.0:
                        continue
                    f = _fly(sc, out, link=a.link, duration=lock_s, answer_timeout=0.02,
                             retries=retries, faults={"loss": loss})
                    same = f["status"] == "completed" and _same_rows(clean["result"],
                                                                     f["result"])
                    print(_row(f"loss {loss:g}, retries {retries}", f,
                               "rows identical to the clean run" if same else ""), flush=True)
                    raw["lockstep_loss"].append({"loss": loss, "retries": retries,
                                                 "identical": same, **_plain(f)})

        if "realtime_loss" in only:
            _title(f"Loss, realtime 25 Hz over {a.link}, {rt_s:g} s (misses hold the last "
                   f"command; failsafe after 25 consecutive)")
            raw["realtime_loss"] = []
            for loss in rt_losses:
                f = _fly(sc, out, link=a.link, duration=rt_s, pace="realtime",
                         faults={"loss": loss})
                print(_row(f"loss {loss:g}", f), flush=True)
                raw["realtime_loss"].append({"loss": loss, **_plain(f)})

        if "realtime_delay" in only:
            _title(f"Delay (each direction, jitter +-1 ms), realtime 25 Hz over {a.link}, "
                   f"{rt_s:g} s; answer budget `--deadline 0.5` = 20 ms round trip")
            raw["realtime_delay"] = []
            for d in delays:
                f = _fly(sc, out, link=a.link, duration=rt_s, pace="realtime",
                         faults={"delay_ms": d, "jitter_ms": 1.0 if d else 0.0})
                print(_row(f"delay {d:g} ms", f), flush=True)
                raw["realtime_delay"].append({"delay_ms": d, **_plain(f)})

        if "lockstep_other" in only:
            _title(f"Delay and corruption, lockstep over {a.link} and serial")
            raw["lockstep_other"] = []
            short = 14.0  # s: ~120 ms of round trip per step make this the slow case
            clean_short = _fly(sc, out, link=a.link, duration=short)
            cases = (
                (f"delay 50 ms +- 10 ms, {short:g} s", dict(
                    link=a.link, duration=short, answer_timeout=0.5, retries=5,
                    faults={"delay_ms": 50.0, "jitter_ms": 10.0})),
                ("serial, corrupt 1e-4 per byte", dict(
                    link="serial", duration=lock_s, answer_timeout=0.02, retries=30,
                    faults={"corrupt": 1e-4})),
                ("serial, corrupt 1e-3 per byte", dict(
                    link="serial", duration=lock_s, answer_timeout=0.02, retries=30,
                    faults={"corrupt": 1e-3})))
            for label, kw in cases:
                f = _fly(sc, out, **kw)
                ref = clean_short if kw["duration"] == short else clean
                same = f["status"] == "completed" and _same_rows(ref["result"], f["result"])
                rej = ", ".join(f"{k} {v}" for k, v in sorted(f["rejected"].items()))
                note = "rows identical to the clean run" if same else f"rejected: {rej}"
                print(_row(label, f, note), flush=True)
                raw["lockstep_other"].append({"case": label, "identical": same, **_plain(f)})

    if a.fuzz and "fuzz" in only:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from fuzz_link import fuzz

        res = fuzz(a.fuzz)
        print(f"\n### Fuzz ({a.fuzz} inputs per test)\n")
        print("| test | inputs | outcome |\n|---|---|---|")
        for test, n in res["inputs"].items():
            print(f"| {test} | {n} | {'held' if res['ok'] else 'FAILED'} |")
        raw["fuzz"] = {k: v for k, v in res.items() if k != "output"}
    if "attacks" in only:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from attacks import attacks, load, table

        print(f"\n### Attacks of issue 24 ({load()} at the start)\n")
        raw["attacks"] = attacks()
        print(table(raw["attacks"]), flush=True)
    if a.json:
        a.json.write_text(json.dumps(raw, indent=2, default=str) + "\n")
    return 0


def _title(title: str, text: str = "") -> None:
    print(f"\n### {title}\n")
    if text:
        print(text + "\n")
    print(HEAD, flush=True)


def _plain(f: dict) -> dict:
    return {k: v for k, v in f.items() if k != "result"}


if __name__ == "__main__":
    sys.exit(main())
