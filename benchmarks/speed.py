"""Speed of the bench against a checkout beside it (issue 19.3, 19.4): steps per second in-process
and over UDP lockstep, the controller's own share of a step, the floor of a step (physics,
control and the contract's codec, nothing else), the start-up, and realtime at PX4's HITL rate.
Every flight in a process of its own, in its tree's venv; the two trees' cases alternated, medians
taken. Prints figures, with the machine's load average before and after each part; asserts
nothing. A tree runs firmware_stub's kernels compiled only where they are built into it, as an
installed package has them (docs/architecture.md, "The Python reference, compiled"); the first
lines say which each tree runs.

    python benchmarks/speed.py --base /work/wt/speed-base          # everything but realtime
    python benchmarks/speed.py --base ../main-ab --repeat 7 --duration 400
    python benchmarks/speed.py --parts realtime --realtime 600 --rate 250

Targets (issue 19): lockstep steps/s >= 1.6x the base for FCS1, >= 1.5x for FCS4, in-process and
over UDP; a step <= 1.5x its floor; pil-run --help under 0.3 s; a run's start-up under 0.4 s of
CPU; realtime at 250 Hz for 10 min with no miss and lateness p99 < 0.5 ms on a quiet machine.

- lockstep: wall steps/s of the loop (run.json's timing), and the CPU per step of the host process
  and, over UDP, of pil-fw (/proc, in clock ticks), between the first step and the last.
- controller: the CPU of the controller's update + allocated inside an in-process flight (the
  same flight as the lockstep cases), less what reading the clock costs; the ratio of the steps
  with it taken out is (base step - base controller) / (this step - this controller).
- floor: this tree's flight done with nothing but physics (wind, disturbances, sensors,
  reference, plant), control (estimator, controller, mixer) and the codec (the host's four
  frames packed and parsed, the answer's packed and parsed, into the StepMessages both ends
  read): no session, no endpoint dispatch, no row, no tlog. Checked to fly the bench's flight
  (the last step's position, bit for bit).
  Beside it, the step the lockstep target asks for (the base's in-process step over the
  target ratio) against this floor.
- startup: `pil-run --help` (wall and CPU), and the CPU from the process's start to the first
  step of `pil-run SCENARIO --quiet` (--scenario; in-process and UDP; pil-fw's own start-up
  apart), twice in an empty cache folder: the first time the scenario's reference flies, and
  again, its samples kept (pil_bench/trajectory/cache.py); beside them, the CPU of a process
  that only imports the libraries each flight had imported by its first step (numpy, scipy's
  subpackages, pymavlink's dialect).
- realtime: this tree over UDP, paced, --rate Hz for --realtime seconds; beside each flight,
  the CPU time the hypervisor stole meanwhile (/proc/stat), which no scheduling of ours wins back.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
PARTS = ("lockstep", "controller", "floor", "startup", "realtime")
TARGET = {"fcs1": 1.6, "fcs4": 1.5}  # issue 19: lockstep steps/s against the base

COMMON = """if True:
    import json, os, sys, tempfile, time
    from pathlib import Path
    args = json.loads(sys.argv[1])

    def child_cpu():
        # CPU seconds of this process's children (pil-fw), from /proc in clock ticks
        me, total = os.getpid(), 0
        for pid in os.listdir("/proc"):
            if pid.isdigit():
                try:
                    stat = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
                except OSError:
                    continue
                if int(stat[1]) == me:
                    total += int(stat[11]) + int(stat[12])
        return total / os.sysconf("SC_CLK_TCK")
