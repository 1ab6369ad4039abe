"""The C firmware over the real link (issue 20): pil-fw in C on the host (UDP, a pty pair) and
on an emulated Cortex-M4F (QEMU netduinoplus2), against the Python autopilot and each other.

- QEMU and the host C give the same step rows bit for bit: both compile one source of the math
  routines (newlib's float libm) and the same core, with float32 and no contraction;
- the C endpoint answers a script of bytes as firmware_stub's endpoint does (the second
  implementation is the expected value): handshake, echo, re-answer, stale drop, refusals,
  signing; the parameter protocol against firmware_stub's parameter sets;
- pil-fw in C refuses what pil-fw refuses, with the same exit status and one line;
- the bench's error paths: no toolchain, an image too big, QEMU exiting early, a guest that
  says nothing, Ctrl-C; each leaves a complete run folder.

Outside CI a missing toolchain skips these tests with the reason; under CI=true it fails them.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import default_signals
import numpy as np
import pytest
from fake_autopilot import airframe_file
from pymavlink.dialects.v20 import common as mavlink

from firmware_stub.airframe import Airframe
from firmware_stub.endpoint import Endpoint
from firmware_stub.fcs import lookup, names
from mavhil.contract import HOST_COMPID, HOST_SYSID
from mavhil.signing import enable
from pil_bench.bench import COLUMNS_TIMING, RunOptions, firmware_airframe, run
from pil_bench.errors import ConfigError
from pil_bench.hil import HostEncoder
from pil_bench.link.qemu import BUDGET_COLUMNS, ICOUNT_SHIFT
from pil_bench.recorder import STEPS, read_steps
from pil_bench.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SC = load_scenario("scenario2")
DURATION = 6.0  # s of scenario 2: 150 steps at 25 Hz, past the take-off
TOOLS = {"gcc": "gcc", "arm-none-eabi-gcc": "gcc-arm-none-eabi libnewlib-arm-none-eabi",
         "qemu-system-arm": "qemu-system-arm"}
NEWLIB = Path("/usr/src/newlib/newlib-3.3.0.tar.xz")


def require(*tools: str) -> None:
    """Skip (outside CI) or fail (CI=true) when a tool the C firmware needs is missing."""
    missing = [TOOLS[t] for t in tools if shutil.which(t) is None]
    if not NEWLIB.exists():
        missing.append("newlib-source")
    if missing:
        text = f"C firmware toolchain missing (Debian: apt-get install {' '.join(missing)})"
        if os.environ.get("CI") == "true":
            pytest.fail(text)
        pytest.skip(text)


def _build(product: str) -> str:
    proc = subprocess.run([sys.executable, "-m", "firmware.build_platform", product],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


@pytest.fixture(scope="module")
def host_exe() -> str:
    require("gcc")
    return _build("host")


def c_controllers() -> list[str]:
    """The controllers the C core has (the others are Python only, so far)."""
    try:
        from firmware.binding import load

        _, lib = load()
        return [mavlink_name(lib.fw_fcs_at(i).name) for i in range(lib.fw_fcs_count())]
    except Exception:  # no compiler: the tests that need one skip with the reason
        return ["fcs1"]


def mavlink_name(cstr) -> str:
    import cffi

    return cffi.FFI().string(cstr).decode()


def _rows(result) -> dict:
    c = read_steps(result.run_dir)
    return {n: v for n, v in c.items() if n not in COLUMNS_TIMING and n not in BUDGET_COLUMNS}


def _differ(a, b) -> list[str]:
    ra, rb = _rows(a), _rows(b)
    assert ra.keys() == rb.keys()
    return [n for n in ra if not np.array_equal(ra[n], rb[n], equal_nan=True)]


def _fly(tmp, **opt):
    return run(SC, RunOptions(duration=DURATION, out=tmp, **opt))


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    require("gcc", "arm-none-eabi-gcc", "qemu-system-arm")
    out = tmp_path_factory.mktemp("runs")
    got = {}
    for fcs in c_controllers():
        got["qemu", fcs] = _fly(out, controller=fcs, firmware="qemu")
        got["udp", fcs] = _fly(out, controller=fcs, firmware="c", link="udp")
    got["serial", "fcs1"] = _fly(out, controller="fcs1", firmware="c", link="serial")
    key = out / "link.key"
    key.write_text(secrets.token_hex(32) + "\n")
    got["qemu-signed", "fcs1"] = _fly(out, controller="fcs1", firmware="qemu", signing_key=key)
    return got


@pytest.mark.parametrize("fcs", c_controllers())
def test_qemu_and_host_c_give_the_same_rows_bit_for_bit(flights, fcs):
    q, h = flights["qemu", fcs], flights["udp", fcs]
    assert q.status == h.status == "completed", (q.reason, h.reason)
    assert _differ(q, h) == []
    assert np.all(read_steps(q.run_dir)["armed"][1:] == 1.0)


def test_host_c_flies_the_same_over_udp_and_a_pty_pair(flights):
    udp, ser = flights["udp", "fcs1"], flights["serial", "fcs1"]
    assert ser.status == "completed", ser.reason
    assert _differ(udp, ser) == []
    for result in (udp, ser):
        info = json.loads((result.run_dir / "run.json").read_text())
        assert info["firmware"]["impl"] == "c-host"
        assert Path(info["firmware"]["executable"]).name == "pil-fw-c"
        # what the C reports it flies (docs/link.md "Parameters"), against firmware_stub's set
        reported = info["controller"]["reported"]
        fcs = lookup("fcs1")
        assert reported["identity"] == {"controller": "fcs1", "param_set": fcs.default_set,
                                        "impl": "c-host"}
        assert reported["params"].keys() == fcs.parameter_sets[fcs.default_set].keys()
        assert reported["missing"] == [] and reported["rate_hz"] == 25.0
        auto = info["timing"]["autopilot"]  # the C's summary line, read from firmware.log
        assert auto["steps"] == result.timing["steps_flown"] and auto["rejected"] == {}


def test_qemu_flies_signed_as_unsigned(flights):
    """The key file reaches the guest by semihosting; every frame both ways is signed with it."""
    signed, plain = flights["qemu-signed", "fcs1"], flights["qemu", "fcs1"]
    assert signed.status == "completed", signed.reason
    assert _differ(signed, plain) == []
    assert signed.timing["rejected"] == {}
    assert json.loads((signed.run_dir / "run.json").read_text())["link"]["signing"] is True


def test_qemu_survives_loss_duplication_and_reordering_with_the_same_rows(flights, tmp_path):
    """Lost steps are re-sent and answered again from the guest's cache, never computed twice."""
    faulty = _fly(tmp_path, controller="fcs1", firmware="qemu", answer_timeout=0.05,
                  faults={"loss": 0.1, "duplicate": 0.05, "reorder": 0.05})
    assert faulty.status == "completed", faulty.reason
    assert faulty.timing["retries"] > 0
    assert _differ(faulty, flights["qemu", "fcs1"]) == []
    assert faulty.timing["autopilot"]["answered_again"] > 0
    # -icount: the guest's instruction counts are its own, whatever the link did around them,
    # to SysTick's resolution: each measured segment is a difference of two readings cut to whole
    # ticks (1.344 per instruction), so off by under 1/1.344 instruction; parsing sums four
    # segments (the step's four frames), the control law and packing one each; then rounded
    per_tick = 1.0 / (2 ** ICOUNT_SHIFT * 1e-9 * 168e6)
    clean, shaken = read_steps(flights["qemu", "fcs1"].run_dir), read_steps(faulty.run_dir)
    for name, segments in zip(BUDGET_COLUMNS, (4, 1, 1)):
        bound = np.floor(segments * per_tick + 0.5)
        assert np.max(np.abs(clean[name] - shaken[name])) <= bound, name


