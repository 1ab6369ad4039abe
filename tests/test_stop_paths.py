"""A run stopped from outside, or by its disk, still finishes its folder (issue 24.2, 24.3):
run.json says how and why it ended, the rows on disk are the steps flown, the autopilot the bench
started is stopped, and the exit status says it.

The full disk is a real one where the machine allows it: a 4 MiB tmpfs (room for the run's rows,
so the run is not refused before it flies) mounted in a user and mount namespace of its own
(``unshare -rm``), filled by another writer during the flight. Where it
does not, that test is skipped; the file-size limit (RLIMIT_FSIZE, through the same write path)
runs everywhere."""

import json
import re
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import default_signals
import pytest
from fake_autopilot import autopilots_of

from pil_bench.recorder import read_steps
from pil_bench.stop import EX_IOERR

ROOT = Path(__file__).resolve().parents[1]


def _folder(out: Path) -> Path:
    (folder,) = [p for p in out.iterdir() if p.is_dir()]
    return folder


def _gone(pid: int) -> bool:
    try:
        state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state == "Z"


def test_the_signalled_flights_start_with_the_signals_the_shell_ignored_at_their_defaults():
    """A child keeps ignoring what its parent ignored: pytest started under nohup (SIGHUP) or
    as a background job (SIGINT) would hand that on, pil-bench would keep ignoring it as it
    should, and a test that signals a flight would see it fly on. default_signals.argv, which
    those tests start their flights with, sets both back to their defaults."""
    code = ("import signal; print(signal.getsignal(signal.SIGHUP) is signal.SIG_DFL, "
            "signal.getsignal(signal.SIGINT) is signal.default_int_handler)")
    before = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGHUP)}
    try:
        plain = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                               check=True, timeout=60)
        reset = subprocess.run(default_signals.argv([sys.executable, "-c", code]),
                               capture_output=True, text=True, check=True, timeout=60)
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
    assert plain.stdout.split() == ["False", "False"]  # the premise: inherited, still ignored
    assert reset.stdout.split() == ["True", "True"]