"""

FLIGHT = COMMON + """
    from pil_bench.bench import RunOptions, run
    from pil_bench.scenario import load_scenario

    marks, spent = [], [0.0, 0]
    if args.get("controller_time"):
        from firmware_stub.fcs import lookup

        cls = lookup(args["controller"])
        clock = time.thread_time
        for name in ("update", "allocated"):
            def timed(*a, _f=getattr(cls, name)):
                t = clock()
                try:
                    return _f(*a)
                finally:
                    spent[0] += clock() - t
                    spent[1] += 1
            setattr(cls, name, timed)
        n = 20000
        t = clock()
        for _ in range(n):
            clock()
        empty = (clock() - t) / n  # one reading of the clock, inside each span measured

    def progress(done, total):
        if done == 1 or done == total:
            marks.append((done, time.perf_counter(), time.process_time(), child_cpu(),
                          spent[0], spent[1]))

    with tempfile.TemporaryDirectory() as out:
        r = run(load_scenario(args["scenario"]), RunOptions(
            link=args["link"], controller=args["controller"], duration=args["duration"],
            rate=args["rate"], pace=args["pace"], out=Path(out), progress=progress))
    out = {"status": r.status, "reason": r.reason, "steps": r.timing["steps_flown"],
           "steps_per_s": r.timing.get("steps_per_s"), "misses": r.timing.get("misses"),
           "rtt_ms": r.timing.get("rtt_ms"), "late_ms": r.timing.get("late_ms")}
    if len(marks) == 2:  # flown to its last step: the figures between the first and the last
        (d0, w0, c0, f0, s0, k0), (d1, w1, c1, f1, s1, k1) = marks
        n = d1 - d0
        out |= {"wall_us": (w1 - w0) / n * 1e6, "cpu_us": (c1 - c0) / n * 1e6,
                "fw_cpu_us": (f1 - f0) / n * 1e6}
        if args.get("controller_time"):
            out["controller_us"] = (s1 - s0 - (k1 - k0) * empty) / n * 1e6
    print(json.dumps(out))