def test_qemu_reports_its_instruction_budget(flights):
    result = flights["qemu", "fcs1"]
    info = json.loads((result.run_dir / "run.json").read_text())
    fw = info["firmware"]
    assert fw["impl"] == "c-qemu" and fw["machine"].startswith("netduinoplus2")
    assert info["controller"]["reported"]["identity"]["impl"] == "c-qemu"
    c = read_steps(result.run_dir)
    parts = np.array([c[n] for n in BUDGET_COLUMNS])
    assert np.all(np.isfinite(parts)) and np.all(parts > 0)
    budget = fw["budget"]
    assert budget["unit"] == "instructions, not cycles"
    total = parts.sum(axis=0)
    assert budget["instr_total"]["max"] == total.max()
    assert budget["load_at_168mhz"]["max"] == pytest.approx(total.max() * 25.0 / 168e6)
    # the image's figures are arm-none-eabi-size's, and it fits the chip
    size = subprocess.run(["arm-none-eabi-size", "-B", fw["image"]], capture_output=True,
                          text=True, check=True).stdout.splitlines()[1].split()
    text, data, bss = (int(v) for v in size[:3])
    assert budget["flash_bytes"] == text + data <= 1024 * 1024
    assert budget["ram_bytes"] == data + bss <= 128 * 1024
    # SysTick runs at the 168 MHz CPU clock; -icount gives each instruction 2^shift ns
    log = (result.run_dir / "firmware.log").read_text()
    ticks = 2 ** ICOUNT_SHIFT * 1e-9 * 168e6
    assert f"SysTick counts {ticks:.4f} ticks per instruction" in log
    assert info["timing"]["autopilot"]["steps"] == result.timing["steps_flown"]


