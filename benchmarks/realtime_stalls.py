"""Where a realtime flight's deadline misses fall: one pil-run flight over UDP at wall-clock pace,
then every step sent more than 1 ms late and every missed answer, by step; beside it the same
pace with no flight at all (sleep_until alone, as the step loop sleeps), a loop that never
sleeps, and one that sleeps 1 ms at a time (each wake-up more than 2.5 ms after the last, and the
seconds between those: a stall of the machine's that comes at a period shows as one interval
repeated), to tell the bench's own stalls from the machine's.

The ping-pong is the machine's own floor of misses for the flight's exchange: two processes and
nothing of the bench, one datagram sent at the flight's rate and pace (sleep_until), answered by
a process blocked in recv as pil-fw is, the answer awaited with select until the flight's
deadline. ``--work-us`` is spun on each side of the exchange (the host after sending, the peer
before answering) to stand for the step's own work. Prints; asserts nothing.

    python benchmarks/realtime_stalls.py                       # scenario2, fcs1, 250 Hz, 90 s
    python benchmarks/realtime_stalls.py --controller fcs4 --rate 400 --duration 60
    python benchmarks/realtime_stalls.py --parts ping-pong --duration 600 --work-us 150
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import select
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from speed import load, steal, stolen  # noqa: E402  benchmarks/speed.py

from pil_bench.autopilot.base import sleep_until  # noqa: E402
from pil_bench.recorder import read_steps  # noqa: E402


def stalls(late_ms: np.ndarray, over_ms: float = 1.0) -> list[tuple[int, float]]:
    return [(int(k), round(float(late_ms[k]), 1)) for k in np.nonzero(late_ms > over_ms)[0]]


def flight(a) -> None:
    with tempfile.TemporaryDirectory() as out:
        done = subprocess.run([sys.executable, "-m", "pil_bench.cli", a.scenario, "--controller",
                               a.controller, "--link", "udp", "--pace", "realtime", "--rate",
                               str(a.rate), "--duration", str(a.duration), "--quiet", "--out",
                               out], cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"pil-run failed:\n{done.stderr[-2000:]}")
        (run,) = Path(out).iterdir()
        c = read_steps(run, ["late_ms", "missed", "rtt_ms"])
    missed = np.nonzero(np.asarray(c["missed"]) > 0)[0]
    print(f"flight: {a.scenario} {a.controller} {a.rate:g} Hz {a.duration:g} s over UDP: "
          f"{missed.size} misses at steps {missed.tolist()}")
    print(f"  round trip ms of the answers that came: {spread(np.asarray(c['rtt_ms']))}")
    print(f"  sent > 1 ms late (step, ms): {stalls(np.asarray(c['late_ms']))}")


def spread(ms: np.ndarray) -> str:
    ms = ms[np.isfinite(ms)]
    p50, p99, p999 = np.percentile(ms, [50, 99, 99.9])
    return f"p50 {p50:.3f}, p99 {p99:.3f}, p99.9 {p999:.3f}, max {ms.max():.3f}"


def busy(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


WARM_UP = 50  # exchanges before the ping-pong's first
STEP = struct.Struct("<q")  # a ping's step number, at the head of the datagram and its answer


def echo(port: int, work_s: float, answer_bytes: int) -> None:
    """The ping-pong's peer: blocked in recv, as pil-fw waits for a step; each datagram answered
    with its step number after ``work_s`` s of spinning; an empty datagram ends it."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.connect(("127.0.0.1", port))
        sock.send(b"ready")
        pad = bytes(max(0, answer_bytes - STEP.size))
        while True:
            data = sock.recv(65536)
            if not data:
                return
            busy(work_s)
            sock.send(data[:STEP.size] + pad)


