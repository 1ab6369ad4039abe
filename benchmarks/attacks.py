"""The attacks of issue 24, each tried on the bench as an outsider would, and what came of it:
one markdown row per attack (what was done, how the run ended, the figure that shows it).
benchmarks/reliability.py prints them as its ``attacks`` section; alone:

    python benchmarks/attacks.py                 # about 3 minutes on 2 cores
    python benchmarks/attacks.py --json out.json

Asserts nothing. The realtime rows depend on the machine's load, which is printed with them.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import multiprocessing
import os
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from fake_autopilot import (  # noqa: E402
    FakeAutopilot,
    PilFw,
    Relay,
    autopilot_frames,
    autopilots_of,
    free_udp_port,
)

from mavhil import mavlink  # noqa: E402
from mavhil.signing import new_key  # noqa: E402
from pil_bench.bench import COLUMNS_TIMING, RunOptions, run  # noqa: E402
from pil_bench.errors import ConfigError  # noqa: E402
from pil_bench.hil import HostEncoder  # noqa: E402
from pil_bench.recorder import read_steps  # noqa: E402
from pil_bench.scenario import load_scenario  # noqa: E402

SC = load_scenario("scenario2")


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (1 min) / {five:.1f} (5 min) on {os.cpu_count()} CPUs"


def _ended(r) -> str:
    return f"{r.status}: {r.reason}"


def replay(out: Path) -> list[dict]:
    """A relay plays back a signed run's autopilot frames to a new bench (another seed and
    trajectory): with the stamps kept beside the key, and with a fresh copy of the key."""
    keys = out / "keys"
    keys.mkdir()
    key = keys / "link.key"
    key.write_text(new_key() + "\n")
    first = run(SC, RunOptions(link="udp", duration=4.0, out=out / "a", signing_key=key))
    frames = autopilot_frames(first.run_dir)
    fresh = out / "copy" / "link.key"
    fresh.parent.mkdir()
    fresh.write_text(key.read_text())
    rows = []
    for label, k in (("signed, the bench's stamps kept", key),
                     ("signed, a copy of the key without stamps", fresh)):
        with Relay(frames) as relay:
            r = run(load_scenario("scenario1"), RunOptions(
                link="udp", external=True, peer=relay.address, seed=99, duration=4.0,
                out=out / "b", signing_key=k, handshake_timeout=1.0, answer_timeout=0.05,
                retries=2))
        rej = r.timing["rejected"]
        rows.append({"attack": f"replay of a recorded session ({label})", "outcome": _ended(r),
                     "figure": f"steps flown {r.timing['steps_flown']}; replayed "
                               f"{rej.get('replayed', 0)}, replayed_session "
                               f"{rej.get('replayed_session', 0)}"})
    return rows


def signals(out: Path) -> list[dict]:
    rows = []
    for signum in (signal.SIGTERM, signal.SIGHUP):
        folder = out / signal.Signals(signum).name
        proc = subprocess.Popen([sys.executable, "-m", "pil_bench.cli", "scenario2", "--link",
                                 "udp", "--quiet", "--out", str(folder)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        children, end = [], time.monotonic() + 60
        while time.monotonic() < end:
            children = children or autopilots_of(proc.pid)
            binary = list(folder.glob("*/steps.bin"))
            if children and binary and binary[0].stat().st_size > 100_000:
                break
            time.sleep(0.05)
        proc.send_signal(signum)
        proc.wait(timeout=60)
        (run_dir,) = folder.iterdir()
        info = json.loads((run_dir / "run.json").read_text())
        alive = [p for p in children if os.path.exists(f"/proc/{p}")]
        rows.append({"attack": f"{signal.Signals(signum).name} to pil-run mid-flight",
                     "outcome": f"{info['status']}: {info['reason']}",
                     "figure": f"exit {proc.returncode}; rows {info['rows']} = on disk "
                               f"{len(read_steps(run_dir)['t'])}; pil-fw children left "
                               f"{len(alive)}"})
    return rows


def full_disk(out: Path) -> list[dict]:
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
    done = subprocess.run([sys.executable, "-m", "pil_bench.cli", "scenario2", "--link", "udp",
                           "--quiet", "--out", str(out / "fsize")], capture_output=True,
                          text=True, preexec_fn=limit)
    (run_dir,) = (out / "fsize").iterdir()
    info = json.loads((run_dir / "run.json").read_text())
    return [{"attack": "a file-size limit of 200 kB (RLIMIT_FSIZE) on the run folder",
             "outcome": f"{info['status']}: {info['reason']}",
             "figure": f"exit {done.returncode}; rows {info['rows']} = on disk "
                       f"{len(read_steps(run_dir)['t'])}; traceback "
                       f"{'yes' if 'Traceback' in done.stderr else 'no'}"}]


BAD_VALUES = [
    ("--set", "initial.position=[1e308, 0, 0]"), ("--set", "trajectory.a=1e308"),
    ("--set", "sensors.gyro.sigma=1e308"), ("--set", "wind.w20=1e308"),
    ("--param", "MPC_XY_P=nan"), ("--duration", "1e9"), ("--duration", "1e308"),
    ("--set", 'name="../../../../x/y"'), ("--set", 'name="a\\u0000b"'),
    ("--set", f'name="{"n" * 300}"'), ("--set", "x=" + "[" * 50_000 + "]" * 50_000),
]


def bad_input(out: Path) -> list[dict]:
    rows = []
    for flag, value in BAD_VALUES:
        done = subprocess.run([sys.executable, "-m", "pil_bench.cli", "scenario2", flag, value,
                               "--quiet", "--out", str(out / "bad")], capture_output=True,
                              text=True)
        lines = done.stderr.strip().splitlines()
        shown = value if len(value) < 40 else value[:30] + "..."
        made = len(list((out / "bad").glob("*"))) if (out / "bad").exists() else 0
        rows.append({"attack": f"`{flag} {shown}`",
                     "outcome": f"exit {done.returncode}: {lines[-1][9:] if lines else ''}",
                     "figure": f"{len(lines)} line(s); run folders made {made}"})
    deep = out / "deep.toml"
    deep.write_text((ROOT / "scenarios" / "scenario2.toml").read_text()
                    + "\n[deep]\nx = " + "[" * 50_000 + "]" * 50_000 + "\n")
    latin = out / "latin1.toml"
    latin.write_bytes(b"# \xe9t\xe9\n" + (ROOT / "scenarios" / "scenario2.toml").read_bytes())
    for label, path in (("a scenario nested 50 000 deep", deep), ("a non-UTF-8 scenario", latin)):
        try:
            load_scenario(str(path))
            outcome = "loaded"
        except ConfigError as err:
            outcome = f"refused: {str(err).split(': ', 1)[1][:90]}"
        rows.append({"attack": label, "outcome": outcome, "figure": ""})
    try:
        run(SC, RunOptions(duration=86_400.0, rate=2_000.0, out=out / "huge"))
        outcome = "flew"
    except ConfigError as err:
        outcome = f"refused: {err}"
    rows.append({"attack": "86 400 s at 2 000 Hz", "outcome": outcome[:140], "figure": ""})
    return rows


def _hello(port: int) -> list[str]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.sendto(HostEncoder().heartbeat(), ("127.0.0.1", port))
    s.settimeout(1.5)
    try:
        got = mavlink.MAVLink(None).parse_buffer(s.recvfrom(65535)[0]) or []
    except TimeoutError:
        got = []
    s.close()
    return [m.get_type() for m in got]


def pinning(out: Path) -> list[dict]:
    rows = []
    port = free_udp_port()
    fw = PilFw(out, "--peer", f"localhost:{port}")
    stranger = _hello(fw.port)
    r = run(SC, RunOptions(link="udp", external=True, peer=fw.address, bind=f"127.0.0.1:{port}",
                           duration=2.0, out=out / "pinned"))
    fw.stop()
    rows.append({"attack": "a stranger says HEARTBEAT first to `pil-fw --peer localhost:PORT`",
                 "outcome": _ended(r), "figure": f"the stranger got {stranger}"})
    fw = PilFw(out)
    stranger = _hello(fw.port)
    r = run(SC, RunOptions(link="udp", external=True, peer=fw.address, duration=2.0,
                           out=out / "locked", handshake_timeout=5.0))
    fw.stop()
    rows.append({"attack": "a stranger says HEARTBEAT first to an unpinned pil-fw",
                 "outcome": _ended(r), "figure": f"the stranger got {stranger}"})
    with FakeAutopilot("udp") as ap:
        r = run(SC, RunOptions(link="udp", external=True,
                               peer=f"localhost:{ap.address.rsplit(':', 1)[1]}", duration=2.0,
                               out=out / "localhost"))
    rows.append({"attack": "`--peer localhost:PORT`", "outcome": _ended(r),
                 "figure": f"refused {r.timing['rejected']}"})
    return rows


def spoof(out: Path) -> list[dict]:
    forger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    forger.bind(("127.0.0.1", 0))
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)

    def hook(ep, reply):
        if ap.host_addr is not None and ep.last_usec >= 0:
            forger.sendto(mav.hil_actuator_controls_encode(ep.last_usec, [1.0] * 16, 0, 0)
                          .pack(mav), ap.host_addr)
    with FakeAutopilot("udp", hook=hook) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, duration=4.0,
                               out=out / "spoof"))
    forger.close()
    src = r.timing["refused_sources"][0] if r.timing["refused_sources"] else {}
    return [{"attack": "forged answers (motors full) from another address, autopilot's ids",
             "outcome": _ended(r),
             "figure": f"recorded: {src.get('source')} ids {src.get('sysid')}/"
                       f"{src.get('compid')} {src.get('reason')} x{src.get('count')}"}]


def _flooder(port: int, payload: bytes, stop) -> None:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    while not stop.is_set():
        for _ in range(1000):
            try:
                s.sendto(payload, ("127.0.0.1", port))
            except OSError:
                pass


@contextlib.contextmanager
def _flooding(port: int, payload: bytes, flooders: int):
    """``flooders`` processes sending ``payload`` to 127.0.0.1:``port`` while the block runs."""
    stop = multiprocessing.Event()
    procs = [multiprocessing.Process(target=_flooder, args=(port, payload, stop), daemon=True)
             for _ in range(flooders)]
    for p in procs:
        p.start()
    try:
        yield
    finally:
        stop.set()
        for p in procs:
            p.join(timeout=5)


def _flooded(out: Path, name: str, flooders: int, **options):
    port = free_udp_port()
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    payload = mav.hil_actuator_controls_encode(0, [1.0] * 16, 0, 0).pack(mav)
    with _flooding(port, payload, flooders), FakeAutopilot("udp") as ap:
        return run(SC, RunOptions(link="udp", external=True, peer=ap.address,
                                  bind=f"127.0.0.1:{port}", out=out / name, **options))


def _same_rows(a: dict, b: dict) -> bool:
    """Whether two runs' step columns (timing apart) hold the same values, NaN where NaN."""
    return len(a["t"]) == len(b["t"]) and all(
        (a[c] == b[c]).all() or ((a[c] != a[c]) == (b[c] != b[c])).all()
        for c in a if c not in COLUMNS_TIMING)