# -- the endpoint, byte for byte against firmware_stub's ---------------------------------------

class CFirmware:
    """pil-fw in C on a UDP port, driven by hand."""

    def __init__(self, exe: str, tmp: Path, *args: str) -> None:
        af = airframe_file(tmp)
        self.proc = subprocess.Popen([exe, "--port", "0", "--airframe", af, *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        banner = self.proc.stdout.readline().strip()
        self.addr = ("127.0.0.1", int(banner.rsplit(":", 1)[1]))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        host, port = self.sock.getsockname()
        self.source = f"{host}:{port}"  # where pil-fw hears it from
        self.sock.settimeout(0.5)
        self.err = ""

    def exchange(self, data: bytes, expect_reply: bool = True) -> bytes:
        self.sock.sendto(data, self.addr)
        try:
            return self.sock.recv(65535) if expect_reply else self._quiet()
        except TimeoutError:
            return b""

    def _quiet(self) -> bytes:
        self.sock.settimeout(0.1)
        try:
            return self.sock.recv(65535)
        except TimeoutError:
            return b""
        finally:
            self.sock.settimeout(0.5)

    def stop(self) -> str:
        self.proc.terminate()
        _, self.err = self.proc.communicate(timeout=5)
        self.sock.close()
        return self.err.strip().splitlines()[-1]

    def sources(self) -> list[dict]:
        """The refused sources pil-fw wrote when it stopped, as firmware_stub's main writes them:
        without the time of the first (checked to be an ISO 8601 time)."""
        line = next(x for x in self.err.splitlines() if x.startswith("pil-fw: refused sources "))
        rows = json.loads(line.split(" ", 3)[3])
        for r in rows:
            datetime.fromisoformat(r.pop("first"))
        return rows


def _parse(data: bytes, key: bytes | None = None) -> list:
    mav = mavlink.MAVLink(None)
    if key:
        mav.signing.secret_key = key
    return [m for m in mav.parse_buffer(data) or () if m.get_type() != "HEARTBEAT"] \
        if data else []


def _script(enc: HostEncoder) -> list[tuple[bytes, bool]]:
    """(bytes, answered?) in sending order: a ground station's HEARTBEAT, the handshake, the
    origin, steps, a re-sent step, a stale one, and what must be refused."""
    from pil_bench.sensors import HOME, Sensors

    sensors = Sensors(SC.data["sensors"], 7)
    state = [0.0] * 16
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    gcs_hello = gcs.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                     0).pack(gcs)  # a ground station first: never the peer
    out = [(gcs_hello, False), (enc.heartbeat(), True), (enc.origin(*HOME), False)]
    steps = []
    for k in range(4):
        m = sensors.measure(state, (0.0, 0.0, -9.81), 9.81)
        steps.append(b"".join(enc.step(40000 * k, m, (0.0, 0.0, -1.0), (0.0,) * 3, (0.0,) * 3,
                                       0.0, 0.0)))
    out += [(s, True) for s in steps]
    out.append((steps[-1], True))  # re-sent: answered again from the cache
    out.append((steps[1], False))  # older than the last step answered: stale
    intruder = mavlink.MAVLink(None, srcSystem=77, srcComponent=1)
    out.append((intruder.heartbeat_encode(0, 0, 0, 0, 0).pack(intruder), False))
    stray = mavlink.MAVLink_set_gps_global_origin_message(42, 0, 0, 0, 0)
    out.append((stray.pack(enc.mav), False))  # for another system
    out.append((b"\x00\x11garbage\x22", False))
    v1 = mavlink.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 3)
    out.append((v1.pack(enc.mav, force_mavlink1=True), False))  # both speak MAVLink 2 only
    corrupt = bytearray(enc.heartbeat())
    corrupt[12] ^= 0x40  # a payload bit: the CRC no longer holds
    out.append((bytes(corrupt), False))
    unknown = bytearray(enc.heartbeat())
    unknown[7:9] = b"\x77\x77"  # a message id of no dialect we know
    out.append((bytes(unknown), False))
    return out


def _answers_of(replies: list[bytes], key=None) -> list[list]:
    return [[(m.get_type(), getattr(m, "time_usec", None), getattr(m, "mode", None),
              getattr(m, "flags", None), getattr(m, "array_id", None),
              m.name if m.get_type() == "DEBUG_FLOAT_ARRAY" else None)
             for m in _parse(r, key)] for r in replies]