def ping_pong(a) -> None:
    dt, n = 1.0 / a.rate, int(a.duration * a.rate)
    budget, work_s = a.deadline * dt, a.work_us * 1e-6
    rtt, late = np.full(n, np.nan), np.empty(n)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        peer = multiprocessing.Process(target=echo, args=(sock.getsockname()[1], work_s,
                                                          a.answer_bytes))
        peer.start()
        sock.settimeout(10.0)
        _, where = sock.recvfrom(64)
        sock.connect(where)
        sock.setblocking(False)
        pad = bytes(max(0, a.step_bytes - STEP.size))
        for _ in range(WARM_UP):  # the peer's first answers, not counted: pil-run shakes hands
            sock.send(STEP.pack(-1) + pad)
            if not select.select([sock], [], [], 1.0)[0]:
                raise SystemExit("the ping-pong's peer did not answer within 1 s")
            sock.recv(65536)
        t0 = time.perf_counter() + 0.05
        for k in range(n):
            send_at = t0 + k * dt
            sleep_until(send_at)
            sent = time.perf_counter()
            late[k] = (sent - send_at) * 1e3
            sock.send(STEP.pack(k) + pad)
            busy(work_s)
            deadline = send_at + budget
            while np.isnan(rtt[k]):
                left = deadline - time.perf_counter()
                if left <= 0 or not select.select([sock], [], [], left)[0]:
                    break
                while True:  # an earlier step's late answer is read and left uncounted
                    try:
                        got = sock.recv(65536)
                    except BlockingIOError:
                        break
                    if STEP.unpack_from(got)[0] == k:
                        rtt[k] = (time.perf_counter() - sent) * 1e3
        sock.send(b"")
        peer.join(10.0)
    missed = np.nonzero(np.isnan(rtt))[0]
    print(f"ping-pong over loopback UDP at {a.rate:g} Hz for {a.duration:g} s, {a.work_us:g} us "
          f"of work each side, deadline {budget * 1e3:g} ms: {missed.size} misses in {n} "
          f"exchanges; round trip ms {spread(rtt)}")
    print(f"  missed (step, ms sent late): {[(int(k), round(float(late[k]), 1)) for k in missed]}")


def bare_pace(a) -> None:
    dt, n = 1.0 / a.rate, int(a.duration * a.rate)
    t0 = time.perf_counter() + 0.05
    late = np.empty(n)
    for k in range(n):
        sleep_until(t0 + k * dt)
        late[k] = (time.perf_counter() - (t0 + k * dt)) * 1e3
    print(f"sleep_until alone at {a.rate:g} Hz for {a.duration:g} s, late > 1 ms (step, ms): "
          f"{stalls(late)}")


def gaps(duration: float, nap: float, over: float) -> list:
    """(t s, ms) of each pass of a loop that sleeps ``nap`` s (0: never) and took more than
    ``over`` s since the one before, for ``duration`` s."""
    out, last = [], time.perf_counter()
    start, end = last, last + duration
    while last < end:
        if nap:
            time.sleep(nap)
        now = time.perf_counter()
        if now - last > over:
            out.append((round(now - start, 3), round((now - last) * 1e3, 2)))
        last = now
    return out


def spin(a) -> None:
    print(f"a loop that never sleeps, {a.duration:g} s: gaps > 0.5 ms (t s, ms): "
          f"{gaps(a.duration, 0.0, 0.0005)}")


def naps(a) -> None:
    woke = gaps(a.duration, 0.001, 0.0025)
    between = [round(b[0] - g[0], 3) for g, b in zip(woke, woke[1:])]
    print(f"a loop that sleeps 1 ms, {a.duration:g} s: wake-ups > 2.5 ms apart (t s, ms): {woke}")
    print(f"  seconds between them: {between}")


PARTS = {"flight": flight, "ping-pong": ping_pong, "pace": bare_pace, "spin": spin, "naps": naps}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="scenario2")
    p.add_argument("--controller", default="fcs1")
    p.add_argument("--rate", type=float, default=250.0)
    p.add_argument("--duration", type=float, default=90.0)
    p.add_argument("--parts", default=",".join(PARTS),
                   help=f"comma-separated, of {', '.join(PARTS)} (default all, in that order)")
    p.add_argument("--deadline", type=float, default=0.5,
                   help="the ping-pong's deadline, a fraction of the period (pil-run's default)")
    p.add_argument("--work-us", type=float, default=0.0,
                   help="the ping-pong's spin on each side of an exchange, us (default 0)")
    p.add_argument("--step-bytes", type=int, default=270,
                   help="the ping-pong's datagram (default: about a step's four frames)")
    p.add_argument("--answer-bytes", type=int, default=100,
                   help="its answer (default: about one HIL_ACTUATOR_CONTROLS)")
    a = p.parse_args()
    parts = a.parts.split(",")
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        p.error(f"unknown part(s) {', '.join(unknown)}: give some of {', '.join(PARTS)}")
    print(load())
    for name in parts:
        s0, t0 = steal(), time.perf_counter()
        PARTS[name](a)
        s1, wall = steal(), time.perf_counter() - t0
        if s0 is not None and s1 is not None:
            print(f"  ({load()}; stolen by the hypervisor meanwhile: {stolen(s1 - s0, wall)})")


if __name__ == "__main__":
    main()