def _slower(clean, r) -> str:
    speed = r.timing["steps_per_s"]
    return f"{clean.timing['steps_per_s'] / speed:.1f}x slower" if speed else "no step"


def flood(out: Path) -> list[dict]:
    rows = []
    clean = _flooded(out, "clean", 0, duration=10.0)
    hit = _flooded(out, "lockstep", 3, duration=10.0)
    a = read_steps(clean.run_dir)
    same = _same_rows(a, read_steps(hit.run_dir))
    f = hit.timing["flood"]
    rows.append({"attack": "3 processes flooding forged answers, lockstep, 10 s",
                 "outcome": _ended(hit),
                 "figure": f"{_slower(clean, hit)}; rows identical: {same}; flooded "
                           f"{f['flooded']}: {f['refused']} refused / {f['heard']} heard"})
    for flooders in (1, 3):
        rt = _flooded(out, f"realtime{flooders}", flooders, duration=10.0, pace="realtime")
        rows.append({"attack": f"{flooders} flooding process(es), realtime 25 Hz, 10 s",
                     "outcome": _ended(rt)[:240],
                     "figure": f"misses {rt.timing['misses']} of {rt.timing['steps_flown']}"})
    for firmware in ("python", "c"):
        r, refused = _flooded_pil_fw(out, firmware, 3)
        same = _same_rows(a, read_steps(r.run_dir))
        rows.append({"attack": f"3 processes flooding pil-fw's port ({firmware}, pinned with "
                               f"--peer) with the simulator's HEARTBEAT, lockstep, 10 s",
                     "outcome": _ended(r)[:240],
                     "figure": f"{_slower(clean, r)}; rows identical: {same}; pil-fw refused "
                               f"{sum(x['count'] for x in refused)} datagrams"})
    return rows


