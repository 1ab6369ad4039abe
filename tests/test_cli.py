"""A newcomer's commands, as a user types them: what pil-run refuses and how (one line, exit 2,
nothing written), what its summary says and where it goes, the pil-fw it would start, a signing
key, and one run's figures."""

import json
import os
import re
import socket
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from fake_autopilot import free_udp_port

from pil_bench.bench import COLUMNS_TIMING, RunOptions, run
from pil_bench.errors import LinkError
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def pil_run(capsys):
    """pil-run as typed, in this process (its exit code, stdout, stderr): a traceback would
    fail the test, as it would show in a terminal."""
    from pil_bench.cli import main

    return lambda *args: command(capsys, main, *args)


def command(capsys, main, *args):
    """A command's entry point called as typed: (exit code, stdout, stderr)."""
    capsys.readouterr()
    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def tree(folder: Path) -> list:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# -- refusals: one line, exit 2, nothing written ----------------------------------------------

@pytest.mark.parametrize("args,line", [
    (["--link", "serial", "--device", "/dev/ttyUSB9"],
     "pil-run: --device: names an external autopilot (/dev/ttyUSB9); add --external to fly it "
     "(without --external the bench starts its own loopback autopilot and would ignore "
     "--device)"),
    (["--link", "udp", "--peer", "10.0.0.2:14560"],
     "pil-run: --peer: names an external autopilot (10.0.0.2:14560); add --external to fly it "
     "(without --external the bench starts its own loopback autopilot and would ignore "
     "--peer)"),
    (["--link", "udp", "--external", "--peer", "127.0.0.1:14560", "--device", "/dev/ttyACM0"],
     "pil-run: --device: is for --link serial, not --link udp"),
    (["--link", "serial", "--external", "--device", "/dev/ttyACM0", "--peer", "h:1"],
     "pil-run: --peer: is for --link udp, not --link serial"),
    (["--handshake", "0"],
     "pil-run: --handshake: must be positive, got 0 (range > 0 and ≤ 3600 s)"),
    (["--link", "udp", "--baud", "57600"], "pil-run: --baud: is for --link serial, not --link udp"),
    (["--link", "serial", "--bind", "0.0.0.0"],
     "pil-run: --bind: is for --link udp or tcp, not --link serial"),
])
def test_an_autopilot_the_bench_would_not_fly_is_refused_in_one_line(pil_run, tmp_path, args,
                                                                    line):
    assert pil_run("scenario2", *args, "--out", str(tmp_path / "runs")) == (2, "", line + "\n")
    assert not (tmp_path / "runs").exists()


def test_an_out_folder_that_cannot_be_made_is_refused_in_one_line(pil_run, tmp_path):
    a_file = tmp_path / "passwd"
    a_file.write_text("root:x:0:0\n")
    cases = [("/proc/x", "pil-run: --out: cannot make a folder in /proc: No such file or "
                         "directory"),
             (str(a_file), f"pil-run: --out: {a_file} is a file, not a folder"),
             (str(a_file / "runs"), f"pil-run: --out: {a_file} is a file, not a folder")]
    for out_dir, line in cases:
        assert pil_run("scenario2", "--duration", "1", "--out", out_dir) == (2, "", line + "\n")
    assert tree(tmp_path) == ["passwd"] and a_file.read_text() == "root:x:0:0\n"
    assert not Path("/proc/x").exists()


def test_the_other_commands_refuse_such_an_out_folder_too(capsys, tmp_path, small_run):
    from pil_bench import cli, plot

    a_file = tmp_path / "file"
    a_file.write_text("")
    said = f"--out: {a_file} is a file, not a folder\n"
    commands = {"pil-compare": (cli.compare_main, ["scenario2", "--duration", "1"]),
                "pil-sweep": (cli.sweep_main, ["scenario2", "--controller", "fcs1"]),
                "pil-report": (cli.report_main, [str(small_run)]),
                "pil-plot": (plot.main, [str(small_run)])}
    for prog, (main, args) in commands.items():
        assert command(capsys, main, *args, "--out", str(a_file)) == (2, "", f"{prog}: {said}")
    assert tree(tmp_path) == ["file"]