def _controls_of(replies: list[bytes]) -> list:
    return [list(m.controls) for r in replies for m in _parse(r)
            if m.get_type() == "HIL_ACTUATOR_CONTROLS"]


@pytest.mark.parametrize("fcs", ["fcs1"])
def test_c_endpoint_answers_a_script_as_firmware_stub_does(host_exe, tmp_path, fcs):
    af = Airframe.from_mapping(firmware_airframe(SC.vehicle))
    py = Endpoint(af, fcs, 0.04)
    c = CFirmware(host_exe, tmp_path, "--controller", fcs)
    py_replies, c_replies = [], []
    for data, answered in _script(HostEncoder()):
        py_replies.append(py.receive(data, c.source))
        c_replies.append(c.exchange(data, answered))
    summary = c.stop()
    assert _answers_of(c_replies) == _answers_of(py_replies)
    # who was refused: source, claimed ids, reason, count, as firmware_stub records them; but
    # pymavlink gives a message of an unknown id the ids 0, 0, where the C reads the frame's
    want = [{k: v for k, v in r.items() if k != "first"} for r in py.refused.as_list()]
    for r in want:
        if r["reason"] == "unknown_message":
            assert (r["sysid"], r["compid"]) == (0, 0)
            r["sysid"], r["compid"] = HOST_SYSID, HOST_COMPID
    assert c.sources() == want
    # the numbers: the same to float32 rounding (docs/firmware.md states the core's tolerances)
    for a, b in zip(_controls_of(c_replies), _controls_of(py_replies)):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)
    rejected = ", ".join(f"{k} {v}" for k, v in sorted(py.rejected.items()))
    assert summary == (f"pil-fw: {py.steps} steps answered, {py.replayed} answered again, "
                       f"{py.stale} stale dropped; rejected: {rejected}")


def test_c_signing_refuses_what_firmware_stub_refuses(host_exe, tmp_path):
    key, other = secrets.token_bytes(32), secrets.token_bytes(32)
    (tmp_path / "link.key").write_text(key.hex())
    af = Airframe.from_mapping(firmware_airframe(SC.vehicle))
    py = Endpoint(af, "fcs1", 0.04, signing_key=key)
    c = CFirmware(host_exe, tmp_path, "--signing-key", str(tmp_path / "link.key"))
    plain, wrong, right = HostEncoder(), HostEncoder(), HostEncoder()
    enable(wrong.mav, other)
    enable(right.mav, key)
    hello = right.heartbeat()
    script = [(plain.heartbeat(), False), (wrong.heartbeat(), False), (hello, True),
              (hello, False)]  # the same signed frame again: a replay
    replies = []
    for data, answered in script:
        py.receive(data)
        replies.append(c.exchange(data, answered))
    summary = c.stop()
    # the one answer is C's HEARTBEAT, signed with the key
    reader = mavlink.MAVLink(None)
    enable(reader, key)
    msgs = reader.parse_buffer(replies[2])
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"]
    assert msgs[0]._signed
    assert replies[0] == replies[1] == replies[3] == b""
    assert py.rejected == {"unsigned": 1, "bad_signature": 1, "replayed": 1}
    assert summary.endswith("rejected: bad_signature 1, replayed 1, unsigned 1")


def test_c_reports_its_parameters(host_exe, tmp_path):
    """PARAM_REQUEST_LIST / READ / SET (docs/link.md "Parameters"), against firmware_stub's
    parameter sets, the one source of the numbers."""
    enc = HostEncoder()
    c = CFirmware(host_exe, tmp_path, "--controller", "fcs1", "--param-set", "px4")
    c.exchange(enc.heartbeat())
    py_set = lookup("fcs1").parameter_sets["px4"]
    ask = mavlink.MAVLink_param_request_list_message(1, 1).pack(enc.mav)
    msgs = _parse(c.exchange(ask))
    assert msgs[0].get_type() == "STATUSTEXT" and msgs[0].text == "pil-fw fcs1 px4 c-host"
    values = msgs[1:]
    want = [*py_set.items(), ("FW_FCS_ID", names().index("fcs1")), ("FW_RATE_HZ", 25.0)]
    assert [(m.param_id, m.param_index, m.param_count) for m in values] == \
        [(k, i, len(want)) for i, (k, _) in enumerate(want)]
    assert [m.param_value for m in values] == [float(np.float32(v)) for _, v in want]
    by_name = mavlink.MAVLink_param_request_read_message(1, 1, b"MC_ROLL_P", -1).pack(enc.mav)
    (one,) = _parse(c.exchange(by_name))
    assert one.param_id == "MC_ROLL_P" and one.param_value == float(np.float32(6.5))
    new = mavlink.MAVLink_param_set_message(1, 1, b"MC_ROLL_P", 5.0, 9).pack(enc.mav)
    (held,) = _parse(c.exchange(new))
    assert held.param_value == 5.0
    rate = mavlink.MAVLink_param_set_message(1, 1, b"FW_RATE_HZ", 50.0, 9).pack(enc.mav)
    (kept,) = _parse(c.exchange(rate))
    assert kept.param_value == 25.0
    unknown = mavlink.MAVLink_param_set_message(1, 1, b"NO_SUCH", 1.0, 9).pack(enc.mav)
    assert c.exchange(unknown, False) == b""
    assert c.stop().endswith("rejected: param_read_only 1, unknown_param 1")