def _flooded_pil_fw(out: Path, firmware: str, flooders: int):
    """pil-fw (``firmware``) pinned to the bench's port, its own port flooded from before the
    handshake to the end by ``flooders`` processes; the run, and what pil-fw refused by
    address (its last stderr line)."""
    folder = out / f"pil-fw-{firmware}"
    folder.mkdir()
    bench_port = free_udp_port()
    fw = PilFw(folder, "--peer", f"127.0.0.1:{bench_port}", firmware=firmware)
    try:
        with _flooding(fw.port, HostEncoder().heartbeat(), flooders):
            r = run(SC, RunOptions(link="udp", external=True, peer=fw.address,
                                   bind=f"127.0.0.1:{bench_port}", duration=10.0, out=folder))
    finally:
        err = fw.stop()
    return r, [x for x in fw.sources(err) if x["reason"] == "foreign_address"]


ATTACKS = {"replay": replay, "signals": signals, "full_disk": full_disk,
           "bad_input": bad_input, "pinning": pinning, "spoof": spoof, "flood": flood}


def attacks(only=None) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, attack in ATTACKS.items():
            if only and name not in only:
                continue
            folder = Path(tmp) / name
            folder.mkdir()
            rows += attack(folder)
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| attack | outcome | figure |", "|---|---|---|"]
    lines += [f"| {r['attack']} | {r['outcome'].replace('|', '/')} | {r['figure']} |"
              for r in rows]
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", default="", help=f"comma-separated: {', '.join(ATTACKS)}")
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args()
    before = load()
    rows = attacks([x for x in a.only.split(",") if x])
    print(f"Measured with {before} at the start, {load()} at the end.\n")
    print(table(rows))
    if a.json:
        a.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