def test_a_serial_device_that_does_not_exist_is_said_once_with_what_to_check(pil_run, tmp_path):
    device = str(tmp_path / "ttyUSB9")
    code, stdout, stderr = pil_run("scenario2", "--link", "serial", "--external", "--device",
                                   device, "--out", str(tmp_path / "runs"))
    assert code == 2 and stdout == ""
    lines = stderr.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"pil-run: cannot open serial port {device}: no such file or "
                               f"directory; check the device list (ls /dev/ttyACM*")
    for check in ("read and write it", "dialout", "QGroundControl"):  # the three
        assert check in lines[0]
    assert lines[0].lower().count("no such file") == 1 and "Errno" not in lines[0]
    assert not (tmp_path / "runs").exists()  # nothing flown: no run folder


def test_a_serial_port_another_program_holds_is_refused_before_a_run_folder(tmp_path):
    import serial

    from pil_bench.link.serial import PtyCable

    cable = PtyCable()
    held = serial.Serial(cable.ends[0], exclusive=True)  # as QGroundControl would hold it
    try:
        with pytest.raises(LinkError) as err:
            run(load_scenario("scenario2"),
                RunOptions(link="serial", external=True, device=cable.ends[0],
                           out=tmp_path / "runs"))
    finally:
        held.close()
        cable.close()
    assert str(err.value).startswith(f"cannot open serial port {cable.ends[0]}: it is held by "
                                     f"another program; check")
    assert not (tmp_path / "runs").exists()