def test_a_dask_engine_takes_ctrl_c_unless_its_command_started_ignoring_it():
    """pil-compare/pil-sweep/pil-campaign --jobs handle Ctrl-C themselves while their engine is
    open, and give the handler back at close; a command started with SIGINT ignored (a
    background job of a script) keeps ignoring it, as pil-run does."""
    import threading

    from pil_bench.flights import Engine

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signal handlers are set in the main thread only")
    before = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        engine = Engine(1)
        try:
            taken = signal.getsignal(signal.SIGINT)
        finally:
            engine.close()
        assert taken is not signal.default_int_handler and callable(taken)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        engine = Engine(1)
        try:
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        finally:
            engine.close()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_finish_the_folder_and_stop_the_autopilot(tmp_path, signum):
    proc = subprocess.Popen(default_signals.argv(
        [sys.executable, "-m", "pil_bench.cli", "scenario2", "--link", "udp", "--quiet", "--out",
         str(tmp_path)]), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    children = []
    while time.monotonic() < deadline:  # until rows are on disk and the autopilot is known
        binary = list(tmp_path.glob("*/steps.bin"))
        children = children or autopilots_of(proc.pid)
        if binary and binary[0].stat().st_size > 0 and children:
            break
        time.sleep(0.05)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, err
    assert "Traceback" not in err
    info = json.loads((_folder(tmp_path) / "run.json").read_text())
    assert info["status"] == "interrupted"
    assert info["reason"].startswith(f"terminated by signal {signum} (")
    assert info["exit_status"] == 128 + signum
    assert 0 < info["rows"] == len(read_steps(_folder(tmp_path))["t"]) < info["steps"]
    assert (_folder(tmp_path) / "steps.parquet").is_file()
    assert children and all(_gone(pid) for pid in children)
    log = (_folder(tmp_path) / "firmware.log").read_text().strip().splitlines()
    assert "steps answered" in log[-1]  # pil-fw stopped as asked, and said what it saw


def _limited(limit: int):
    def apply():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_file_size_limit_stops_the_flight_at_the_first_refused_write(tmp_path):
    """RLIMIT_FSIZE makes the kernel refuse a write past 200 kB (EFBIG), as a full disk would:
    steps.bin or mavlink.tlog reaches it first (the tlog carries the GCS stream's messages too,
    so which one depends on the run's outputs). One line says so; the rows written before stay
    readable and are the steps flown; exit status 74."""
    out = subprocess.run([sys.executable, "-m", "pil_bench.cli", "scenario2", "--link", "udp",
                          "--quiet", "--out", str(tmp_path)], capture_output=True, text=True,
                         timeout=120, preexec_fn=_limited(200_000))
    assert out.returncode == EX_IOERR, out.stderr
    assert "Traceback" not in out.stderr
    (line,) = [x for x in out.stderr.splitlines() if x.startswith("failed: ")]
    assert re.search(r"the disk refused to write (steps\.bin|mavlink\.tlog) \(File too large\): "
                     r"the flight stopped there", line), line
    folder = _folder(tmp_path)
    info = json.loads((folder / "run.json").read_text())
    assert info["status"] == "failed" and info["reason"] in line
    assert info["exit_status"] == EX_IOERR
    rows = len(read_steps(folder)["t"])
    assert 0 < info["rows"] == rows < info["steps"]
    assert rows * 8 * len(json.loads((folder / "columns.json").read_text())) <= 200_000


FLY_ON_A_SMALL_DISK = """if True:
    import json, os, shutil, sys
    from pathlib import Path
    from pil_bench.bench import RunOptions, run
    from pil_bench.recorder import RESERVE, read_steps
    from pil_bench.scenario import load_scenario
    disk, copy, also_reserve = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3] == "1"

    def fill(done, total):  # another writer takes the disk during the flight
        if done > 50 and not (disk / "filler").exists():
            with open(disk / "filler", "wb", buffering=0) as fh:
                for size in (1 << 16, 1 << 12, 1 << 8, 1):
                    try:
                        while True:
                            fh.write(os.urandom(size))
                    except OSError:
                        pass
            if also_reserve:  # the reserve taken too: run.json cannot grow at all
                folder = next(p for p in disk.iterdir() if p.is_dir())
                os.truncate(folder / RESERVE, 0)
                with open(disk / "filler", "ab", buffering=0) as fh:
                    try:
                        while True:
                            fh.write(os.urandom(256))
                    except OSError:
                        pass
    r = run(load_scenario("scenario2"), RunOptions(link="udp", out=disk, progress=fill))
    shutil.copytree(r.run_dir, copy)
    print(json.dumps({"status": r.status, "reason": r.reason, "exit_status": r.exit_status,
                      "unrecorded": r.unrecorded, "rows": len(read_steps(r.run_dir)["t"])}))
"""


def _can_mount_tmpfs(where: Path) -> bool:
    where.mkdir()
    try:
        done = subprocess.run(["unshare", "-rm", "sh", "-c",
                               f"mount -t tmpfs -o size=64k tmpfs {where}"],
                              capture_output=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


@pytest.mark.parametrize("reserve_taken", [False, True])
def test_a_disk_that_fills_during_the_flight(tmp_path, reserve_taken):
    disk = tmp_path / "disk"
    if not _can_mount_tmpfs(disk):
        pytest.skip("no tmpfs can be mounted here (unshare -rm); the RLIMIT_FSIZE test stands")
    copy = tmp_path / "copy"
    done = subprocess.run(
        ["unshare", "-rm", "sh", "-c", 'mount -t tmpfs -o size=4m tmpfs "$0" && exec "$1" -c '
         '"$2" "$0" "$3" "$4"', str(disk), sys.executable, FLY_ON_A_SMALL_DISK, str(copy),
         "1" if reserve_taken else "0"],
        capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    r = json.loads(done.stdout.strip().splitlines()[-1])
    assert r["status"] == "failed" and r["exit_status"] == EX_IOERR
    assert "(No space left on device): the flight stopped there" in r["reason"]
    info = json.loads((copy / "run.json").read_text())
    assert (info["status"], info["reason"]) == ("failed", r["reason"])
    assert 51 <= info["rows"] == r["rows"] == len(read_steps(copy)["t"]) < 2500
    if reserve_taken:  # only the end fits: status, reason and rows over the first run.json
        assert r["unrecorded"].startswith("run.json holds only status, reason and rows")
        assert "did not fit" in info["note"] and "metrics" not in info
    else:
        assert r["unrecorded"] is None and info["exit_status"] == EX_IOERR
        assert info["metrics"]["ise"]["x"] > 0  # the whole run.json, from the rows on disk


PX4_RUN = [sys.executable, "-m", "pil_bench.cli", "scenario1", "--autopilot", "px4", "--link",
           "tcp", "--emulation-gps-check", "0.3", "--px4-end", "disarm", "--quiet"]


def test_sigterm_finishes_a_px4_run_folder_and_stops_its_emulation(tmp_path):
    """The px4 profile's loop (autopilot/px4.py) is stopped as the pil one is: SIGTERM in the
    mission ends it, the PX4 emulation the bench started is stopped, run.json says interrupted
    with the rows flown, events.jsonl and the tlog are kept."""
    proc = subprocess.Popen(default_signals.argv(PX4_RUN + ["--duration", "60", "--out",
                                                            str(tmp_path)]),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    children = []
    while time.monotonic() < deadline:  # until mission rows are on disk
        binary = list(tmp_path.glob("*/steps.bin"))
        children = children or autopilots_of(proc.pid)
        if binary and binary[0].stat().st_size > 0 and children:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err
    folder = _folder(tmp_path)
    info = json.loads((folder / "run.json").read_text())
    assert (info["status"], info["exit_status"]) == ("interrupted", 128 + signal.SIGTERM)
    assert info["reason"].startswith(f"terminated by signal {signal.SIGTERM} (")
    assert 0 < info["rows"] == len(read_steps(folder)["t"]) < info["steps"]
    assert info["px4"]["phases"].get("mission") is not None
    for name in ("steps.parquet", "events.jsonl", "mavlink.tlog"):
        assert (folder / name).is_file(), name
    assert children and all(_gone(pid) for pid in children)


def test_a_file_size_limit_stops_a_px4_flight_with_its_folder_finished(tmp_path):
    """The px4 profile writes rows, the tlog and events.jsonl: whichever the disk refuses first
    stops the flight (exit status 74), the rows written before kept and counted."""
    out = subprocess.run(PX4_RUN + ["--duration", "60", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=180,
                         preexec_fn=_limited(200_000))
    assert out.returncode == EX_IOERR, out.stderr
    assert "Traceback" not in out.stderr
    folder = _folder(tmp_path)
    info = json.loads((folder / "run.json").read_text())
    assert (info["status"], info["exit_status"]) == ("failed", EX_IOERR)
    assert re.search(r"the disk refused to write (steps\.bin|mavlink\.tlog|events\.jsonl) "
                     r"\(File too large\)", info["reason"]), info["reason"]
    rows = len(read_steps(folder)["t"]) if info["rows"] else 0
    assert info["rows"] == rows < info["steps"]


@pytest.mark.parametrize("why,said,status", [
    ("refused", "cancelled: another flight of the command was refused", 1),
    ("ctrl_c", "stopped by the user (Ctrl-C)", 130)])
def test_a_flight_its_command_stops_says_why(tmp_path, why, said, status):
    """A flight of pil-compare or pil-sweep stopped at its progress tick: for a Ctrl-C at the
    command, run.json says Ctrl-C; because another flight was refused, it says that, not a
    Ctrl-C no one pressed (the audit's pil-compare --param-set fcs4=nosuch)."""
    import uuid

    from pil_bench import flights
    from pil_bench.bench import RunOptions, run
    from pil_bench.scenario import load_scenario

    token = uuid.uuid4().hex
    flights._stop(token, flights.REFUSED if why == "refused" else flights.CTRL_C)
    try:
        r = run(load_scenario("scenario2"), RunOptions(
            duration=2.0, out=tmp_path, progress=lambda done, total: flights._tick(token)))
    finally:
        flights._STOPPED.pop(token, None)
    info = json.loads((r.run_dir / "run.json").read_text())
    assert info["status"] == "interrupted"
    assert info["reason"].startswith(said), info["reason"]
    assert r.exit_status == status