"""

FLOOR = COMMON + """
    import math
    from mavhil import codec, mavlink
    from mavhil.contract import FW_COMPID, FW_SYSID
    from firmware_stub.airframe import Airframe
    from firmware_stub.endpoint import ACTUATOR_CONTROLS, DEBUG_ARRAY
    from firmware_stub.estimator import Estimator
    from firmware_stub.fcs import lookup
    from firmware_stub.mixer import Mixer
    from firmware_stub.signals import Wrench
    from mavhil.contract import ARMED_MODE, DEBUG_ARRAY_LEN, DEBUG_NAME_LEN, LOCKSTEP, NO_SIGNAL
    from pil_bench import disturbances, plant
    from pil_bench.autopilot.base import with_rotors
    from pil_bench.bench import RunOptions, World, firmware_airframe, run
    from pil_bench.hil import HostEncoder, parser
    from pil_bench.recorder import read_steps
    from pil_bench.scenario import load_scenario
    from pil_bench.sensors import HOME

    sc = load_scenario(args["scenario"])
    rate, duration = sc.rate, args["duration"]
    dt, steps = 1.0 / rate, int(round(duration * rate))
    world = World(sc, sc.data["seed"], dt, steps)
    p, state = world.params, world.state
    airframe = Airframe.from_mapping(firmware_airframe(sc.vehicle))
    param_set, overrides = sc.controller_choice(args["controller"])
    fcs = lookup(args["controller"])(airframe, dt, param_set, overrides)
    mixer, wrench, est = Mixer(airframe), Wrench(), Estimator()
    est.on_origin(int(round(HOME[0] * 1e7)), int(round(HOME[1] * 1e7)), int(round(HOME[2] * 1000)))
    enc, host_rx = HostEncoder(), parser()
    fw = mavlink.MAVLink(None, srcSystem=FW_SYSID, srcComponent=FW_COMPID)
    fw.robust_parsing = True
    internals = [0.0] * len(fcs.internals)
    arrays = [[NO_SIGNAL] * DEBUG_ARRAY_LEN for _ in range(-(-len(internals) // DEBUG_ARRAY_LEN))]
    name = fcs.name.encode()[:DEBUG_NAME_LEN]
    controls, motors = [0.0] * 16, [0.0] * 4
    cmd = [0.0, 0.0, 0.0, 0.0]
    split = [0.0, 0.0, 0.0]  # physics, codec, control: wall time, to split the CPU
    clock = time.perf_counter
    cpu0 = time.process_time()
    for k in range(steps):
        t0 = clock()
        t = k * dt
        time_usec = int(round(t * 1e6))
        wind = world.wind.sample(t, -state[plant.Z]) if world.wind is not None else (0.0, 0.0, 0.0)
        v = (state[plant.VX], state[plant.VY], state[plant.VZ])
        force = (disturbances.aero_force(v, wind, world.k_d) if world.k_d
                 else (0.0, 0.0, 0.0))
        dist = force + world.torque.at(t)
        accel = plant.derivatives(with_rotors(state, cmd, p), cmd, p, dist)[3:6]
        m = world.sensors.measure(state, accel, p.g)
        rp, rv, ra, ryaw, ryaw_rate = world.reference(k)
        t1 = clock()
        msgs = codec.parse_buffer(fw, b"".join(enc.step(time_usec, m, rp, rv, ra, ryaw,
                                                          ryaw_rate)), records=True)
        t2 = clock()
        est.on_gps(msgs[0]); est.on_attitude(msgs[1]); est.on_target(msgs[2])
        est.on_sensor(msgs[3])
        fcs.update(est.est, est.sp, wrench)
        mixer.mix(wrench.u_z, wrench.u_phi, wrench.u_theta, wrench.u_psi, motors)
        fcs.allocated(mixer.achieved)
        fcs.internal_values(internals)
        t3 = clock()
        out = []
        for j, data in enumerate(arrays):
            chunk = internals[j * DEBUG_ARRAY_LEN:(j + 1) * DEBUG_ARRAY_LEN]
            data[:len(chunk)] = chunk
            out.append(DEBUG_ARRAY.pack(fw, time_usec, name, j, data))
        controls[0:4] = motors
        controls[4:8] = wrench.u_z, wrench.u_phi, wrench.u_theta, wrench.u_psi
        out.append(ACTUATOR_CONTROLS.pack(fw, time_usec, controls, ARMED_MODE, LOCKSTEP))
        c = codec.parse_buffer(host_rx, b"".join(out), records=True)[-1].controls
        t4 = clock()
        cmd = [c[0], c[1], c[2], c[3]]
        last_x = state[plant.X]
        state = plant.step(state, cmd, p, dist, dt, world.method, world.substeps)
        t5 = clock()
        split[0] += (t1 - t0) + (t5 - t4)
        split[1] += (t2 - t1) + (t4 - t3)
        split[2] += t3 - t2
    cpu = (time.process_time() - cpu0) / steps * 1e6
    parts = {k: cpu * w / sum(split) for k, w in zip(("physics", "codec", "control"), split)}
    same = None
    if args.get("check"):
        with tempfile.TemporaryDirectory() as d:
            r = run(sc, RunOptions(controller=args["controller"], duration=duration,
                                   out=Path(d)))
            same = float(read_steps(r.run_dir, ["x"])["x"][-1]).hex() == last_x.hex()
    print(json.dumps({"cpu_us": cpu, "parts": parts, "same_flight": same}))
"""

START = COMMON + """
    from pil_bench import cli, session
    seen = []
    exchange = session.HostSession.exchange_lockstep

    def first(self, *a):
        if not seen:
            # the libraries the flight has imported by now: numpy, scipy's public subpackages,
            # pymavlink's dialect, for the floor of a start-up (a process importing only them)
            libs = [m for m in ("numpy", "pymavlink.dialects.v20.common") if m in sys.modules]
            libs += sorted(m for m in sys.modules if m.startswith("scipy.") and m.count(".") == 1
                           and not m.split(".")[1].startswith("_"))
            seen.append((time.process_time(), child_cpu(), libs))
        return exchange(self, *a)

    session.HostSession.exchange_lockstep = first
    os.environ["PIL_BENCH_CACHE"] = args["cache"]  # the reference's samples kept there, or not
    with tempfile.TemporaryDirectory() as out:
        code = cli.main([args["scenario"], "--link", args["link"], "--duration", "0.04",
                         "--quiet", "--out", out])
    print(json.dumps({"code": code, "cpu_s": seen[0][0], "fw_cpu_s": seen[0][1],
                      "libs": seen[0][2]}))
"""


def python_of(tree: Path) -> str:
    venv = tree / ".venv" / "bin" / "python"
    return str(venv) if venv.is_file() else sys.executable


def compile_tree(tree: Path) -> None:
    """Bytecode for every module of the tree's packages, as an installed pil-bench has it (pip
    compiles at install): a process that imports a file newer than its bytecode compiles it
    again, and, where the machine sets PYTHONDONTWRITEBYTECODE, at every start, which a start-up
    figure would count."""
    packages = [str(tree / name) for name in ("mavhil", "pil_bench", "firmware_stub", "firmware",
                                              "scenarios") if (tree / name).is_dir()]
    done = subprocess.run([python_of(tree), "-m", "compileall", "-q", *packages], cwd=tree,
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{tree}: compileall failed:\n{(done.stdout + done.stderr)[-3000:]}")


KERNELS = """if True:
    import json, firmware_stub
    print(json.dumps(firmware_stub.compiled() if hasattr(firmware_stub, "compiled")
                     else "(none built)"))
"""


def kernels(tree: Path) -> str:
    """Which of firmware_stub's kernels the tree's flights run compiled (setup.py): those built
    into it (docs/architecture.md, "The Python reference, compiled"); a clone has none."""
    return str(in_tree(tree, KERNELS, {}))


def in_tree(tree: Path, code: str, args: dict, timeout: float = 3600) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run([python_of(tree), "-c", code, json.dumps(args)], env=env, cwd=tree,
                          capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        raise SystemExit(f"{tree}: {args}: failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def steal() -> float | None:
    """CPU seconds the hypervisor has taken from this machine's CPUs since boot (/proc/stat's
    steal column, all CPUs; 0 on bare metal), or None without a /proc/stat to read: time no
    priority inside the machine can win back."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def stolen(cpu_s: float, wall: float) -> str:
    """``cpu_s`` of steal (``steal``'s difference) over ``wall`` s, in words."""
    return (f"{cpu_s:.2f} CPU s in {wall:.0f} s on {os.cpu_count()} CPUs "
            f"({100 * cpu_s / (wall * os.cpu_count()):.2f} %)")


def med(values) -> float:
    return statistics.median(values)


def alternated(trees: dict, repeat: int, case) -> dict:
    """{tree name: [result of case(tree) per repeat]}, the trees' order swapped every repeat."""
    out = {name: [] for name in trees}
    names = list(trees)
    for i in range(repeat):
        for name in names if i % 2 == 0 else names[::-1]:
            out[name].append(case(trees[name]))
    return out


def lockstep(trees, a) -> dict:
    results = {}
    print(f"\n## lockstep: {a.scenario}, {a.duration:g} s at its rate, medians of {a.repeat}"
          f" ({load()})")
    print(f"{'case':16s} {'base steps/s':>13s} {'here steps/s':>13s} {'ratio':>6s}   "
          f"{'base CPU us/step':>17s} {'here CPU us/step':>17s} {'ratio':>6s}")
    for ctrl in a.controllers:
        for link in a.links:
            args = {"scenario": a.scenario, "controller": ctrl, "link": link,
                    "duration": a.duration, "rate": None, "pace": "lockstep"}
            got = alternated(trees, a.repeat, lambda tree, args=args: in_tree(tree, FLIGHT, args))
            bad = [r for rs in got.values() for r in rs if r["status"] != "completed"]
            if bad:
                print(f"{ctrl} {link}: {bad[0]['status']}: {bad[0]['reason']}")
                continue
            sps = {n: med(r["steps_per_s"] for r in rs) for n, rs in got.items()}
            cpu = {n: med(r["cpu_us"] + r["fw_cpu_us"] for r in rs) for n, rs in got.items()}
            results[ctrl, link] = {"steps_per_s": sps, "cpu_us": cpu, "runs": got}
            spread = {n: "{:.0f}..{:.0f}".format(min(r["steps_per_s"] for r in rs),
                                                 max(r["steps_per_s"] for r in rs))
                      for n, rs in got.items()}
            print(f"{ctrl + ' ' + link:16s} {sps['base']:13.0f} {sps['here']:13.0f} "
                  f"{sps['here'] / sps['base']:5.2f}x   {cpu['base']:17.1f} {cpu['here']:17.1f} "
                  f"{cpu['base'] / cpu['here']:5.2f}x   (steps/s base {spread['base']}, "
                  f"here {spread['here']})")
    print(f"({load()}; CPU over UDP = host + pil-fw)")
    return results


def controller(trees, a, steps: dict) -> None:
    print(f"\n## the controller's own time, update + allocated inside the in-process flight, "
          f"medians of {a.repeat} ({load()})")
    for ctrl in a.controllers:
        args = {"scenario": a.scenario, "controller": ctrl, "link": "inproc",
                "duration": a.duration, "rate": None, "pace": "lockstep",
                "controller_time": True}
        got = alternated(trees, a.repeat, lambda tree, args=args: in_tree(tree, FLIGHT, args))
        us = {n: med(r["controller_us"] for r in rs) for n, rs in got.items()}
        print(f"{ctrl}: controller CPU us/step base {us['base']:.1f}, here {us['here']:.1f} "
              f"(here/base {us['here'] / us['base']:.2f})")
        for link in a.links:
            s = steps.get((ctrl, link))
            if not s:
                continue
            wall = {n: 1e6 / v for n, v in s["steps_per_s"].items()}
            cpu = s["cpu_us"]
            print(f"  {link}: ratio without the controller: steps/s "
                  f"{(wall['base'] - us['base']) / (wall['here'] - us['here']):.2f}x "
                  f"(raw {wall['base'] / wall['here']:.2f}x), CPU "
                  f"{(cpu['base'] - us['base']) / (cpu['here'] - us['here']):.2f}x "
                  f"(raw {cpu['base'] / cpu['here']:.2f}x)")


def floor(trees, a, steps: dict) -> None:
    print(f"\n## the floor of a step (this tree), medians of {a.repeat} ({load()})")
    for ctrl in a.controllers:
        args = {"scenario": a.scenario, "controller": ctrl, "duration": a.duration}
        runs = [in_tree(HERE, FLOOR, args | {"check": i == 0}) for i in range(a.repeat)]
        cpu = med(r["cpu_us"] for r in runs)
        parts = {k: med(r["parts"][k] for r in runs) for k in runs[0]["parts"]}
        bench = steps.get((ctrl, "inproc"), {}).get("cpu_us", {}).get("here")
        text = ", ".join(f"{k} {v:.1f}" for k, v in parts.items())
        print(f"{ctrl}: floor {cpu:.1f} CPU us/step ({text}); the bench's flight: "
              f"{'the same' if runs[0]['same_flight'] else 'NOT the same'}"
              + (f"; the in-process step {bench:.1f} us = {bench / cpu:.2f}x the floor"
                 if bench else ""))
        base = steps.get((ctrl, "inproc"), {}).get("cpu_us", {}).get("base")
        if base and ctrl in TARGET:  # the step the ratio asks for, beside what no step can beat
            goal = base / TARGET[ctrl]
            print(f"  {TARGET[ctrl]:g}x the base's {base:.1f} us asks for a step of "
                  f"{goal:.1f} us: {goal / cpu:.2f}x this floor, {goal - cpu:+.1f} us for "
                  f"everything else a step does (session, dispatch, row, tlog, outputs)")


def startup(trees, a) -> None:
    print(f"\n## start-up, medians of {a.repeat} ({load()})")

    def helps(tree):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run([python_of(tree), "-m", "pil_bench.cli", "--help"], cwd=tree,
                       env=dict(os.environ, PYTHONPATH=str(tree)), capture_output=True,
                       check=True)
        wall = time.perf_counter() - t
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)

    def imports(tree, libs):  # measured as the flight's is: process_time once they are in,
        # with the one BLAS thread pil_bench/__init__.py asks for (a pool's start is CPU too)
        code = f"import time, {', '.join(libs)}; print(time.process_time())"
        done = subprocess.run([python_of(tree), "-c", code], cwd=tree, capture_output=True,
                              text=True, check=True,
                              env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
        return float(done.stdout)

    got = alternated(trees, a.repeat, helps)
    for n, rs in got.items():
        print(f"{n}: pil-run --help {med(w for w, _ in rs):.3f} s wall, "
              f"{med(c for _, c in rs):.3f} s CPU")

    def twice(tree, link):  # in an empty cache folder: the reference's first flight, then again
        with tempfile.TemporaryDirectory() as cache:
            args = {"scenario": a.scenario, "link": link, "cache": cache}
            return [in_tree(tree, START, args) for _ in ("first", "again")]

    libs = {}
    for link in ("inproc", "udp"):
        got = alternated(trees, a.repeat, lambda tree, link=link: twice(tree, link))
        for n, rs in got.items():
            for i, when in enumerate(("the first run in an empty cache folder",
                                      "the second run in the same folder")):
                fw = med(r[i]["fw_cpu_s"] for r in rs)
                print(f"{n}: pil-run {a.scenario} --link {link}: "
                      f"{med(r[i]['cpu_s'] for r in rs):.3f} s CPU to the first step"
                      + (f" (pil-fw's own {fw:.2f} s)" if link == "udp" else "") + f", {when}")
        for i in range(2):
            libs.setdefault(tuple(got["here"][0][i].get("libs") or ()), None)
    for names in filter(None, libs):  # what no such start-up can go below, in this tree's Python
        cpu = med(imports(HERE, names) for _ in range(a.repeat))
        print(f"here: a process importing only {', '.join(names)}: {cpu:.3f} s CPU")


def quantiles(ms: dict | None) -> str:
    if not ms:
        return "none recorded"
    return f"p50 {ms['p50']:.3f} p99 {ms['p99']:.3f} max {ms['max']:.3f}"


def realtime(a) -> None:
    print(f"\n## realtime, this tree, UDP, {a.rate:g} Hz for {a.realtime:g} s, "
          f"{', '.join(a.controllers)} ({load()})")
    for ctrl in a.controllers:
        s0, t0 = steal(), time.perf_counter()
        r = in_tree(HERE, FLIGHT, {"scenario": a.scenario, "controller": ctrl, "link": "udp",
                                   "duration": a.realtime, "rate": a.rate, "pace": "realtime"},
                    timeout=a.realtime * 3 + 600)
        s1, wall = steal(), time.perf_counter() - t0
        print(f"{ctrl}: {r['status']}, {r['steps']} steps, misses {r['misses']}; lateness ms "
              f"{quantiles(r['late_ms'])}; round trip ms {quantiles(r['rtt_ms'])} ({load()})")
        if r["status"] != "completed":
            print(f"  why it stopped: {r['reason']}")
        if s0 is not None and s1 is not None:
            print(f"  stolen by the hypervisor while it flew: {stolen(s1 - s0, wall)}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--base", default="/work/wt/speed-base", help="the checkout to compare with")
    p.add_argument("--parts", default="lockstep,controller,floor,startup",
                   help=f"comma-separated, of {', '.join(PARTS)}")
    p.add_argument("--scenario", default="scenario2")
    p.add_argument("--controllers", default="fcs1,fcs4")
    p.add_argument("--links", default="inproc,udp")
    p.add_argument("--duration", type=float, default=200.0, help="s of each lockstep flight")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--realtime", type=float, default=600.0, help="s of the realtime flight")
    p.add_argument("--rate", type=float, default=250.0, help="Hz of the realtime flight")
    a = p.parse_args()
    a.controllers, a.links = a.controllers.split(","), a.links.split(",")
    parts = a.parts.split(",")
    trees = {"base": Path(a.base).resolve(), "here": HERE}
    head = subprocess.run(["git", "-C", str(trees["base"]), "log", "--oneline", "-1"],
                          capture_output=True, text=True).stdout.strip()
    print(f"base {trees['base']} ({head}) against {HERE}; {os.cpu_count()} CPUs")
    for name, tree in trees.items():
        compile_tree(tree)
        print(f"{name}: firmware_stub's compiled kernels: {kernels(tree)}")
    steps = lockstep(trees, a) if "lockstep" in parts else {}
    if "controller" in parts:
        controller(trees, a, steps)
    if "floor" in parts:
        floor(trees, a, steps)
    if "startup" in parts:
        startup(trees, a)
    if "realtime" in parts:
        realtime(a)


if __name__ == "__main__":
    main()