def test_an_autopilot_that_never_answers_leaves_a_folder_that_says_nothing_flew(pil_run,
                                                                               tmp_path):
    """Once the port is open the run has a folder (the handshake's tlog is the evidence); its
    run.json and the summary say plainly that nothing flew, with no table of figures, and the
    failure goes to stderr once."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    try:
        code, stdout, stderr = pil_run("scenario2", "--link", "udp", "--external", "--peer",
                                       f"127.0.0.1:{port}", "--handshake", "1", "--quiet",
                                       "--out", str(tmp_path))
    finally:
        s.close()
    assert code == 1
    folder = next(tmp_path.iterdir())
    info = json.loads((folder / "run.json").read_text())
    assert info["status"] == "failed" and info["rows"] == 0
    assert info["reason"].startswith("nothing flown: no HEARTBEAT from the autopilot within 1 s")
    assert stderr == f"failed: {info['reason']}\n"
    assert stdout.splitlines() == [f"autopilot: external, on udp 127.0.0.1:{port}",
                                   f"run folder: {folder}"]  # no table of nan


# -- the summary: on stdout, which autopilot, --json -----------------------------------------

def test_the_summary_goes_to_stdout_and_names_the_loopback_autopilot(pil_run, tmp_path):
    code, stdout, stderr = pil_run("scenario2", "--link", "udp", "--duration", "1", "--quiet",
                                   "--out", str(tmp_path))
    assert code == 0 and stderr == ""
    folder = next(tmp_path.iterdir())
    info = json.loads((folder / "run.json").read_text())
    pid = info["autopilot"]["pid"]
    assert isinstance(pid, int) and pid != os.getpid()
    lines = stdout.splitlines()
    assert f"autopilot: loopback, python, process {pid} started by the bench, over udp " \
           f"127.0.0.1:" in stdout
    assert lines[-2:] == ["completed: all 25 steps flown", f"run folder: {folder}"]
    assert any(line.startswith("│ ISE x (eq. 86), m^2 s") for line in lines)


def test_inproc_names_the_bench_process_and_json_is_the_whole_stdout(pil_run, tmp_path):
    code, stdout, stderr = pil_run("scenario2", "--duration", "1", "--quiet", "--json", "--out",
                                   str(tmp_path))
    assert code == 0 and stderr == ""
    s = json.loads(stdout)  # nothing else on stdout
    info = json.loads((Path(s["run_dir"]) / "run.json").read_text())
    assert s["autopilot"] == {"profile": "pil", "external": False, "pid": os.getpid(),
                              "where": "inproc",
                              "reports": "pil-fw fcs1 25hz python", "impl": "python"}
    assert (s["status"], s["steps_flown"], s["steps"]) == ("completed", 25, 25)
    assert s["ise"] == info["metrics"]["ise"] and s["iadu"] == info["metrics"]["iadu"]
    assert s["rtt_ms"] == info["timing"]["rtt_ms"]


def test_a_run_json_the_disk_cut_short_still_gets_the_whole_summary(tmp_path, capsys):
    """A full disk left run.json with its end only (issue 24.3): pil-run's summary still names
    the autopilot and gives the figures, from what the bench knew, and says what was not
    recorded; --json carries it as ``unrecorded``."""
    import dataclasses

    from pil_bench import cli

    r = run(load_scenario("scenario2"), RunOptions(duration=1, out=tmp_path))
    whole = json.loads((r.run_dir / "run.json").read_text())
    (r.run_dir / "run.json").write_text(json.dumps(  # what Recorder.finish leaves then
        {k: whole[k] for k in ("status", "reason", "rows", "started", "finished")}))
    said = "run.json holds only status, reason and rows (No space left on device)"
    cut = dataclasses.replace(r, unrecorded=said)
    cli._print_summary(cut, as_json=True)
    got = capsys.readouterr()
    s = json.loads(got.out)
    assert s["unrecorded"] == said and said in got.err
    assert s["autopilot"] == {"profile": "pil", "external": False, "pid": os.getpid(),
                              "where": "inproc", "reports": "pil-fw fcs1 25hz python",
                              "impl": "python"}
    assert s["ise"] == whole["metrics"]["ise"] and s["steps_flown"] == whole["rows"] == 25
    cli._print_summary(cut, as_json=False)
    text = capsys.readouterr().out
    assert f"autopilot: loopback, python, inside the bench's process {os.getpid()} (inproc)" \
        in text
    assert "ISE x (eq. 86)" in text


# -- the pil-fw the bench would start --------------------------------------------------------

@pytest.mark.parametrize("firmware", ["python", "c"])
def test_print_firmware_config_is_one_copy_paste_to_the_same_flight(pil_run, tmp_path,
                                                                     firmware):
    """The printed pil-fw (in Python, or in C), started by hand, and the printed pil-run line
    fly the rows the bench's own loopback flight flies."""
    import shlex

    from fake_autopilot import pil_fw_program

    program = pil_fw_program(firmware)  # the C: built (skipped without the toolchain)

    port = free_udp_port()
    args = ["scenario2", "--link", "udp", "--firmware", firmware, "--controller", "fcs4",
            "--duration", "2",
            "--peer", f"127.0.0.1:{port}", "--external", "--quiet", "--out",
            str(tmp_path / "by-hand")]
    code, stdout, stderr = pil_run(*args, "--print-firmware-config")
    assert code == 0 and stderr == "", stderr
    commands = [shlex.split(line) for line in stdout.splitlines()
                if line and not line.startswith("#")]
    fw, again = commands
    assert fw[:1] == (["pil-fw"] if firmware == "python" else program)
    assert again == ["pil-run", *args]
    assert fw[fw.index("--airframe") + 1] == "paper-quad"
    assert fw[fw.index("--port") + 1] == str(port)
    assert not (tmp_path / "by-hand").exists()  # nothing flown
    autopilot = subprocess.Popen([*program, *fw[1:]],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert autopilot.stdout.readline().startswith("pil-fw: listening on udp")
        code, stdout, stderr = pil_run(*again[1:])
    finally:
        autopilot.terminate()
        autopilot.wait(timeout=10)
    assert code == 0, stdout + stderr
    impl = {"python": "python", "c": "c-host"}[firmware]
    assert f"autopilot: external, on udp 127.0.0.1:{port}; it reports 'pil-fw fcs4 25hz " \
           f"{impl}'" in stdout
    by_hand = read_steps(next((tmp_path / "by-hand").iterdir()))
    bench = read_steps(run(load_scenario("scenario2"),
                           RunOptions(link="udp", controller="fcs4", duration=2.0,
                                      firmware=firmware, out=tmp_path / "bench")).run_dir)
    names = [n for n in bench if n not in COLUMNS_TIMING]
    assert len(bench["t"]) == 50
    for n in names:
        assert np.array_equal(by_hand[n], bench[n], equal_nan=True), n


def test_print_firmware_config_names_a_vehicle_file_and_refuses_inproc(pil_run):
    example = ROOT / "examples" / "circle.toml"
    code, stdout, stderr = pil_run(str(example), "--link", "serial", "--print-firmware-config")
    assert code == 0, stderr
    fw = next(line for line in stdout.splitlines() if line.startswith("pil-fw "))
    assert f"--airframe {ROOT / 'examples' / 'vehicles' / 'example-quad.toml'}" in fw
    assert "--link serial --device /tmp/pil-fw" in fw
    assert stdout.splitlines()[-1].endswith("--external --device /tmp/pil-run")
    assert pil_run("scenario2", "--print-firmware-config") == (2, "", (
        "pil-run: --print-firmware-config: the bench starts pil-fw for --link udp or serial; "
        "--link inproc starts none (give --link udp)\n"))
    code, stdout, stderr = pil_run("scenario2", "--firmware", "qemu", "--print-firmware-config")
    assert (code, stdout) == (2, "") and "bench starts and stops itself" in stderr


# -- named airframes --------------------------------------------------------------------------

def test_pil_fw_flies_the_paper_quad_by_default_and_reads_vehicle_and_airframe_files(capsys,
                                                                                    tmp_path):
    from firmware_stub.main import build_parser, main
    from mavhil.airframes import load

    # Table 1 of the paper and the rotor constants of the vehicle file's comments
    table1 = {"mass": 1.72, "arm": 0.225, "jxx": 0.0232, "jyy": 0.0249, "jzz": 0.0342,
              "g": 9.81, "ct": 1.1525e-5, "cd": 5.7625e-7, "omega_max": 1100.0}
    assert build_parser().parse_args([]).airframe == "paper-quad"
    assert load("paper-quad") == table1
    example = ROOT / "examples" / "vehicles" / "example-quad.toml"
    vehicle = tomllib.loads(example.read_text())
    assert load(str(example)) == {**{k: vehicle["table1"][k] for k in
                                     ("mass", "arm", "jxx", "jyy", "jzz", "g")},
                                  **{k: vehicle["rotor"][k] for k in ("ct", "cd", "omega_max")}}
    folder = run(load_scenario("scenario2"), RunOptions(duration=0.2, out=tmp_path)).run_dir
    assert load(str(folder / "firmware.toml")) == table1  # what the bench gives pil-fw
    for bad, said in (("no-such-quad", "--airframe: no file 'no-such-quad' and no vehicle of "
                                       "that name (shipped: paper-quad)"),
                      (str(ROOT / "scenarios" / "scenario1.toml"),
                       "neither an [airframe] table nor a vehicle's [table1] and [rotor]")):
        code, _, stderr = command(capsys, main, "--airframe", bad)
        assert code == 2 and said in stderr and len(stderr.splitlines()) == 1


def test_the_firmware_reads_no_vehicle_of_the_bench():
    """One source: pil-fw's named airframes are the scenarios' vehicle files."""
    from mavhil.airframes import vehicle_file
    from pil_bench.scenario import load_scenario as load

    assert load("scenario1").vehicle_path.resolve() == vehicle_file("paper-quad").resolve()


# -- signing keys -----------------------------------------------------------------------------

def test_pil_keygen_writes_a_fresh_key_only_its_owner_reads(capsys, tmp_path):
    from mavhil.keygen import main

    key = tmp_path / "link.key"
    code, stdout, _ = command(capsys, main, str(key))
    assert code == 0 and stdout == f"{key}: a new signing key (mode 0600); give both sides " \
                                   f"--signing-key {key}\n"
    text = key.read_text()
    assert re.fullmatch(r"[0-9a-f]{64}\n", text)
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    assert command(capsys, main, str(key)) == (2, "", f"pil-keygen: {key} exists; give --force "
                                                      f"to replace it with a new key\n")
    assert key.read_text() == text  # never written over unasked
    key.chmod(0o644)
    assert command(capsys, main, str(key), "--force")[0] == 0
    assert re.fullmatch(r"[0-9a-f]{64}\n", key.read_text())
    assert key.read_text() != text and stat.S_IMODE(key.stat().st_mode) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.key"]
    r = run(load_scenario("scenario2"), RunOptions(link="udp", duration=1.0, signing_key=key,
                                                   out=tmp_path / "runs"))
    assert r.status == "completed", r.reason


def test_pil_keygen_refuses_a_folder_and_writes_nothing_beside_it(capsys, tmp_path):
    from mavhil.keygen import main

    folder = tmp_path / "keys"
    folder.mkdir()
    for extra in ((), ("--force",)):
        assert command(capsys, main, str(folder), *extra) == (
            2, "", f"pil-keygen: {folder} is a folder; name the key file to write, e.g. "
                   f"{folder / 'link.key'}\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keys"] and not any(folder.iterdir())


# -- one run's figures ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    return run(load_scenario("scenario2"),
               RunOptions(link="inproc", duration=2.0, out=tmp_path_factory.mktemp("runs"))
               ).run_dir