# -- pil-fw in C refuses what pil-fw refuses ---------------------------------------------------

BAD_ARGS = [
    ["--airframe", "/nonexistent/airframe.toml"],
    ["--airframe", "{af}", "--controller", "fcs9"],
    ["--airframe", "{af}", "--param-set", "nope"],
    ["--airframe", "{af}", "--param", "NO_SUCH=1"],
    ["--airframe", "{af}", "--param", "MC_ROLL_P=abc"],
    ["--airframe", "{af}", "--rate", "5000"],
    ["--airframe", "{bad_af}"],
    ["--airframe", "{af}", "--signing-key", "{bad_key}"],
    ["--airframe", "{af}", "--link", "serial"],
    ["--airframe", "{af}", "--link", "serial", "--device", "/nonexistent/tty"],
    ["--airframe", "{af}", "--bind", "127.0.0.1", "--port", "{taken}"],
    ["--airframe", "{af}", "--bind", "nosuch.invalid"],
]


def test_c_refuses_a_parameter_set_file_and_says_who_reads_it(host_exe, tmp_path):
    """A parameter-set file, which the Python pil-fw flies: pil-fw in C refuses it in one line
    that names the file and the flags pil-run gives it in its place (it did take the path for a
    set's name: "unknown parameter set")."""
    from firmware_stub.paramfile import write

    path = tmp_path / "searched.toml"
    write(str(path), "fcs4", "searched", "25hz", {"k1_x": 0.125})
    argv = ["--airframe", airframe_file(tmp_path), "--param-set", str(path), "--check-config"]
    py = subprocess.run([sys.executable, "-m", "firmware_stub.main", *argv],
                        capture_output=True, text=True, timeout=30)
    c = subprocess.run([host_exe, *argv], capture_output=True, text=True, timeout=30)
    assert py.returncode == 0, py.stderr
    assert c.returncode == 2 and c.stdout == ""
    (line,) = c.stderr.strip().splitlines()
    assert line.startswith(f"pil-fw: --param-set {path}: ") and "not a parameter-set file" in line
    assert "unknown parameter set" not in line and "--param NAME=VALUE" in line


@pytest.mark.parametrize("args", BAD_ARGS, ids=lambda a: " ".join(a[2:]) or a[1])
def test_c_refuses_what_pil_fw_refuses(host_exe, tmp_path, args):
    (tmp_path / "bad_af.toml").write_text("[airframe]\nmass = -1.0\n")
    (tmp_path / "bad.key").write_text("abc\n")
    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    holder.bind(("127.0.0.1", 0))
    subst = {"af": airframe_file(tmp_path), "bad_af": tmp_path / "bad_af.toml",
             "bad_key": tmp_path / "bad.key", "taken": holder.getsockname()[1]}
    argv = [a.format(**subst) for a in args]
    try:
        py = subprocess.run([sys.executable, "-m", "firmware_stub.main", *argv],
                            capture_output=True, text=True, timeout=30)
        c = subprocess.run([host_exe, *argv], capture_output=True, text=True, timeout=30)
    finally:
        holder.close()
    assert c.returncode == py.returncode == 2
    lines = c.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pil-fw: "), c.stderr
    assert "Traceback" not in c.stderr