def test_pil_plot_draws_one_runs_figures_each_panel_with_its_unit(capsys, small_run, tmp_path,
                                                                  monkeypatch):
    from pil_bench import figures, plot

    seen = {}
    save = figures._save

    def keep(fig, path):
        seen[path.name] = [(ax.get_xlabel(), ax.get_ylabel(),
                            ax.get_zlabel() if hasattr(ax, "get_zlabel") else "")
                           for ax in fig.axes]
        return save(fig, path)

    monkeypatch.setattr(figures, "_save", keep)
    code, stdout, stderr = command(capsys, plot.main, str(small_run), "--out",
                                   str(tmp_path / "fig"))
    assert code == 0, stderr
    drawn = stdout.split()
    assert [Path(p).name for p in drawn] == [name for name, _, _ in plot.FIGURES]
    for p in drawn:
        assert Path(p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    units = (", m", ", deg", ", N", ", N m", ", ms", ", count", ", 0..1", ", m/s", ", s")
    for name, axes in seen.items():
        for labels in axes:
            for label in labels[1:2] + tuple(x for x in labels[::2] if x):
                assert label.endswith(units), (name, label)
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "run.json").write_text(json.dumps({"status": "failed"}))
    assert command(capsys, plot.main, str(empty)) == (
        2, "", f"pil-plot: {empty}: nothing to draw, the run flew no step\n")


def test_link_figure_counts_misses_and_resends_up_to_each_step(tmp_path, monkeypatch):
    from pil_bench import figures

    t = np.arange(5) * 0.04
    cols = {"t": t, "rtt_ms": np.ones(5), "late_ms": np.zeros(5),
            "missed": np.array([0, 1, 0, 1, 1.0]), "retries": np.array([2, 0, 0, 1, 0.0])}
    seen = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: seen.append(fig) or path)
    figures.link_timing([("run", cols)], tmp_path / "link.png", "link")
    ys = [ax.lines[0].get_ydata().tolist() for ax in seen[0].axes]
    assert ys[2] == [0, 1, 1, 2, 3] and ys[3] == [2, 2, 2, 3, 3]  # by hand


# -- what a comparison keeps ------------------------------------------------------------------

@pytest.mark.parametrize("keep", [False, True])
def test_explanation_flights_keep_a_tlog_only_when_asked(capsys, tmp_path, monkeypatch, keep):
    from pil_bench import cli
    from pil_bench.studies.tsmbaadc import plan

    def one_beside(group, flown, nominal):  # whatever the flights say: one flight beside them
        return [plan.Flight(group.scenario.nominal(), "fcs1", group.rate, "explain")]

    monkeypatch.setattr(plan, "explain", one_beside)
    args = ["scenario2", "--controllers", "fcs1", "--duration", "1", "--no-figures", "--out",
            str(tmp_path)]  # figures: test_metrics_report's; what is kept does not depend on them
    code, _, stderr = command(capsys, cli.compare_main, *args, *(["--explain-tlogs"] * keep))
    assert code == 0, stderr
    folder = next(tmp_path.glob("compare-*"))
    (beside,) = (folder / "explain").iterdir()
    (flown,) = folder.glob("*-fcs1-inproc")
    assert (beside / "mavlink.tlog").is_file() == keep
    assert json.loads((beside / "run.json").read_text())["link"]["tlog"] == keep
    assert (flown / "mavlink.tlog").stat().st_size > 0  # the comparison's own flight keeps it


def test_pil_run_help_imports_no_numerics_of_the_flight():
    """`pil-run --help` prints from the parser alone: the bench, its metrics (scipy) and the
    figures (matplotlib) are imported only by a command that flies or draws (issue 18.6)."""
    done = subprocess.run(
        [sys.executable, "-c", "import sys; from pil_bench.cli import build_parser; "
         "build_parser().format_help(); print(sorted(m for m in ('pil_bench.bench', 'scipy', "
         "'matplotlib') if m in sys.modules))"], capture_output=True, text=True, cwd=ROOT)
    assert (done.returncode, done.stdout) == (0, "[]\n"), done.stderr