def _external_c(host_exe, tmp, *argv):
    """Scenario 2 flown by pil-run --external against pil-fw in C started with ``argv``."""
    proc = subprocess.Popen([host_exe, "--port", "0", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        banner = proc.stdout.readline().strip()
        assert banner.startswith("pil-fw: listening on udp "), banner + proc.stderr.read()
        return _fly(tmp, link="udp", external=True, peer=banner.rsplit(" ", 1)[1])
    finally:
        proc.terminate()
        proc.communicate(timeout=10)


def test_c_takes_a_shipped_vehicle_or_a_vehicle_file_as_its_airframe(host_exe, tmp_path):
    """--airframe as pil-fw takes it (mavhil.airframes.load): a shipped vehicle's name (and it by
    default), or a vehicle file, read by the C from the shipped TOML itself: the flights equal
    the one on the [airframe] file the bench writes (the same numbers, from the one source)."""
    from mavhil.airframes import airframe_text, load

    bench = _fly(tmp_path / "bench", firmware="c", link="udp")
    for argv in (["--airframe", "paper-quad"], []):
        r = _external_c(host_exe, tmp_path / "ext", *argv)
        assert r.status == "completed", r.reason
        assert _differ(bench, r) == [], argv
    example = ROOT / "examples" / "vehicles" / "example-quad.toml"
    table = tmp_path / "example-airframe.toml"
    table.write_text(airframe_text(load(str(example))))
    a, b = (_external_c(host_exe, tmp_path / "ext", "--airframe", str(f))
            for f in (example, table))
    assert a.status == b.status == "completed", (a.reason, b.reason)
    assert _differ(a, b) == [] and _differ(a, bench) != []  # another vehicle, read as pil-fw


EXAMPLE_VEHICLE = ROOT / "examples" / "vehicles" / "example-quad.toml"
# A key pil-fw does not know, in a table it reads: the refused key -> (the file the key is added
# to, "airframe" for an [airframe] file of the example's airframe; its table; the line added).
UNKNOWN_KEYS = {
    "table1.masss": (EXAMPLE_VEHICLE, "table1", "masss = 1.0"),
    "rotor.omega_maxx": (ROOT / "mavhil" / "vehicles" / "paper-quad.toml", "rotor",
                         "omega_maxx = 1100.0"),
    "rotor.blade": (EXAMPLE_VEHICLE, "rotor", "blade.count = 2.0"),  # a dotted key
    "table1.extra": (EXAMPLE_VEHICLE, "table1.extra", "mass = 2.0"),  # a table inside [table1]
    "airframe.masss": ("airframe", "airframe", "masss = 1.0"),
}


def _unknown_key_file(tmp_path: Path, key: str) -> Path:
    from mavhil.airframes import airframe_text, load

    source, table, line = UNKNOWN_KEYS[key]
    if source == "airframe":
        text = airframe_text(load(str(EXAMPLE_VEHICLE)))
    else:
        text = source.read_text()
    header = re.compile(rf"^\[{re.escape(table)}\].*$", re.M)  # not a comment naming it
    text = (header.sub(lambda m: f"{m[0]}\n{line}", text, count=1) if header.search(text)
            else f"{text}\n[{table}]\n{line}\n")
    path = tmp_path / "typo.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("key", UNKNOWN_KEYS)
def test_pil_fw_refuses_a_key_it_does_not_know_as_pil_run_does(tmp_path, key):
    """A misspelt airframe field left unread would fly another vehicle than the file says; the
    host-only keys of [rotor] (inertia, time_constant) are known (the example holds both)."""
    import tomllib

    from pil_bench.scenario import VEHICLE_SCHEMA
    from pil_bench.schema import validate

    path = _unknown_key_file(tmp_path, key)
    py = subprocess.run([sys.executable, "-m", "firmware_stub.main", "--port", "0",
                         "--airframe", str(path)], capture_output=True, text=True, timeout=30)
    known = ", ".join({"table1": ("mass", "arm", "jxx", "jyy", "jzz", "g"),
                       "rotor": ("ct", "cd", "omega_max", "inertia", "time_constant"),
                       "airframe": ("mass", "arm", "jxx", "jyy", "jzz", "g", "ct", "cd",
                                    "omega_max")}[key.split(".")[0]])
    assert py.returncode == 2, py.stdout
    assert py.stderr == f"pil-fw: {path}: {key}: unknown key (known here: {known})\n"
    if not key.startswith("airframe."):  # pil-run refuses the same key of the vehicle file
        with pytest.raises(ConfigError, match=rf"^{key}: unknown key"):
            validate(tomllib.loads(path.read_text()), VEHICLE_SCHEMA)


@pytest.mark.parametrize("airframe", ["no-such-quad", "scenarios/scenario1.toml", *UNKNOWN_KEYS])
def test_c_refuses_an_airframe_with_pil_fw_s_words(host_exe, tmp_path, airframe):
    if airframe in UNKNOWN_KEYS:
        where = str(_unknown_key_file(tmp_path, airframe))
    else:
        where = str(ROOT / airframe) if "/" in airframe else airframe
    argv = ["--port", "0", "--airframe", where]
    py = subprocess.run([sys.executable, "-m", "firmware_stub.main", *argv],
                        capture_output=True, text=True, timeout=30)
    c = subprocess.run([host_exe, *argv], capture_output=True, text=True, timeout=30)
    assert c.returncode == py.returncode == 2, (c.stdout, py.stdout)
    assert c.stderr == py.stderr and len(c.stderr.splitlines()) == 1, (c.stderr, py.stderr)


@pytest.mark.parametrize("airframe", ["paper-quad", str(EXAMPLE_VEHICLE)])
def test_python_and_c_fly_a_shipped_vehicle_and_the_example(host_exe, airframe):
    """Both know every key of the vehicle files the bench ships (the host-only ones too)."""
    for cmd in ([sys.executable, "-m", "firmware_stub.main"], [host_exe]):
        proc = subprocess.Popen([*cmd, "--port", "0", "--airframe", airframe],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            banner = proc.stdout.readline()
        finally:
            proc.terminate()
            _, err = proc.communicate(timeout=10)
        assert banner.startswith("pil-fw: listening on udp "), (cmd, err)


def test_c_help_names_the_shipped_vehicles_and_the_host_s_flags(host_exe):
    from mavhil.airframes import DEFAULT, names

    out = subprocess.run([host_exe, "--help"], capture_output=True, text=True, timeout=10)
    assert out.returncode == 0
    text = " ".join(out.stdout.split())
    assert f"a vehicle shipped with the bench ({', '.join(names())})" in text
    assert f"default {DEFAULT}" in text
    for flag in ("--peer HOST:PORT", "--gcs URL", "--airframe NAME|FILE", "--signing-key FILE"):
        assert flag in text


def test_c_exits_when_the_simulator_falls_silent(host_exe, tmp_path):
    c = CFirmware(host_exe, tmp_path, "--idle-timeout", "0.3")
    c.exchange(HostEncoder().heartbeat())
    assert c.proc.wait(timeout=5) == 3
    err = c.proc.stderr.read()
    assert "pil-fw: simulator silent for 0.3 s, exiting" in err
    assert err.strip().splitlines()[-1].startswith("pil-fw: 0 steps answered")


# -- the bench's error paths -------------------------------------------------------------------

def test_firmware_c_needs_a_transport_of_its_own(tmp_path):
    with pytest.raises(ConfigError, match="--firmware: c runs as a process of its own"):
        _fly(tmp_path, firmware="c")
    with pytest.raises(ConfigError, match="direct hosts the Python autopilot"):
        _fly(tmp_path, firmware="c", link="direct")
    with pytest.raises(ConfigError, match="qemu flies over QEMU's own channel"):
        _fly(tmp_path, firmware="qemu", link="udp")


def _fake_qemu(tmp_path, monkeypatch, body: str) -> None:
    """A qemu-system-arm of our own first on PATH (the image is still built for real)."""
    fake = tmp_path / "bin" / "qemu-system-arm"
    fake.parent.mkdir()
    fake.write_text(f"#!/bin/sh\n{body}\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake.parent}{os.pathsep}{os.environ['PATH']}")


def test_qemu_exiting_early_fails_the_run_with_its_reason(tmp_path, monkeypatch):
    require("arm-none-eabi-gcc")
    _build("target")
    _fake_qemu(tmp_path, monkeypatch, "echo 'qemu-system-arm: no such machine' >&2; exit 1")
    result = _fly(tmp_path, firmware="qemu")
    assert result.status == "failed"
    assert "QEMU exit status 1: qemu-system-arm: no such machine" in result.reason
    info = json.loads((result.run_dir / "run.json").read_text())
    assert info["status"] == "failed" and info["reason"] == result.reason
    assert (result.run_dir / STEPS).exists()


def test_a_silent_guest_fails_the_run_and_is_stopped(tmp_path, monkeypatch):
    require("arm-none-eabi-gcc")
    _build("target")
    pid_file = tmp_path / "pid"
    _fake_qemu(tmp_path, monkeypatch, f"echo $$ > {pid_file}; exec sleep 60")
    result = run(SC, RunOptions(duration=DURATION, out=tmp_path, firmware="qemu",
                                handshake_timeout=0.5))
    assert result.status == "failed" and "no HEARTBEAT from the autopilot" in result.reason
    pid = int(pid_file.read_text())
    with pytest.raises(ProcessLookupError):  # stopped, and reaped, by the link's close
        os.kill(pid, 0)


def test_ctrl_c_stops_qemu_and_keeps_the_flight(tmp_path):
    """Ctrl-C ends a QEMU flight "interrupted", its rows kept and QEMU stopped. How long the
    ending takes is not asserted (QEMU's stop waits up to 3 s per stage; under load, finishing
    the folder takes longer): a flight that flew on after Ctrl-C would end "completed" at 60 s
    of real time, and the status says so."""
    require("arm-none-eabi-gcc", "qemu-system-arm")
    _build("target")
    proc = subprocess.Popen(default_signals.argv(
        [sys.executable, "-m", "pil_bench.cli", "scenario2", "--firmware", "qemu", "--out",
         str(tmp_path), "--quiet", "--pace", "realtime"]),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    run_json = None
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and run_json is None:
        found = list(tmp_path.glob("*/steps.bin"))
        if found and found[0].stat().st_size > 0:
            run_json = found[0].parent / "run.json"
        time.sleep(0.1)
    assert run_json is not None, "the flight did not start"
    info = json.loads(run_json.read_text())
    qemu_pid = _child_named(proc.pid, "qemu-system-arm")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    info = json.loads(run_json.read_text())
    assert info["status"] == "interrupted", (info["status"], info["reason"], err[-2000:])
    assert info["rows"] > 0 and (run_json.parent / STEPS).exists()
    with pytest.raises(ProcessLookupError):
        os.kill(qemu_pid, 0)


def _child_named(pid: int, name: str) -> int:
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if f"({name})" in stat and int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                return int(entry.name)
    raise AssertionError(f"no {name} child of {pid}")


def test_a_missing_toolchain_is_one_line_naming_the_packages(tmp_path):
    bare = tmp_path / "bin"
    bare.mkdir()
    env = dict(os.environ, PATH=str(bare), PIL_BENCH_CACHE=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-m", "firmware.build_platform", "target"],
                          capture_output=True, text=True, cwd=ROOT, env=env)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "firmware.build_platform: arm-none-eabi-gcc not found on PATH: install it to build the "
        "C firmware (Debian: apt-get install --no-install-recommends gcc-arm-none-eabi "
        "libnewlib-arm-none-eabi)"]


def test_the_size_check_names_what_does_not_fit():
    from firmware.build_platform import ImageTooBig, check_fits

    size = {"flash_bytes": 1048577, "flash_capacity": 1048576, "ram_bytes": 1000,
            "ram_capacity": 131072}
    with pytest.raises(ImageTooBig, match=r"^pil-fw.elf does not fit the STM32F405: flash "
                       r"1048577 of 1048576 bytes$"):
        check_fits(size, Path("pil-fw.elf"))
    check_fits(dict(size, flash_bytes=1048576), Path("pil-fw.elf"))  # exactly full fits


def test_a_core_computing_in_double_on_the_target_is_refused(tmp_path):
    """The Cortex-M4F's FPU is single precision: a double in the core is software double."""
    require("arm-none-eabi-gcc")
    from firmware.build import C_FLAGS
    from firmware.build_platform import TARGET_ARCH, BuildError, check_single_precision

    objs = []
    for name, body in (("fw_single", "return atan2f(y, x) * 2.0;"),
                       ("fw_double", "return (float)atan2(y, x);")):
        src = tmp_path / f"{name}.c"
        src.write_text(f"#include <math.h>\nfloat {name}(float y, float x) {{ {body} }}\n")
        objs.append(tmp_path / f"{name}.o")
        subprocess.run(["arm-none-eabi-gcc", *TARGET_ARCH, *C_FLAGS, "-O2", "-c", str(src), "-o",
                        str(objs[-1])], check=True)
    check_single_precision(objs[:1])
    with pytest.raises(BuildError, match=r"^fw_double.c computes in double on the Cortex-M4F "
                                         r"\(software double\): it calls (__aeabi_\w+, )*atan2$"):
        check_single_precision(objs)


def test_an_image_that_does_not_fit_is_refused(tmp_path):
    """The linker script's own check: 200 KB of .bss in 128 KB of SRAM."""
    require("arm-none-eabi-gcc")
    from firmware.build_platform import TARGET_ARCH, TARGET_DIR

    src = tmp_path / "big.c"
    src.write_text("static char big[200 * 1024];\nvoid fw_reset(void) { big[1] = 1; }\n"
                   "char *keep(void) { return big; }\n")
    proc = subprocess.run(["arm-none-eabi-gcc", *TARGET_ARCH, "-nostdlib",
                           f"-T{TARGET_DIR / 'stm32f405.ld'}", str(src), "-o",
                           str(tmp_path / "big.elf")], capture_output=True, text=True)
    assert proc.returncode != 0 and "RAM overflow" in proc.stderr
