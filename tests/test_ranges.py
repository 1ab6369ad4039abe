"""Every number a scenario, a vehicle, a parameter set and the command line give has a physical
range, and whatever a file holds, nothing flies, crashes or traces back on it (issue 24.4, 24.5):
one line names the file, the key and the range, before anything runs; run folders stay under
--out whatever the scenario's name."""

import json
import math
import shutil
import subprocess
import sys

import pytest
from fake_autopilot import airframe_file, endpoint

from firmware_stub.fcs import lookup, names
from mavhil import mavlink
from pil_bench.bench import COLUMNS, COLUMNS_TIMING, OPTION_FIELDS, RunOptions, run
from pil_bench.errors import ConfigError
from pil_bench.link import loopback
from pil_bench.recorder import make_run_dir
from pil_bench.scenario import (
    CONTROLLER_SCHEMA,
    SCENARIO_SCHEMA,
    VEHICLE_SCHEMA,
    load_scenario,
)
from pil_bench.schema import Field
from pil_bench.trajectory import KINDS
from pil_bench.trajectory.setpoints import CSV_COLUMNS
from pil_bench.wind import FIELDS as WIND_FIELDS


def _fields(schema, prefix=""):
    for key, spec in schema.items():
        if isinstance(spec, Field):
            yield prefix + key, spec
        elif isinstance(spec, dict):
            yield from _fields(spec, f"{prefix}{key}.")


SCHEMAS = {"scenario": SCENARIO_SCHEMA, "vehicle": VEHICLE_SCHEMA, "controllers": CONTROLLER_SCHEMA,
           "wind": WIND_FIELDS, "setpoints csv": CSV_COLUMNS, "options": OPTION_FIELDS,
           **{f"trajectory {k}": cls.schema for k, cls in KINDS.items()}}


@pytest.mark.parametrize("where", SCHEMAS)
def test_every_number_of_every_schema_has_both_ends_of_a_range(where):
    numbers = [(k, f) for k, f in _fields(SCHEMAS[where])
               if f.kind in ("float", "int", "vec", "vec_list")]
    assert numbers or where in ("controllers", "trajectory setpoints")  # no number of their own
    for key, f in numbers:
        ends = [f.minimum, f.maximum] if f.minimum is not None or not f.positive else [f.maximum]
        for end in ends:
            assert end is not None, (where, key)
            assert all(math.isfinite(e) for e in (end if isinstance(end, tuple) else (end,)))


@pytest.mark.parametrize("controller", names())
def test_every_parameter_of_every_set_has_a_range_that_holds_it(controller):
    """The controller resolves each of its sets (which checks every value against its range)
    and declares a range for no parameter it does not have."""
    fcs = lookup(controller)
    keys = set().union(*(set(p) for p in fcs.parameter_sets.values()))
    assert set(fcs.ranges) == keys
    for name in fcs.parameter_sets:
        endpoint(controller=controller, param_set=name)  # raises if a value is out of range


def _scenario(write_scenario, old, new, name="scenario2"):
    def edit(text):
        assert old in text, old
        return text.replace(old, new, 1)
    return write_scenario(name, edit)


@pytest.mark.parametrize("old,new,key,words", [
    ("[initial]\nposition = [0.0, 0.0, 0.0]", "[initial]\nposition = [1e308, 0.0, 0.0]",
     "initial.position[0]", "must be at most 5000, got 1e+308 (range -5000 to 5000 m)"),
    ("[initial]\nposition = [0.0, 0.0, 0.0]", "[initial]\nposition = [0.0, 0.0, -2.0]",
     "initial.position[2]", "must be at least 0, got -2 (range 0 to 5000 m)"),
    ("a = 2.0 ", "a = 1e308 ", "trajectory.a", "must be at most 5000, got 1e+308"),
    ("sigma = 0.005", "sigma = 1e308", "sensors.gyro.sigma",
     "must be at most 10, got 1e+308 (range 0 to 10 rad/s)"),
    ("w20 = 15.0", "w20 = 1e308", "wind.w20", "must be at most 100, got 1e+308 (range 0 to "
                                              "100 m/s)"),
    ("seed = 2", "seed = 99999999999999999999999", "seed", "must be at most"),
    ('name = "scenario2"', 'name = "../../../../x/y"', "name", "must be letters, digits"),
    ('name = "scenario2"', 'name = "a\\u0000b"', "name", "must be letters, digits"),
    ('name = "scenario2"', f'name = "{"n" * 300}"', "name",
     "is 300 bytes long, at most 100 (it names the run folder)"),
    ("[plant]", "[controllers.fcs1.params]\nMPC_XY_P = nan\n\n[plant]",
     "controllers.fcs1.params.MPC_XY_P", "fcs1's parameter must be from 0 to 2, got nan"),
    ("[plant]", "[controllers.fcs4.params]\nobserver_input = 1.5\n\n[plant]",
     "controllers.fcs4.params.observer_input", "must be a whole number from 0 to 2, got 1.5"),
    ("[plant]", '[controllers.fcs1.params]\nMPC_XY_P = "high"\n\n[plant]',
     "controllers.fcs1.params.MPC_XY_P", "must be a number, got 'high'"),
])
def test_a_number_out_of_its_range_is_refused_naming_file_key_and_range(write_scenario, old,
                                                                          new, key, words):
    path = _scenario(write_scenario, old, new)
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert info.value.key == key and words in info.value.reason
    assert str(info.value).startswith(f"{path}: {key}: ")


def test_a_vehicle_number_out_of_range_names_the_vehicle_file(write_scenario, tmp_path):
    path = _scenario(write_scenario, "seed = 2", "seed = 2")
    vehicle = tmp_path / "vehicles" / "paper-quad.toml"
    vehicle.write_text(vehicle.read_text().replace("jxx = 0.0232", "jxx = 1e308"))
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert str(info.value) == (f"{vehicle}: table1.jxx: must be at most 10000, got 1e+308 "
                               f"(range > 0 and ≤ 10000 kg m²)")


def test_a_setpoint_out_of_range_names_its_line_and_column(write_scenario, tmp_path):
    (tmp_path / "sp.csv").write_text("t,x,y,z\n0,0,0,0\n1,1e308,0,1\n")

    def setpoints(text):
        start, end = text.index("[trajectory]"), text.index("[plant]")
        return text[:start] + '[trajectory]\nkind = "setpoints"\nfile = "sp.csv"\n\n' + text[end:]
    path = write_scenario("scenario2", setpoints)
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert info.value.key == "trajectory.file"
    assert info.value.reason.endswith("sp.csv, line 3, column x: must be at most 5000, got "
                                      "1e+308 (range -5000 to 5000 m)")


# A table header of 50 000 dotted parts costs tomllib 8.8 s (its time grows with the square of
# the parts); 5 000 still nest the tables deeper than Python's recursion limit (1 000).
@pytest.mark.parametrize("text,words", [
    ("[deep]\nx = " + "[" * 50_000 + "]" * 50_000, "nested too deeply"),
    ("[deep]\nx = " + "{a = " * 50_000 + "1" + "}" * 50_000, "nested too deeply"),
    ("[" + ".".join(["trajectory"] + ["q"] * 5_000) + "]\nx = 1", "unknown key"),
    ("[" + ".".join(["controllers", "fcs2", "params"] + ["a"] * 5_000) + "]\nx = 1",
     "unknown parameter 'a'"),
])
def test_a_file_nested_thousands_deep_is_refused(write_scenario, text, words):
    path = write_scenario("scenario2", lambda t: t + "\n" + text + "\n")
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert words in info.value.reason and str(path) in str(info.value)


def test_a_file_that_is_not_utf8_is_refused(tmp_path, scenario_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(scenario_path("scenario2").read_bytes().replace(b"# ", b"# \xe9t\xe9 ", 1))
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert str(info.value) == f"{path}: file: is not UTF-8 text (byte 0xe9 at offset 2)"


@pytest.mark.parametrize("args,line", [
    (["--duration", "1e9"], "--duration: must be at most 86400, got 1e+09 (range > 0 and ≤ "
                            "86400 s)"),
    (["--duration", "1e308"], "--duration: must be at most 86400, got 1e+308"),
    (["--duration", "nan"], "--duration: must be finite, got nan"),
    (["--rate", "inf"], "--rate: must be finite, got inf (range 1 to 2000 Hz)"),
    (["--answer-timeout", "1e308"], "--answer-timeout: must be at most 60, got 1e+308"),
    (["--retries", "-1"], "--retries: must be at least 0, got -1 (range 0 to 10000)"),
    (["--max-misses", "0"], "--max-misses: must be at least 1, got 0"),
    (["--deadline", "nan"], "--deadline: must be finite, got nan"),
    (["--param", "MPC_XY_P=nan"], "--param MPC_XY_P: fcs1's parameter must be from 0 to 2, "
                                  "got nan"),
    (["--set", "wind.w20=1e308"], "wind.w20: must be at most 100, got 1e+308"),
    (["--set", "x=" + "[" * 50_000 + "]" * 50_000], "--set: x: the value is nested too deeply"),
])
def test_pil_run_refuses_a_number_out_of_range_in_one_line_before_anything_runs(tmp_path, args,
                                                                               line):
    out = subprocess.run([sys.executable, "-m", "pil_bench.cli", "scenario2", *args, "--quiet",
                          "--out", str(tmp_path / "runs")], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert line in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert not (tmp_path / "runs").exists()


def test_a_run_larger_than_the_disk_is_refused_before_anything_runs(tmp_path):
    """86 400 s at 2 000 Hz: 172.8 million rows of float64 columns, more than the disk holds."""
    sc = load_scenario("scenario2")
    columns = len(COLUMNS) + len(loopback.internals("fcs1")) + len(COLUMNS_TIMING)
    need = 86_400 * 2_000 * 8 * columns
    if shutil.disk_usage(tmp_path).free > need:
        pytest.skip(f"this disk holds {need} bytes of rows")
    with pytest.raises(ConfigError) as info:
        run(sc, RunOptions(duration=86_400.0, rate=2_000.0, out=tmp_path / "runs"))
    assert info.value.key == "--duration" and "is 172800000 steps, whose rows alone take" in (
        info.value.reason)
    assert not (tmp_path / "runs").exists()


def test_pil_fw_refuses_a_parameter_out_of_range_in_one_line(tmp_path):
    done = subprocess.run([sys.executable, "-m", "firmware_stub.main", "--airframe",
                           airframe_file(tmp_path), "--param", "MPC_XY_P=nan", "--port", "0"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == "pil-fw: fcs1: MPC_XY_P must be from 0 to 2, got nan\n"
    for flag, value in (("--port", "70000"), ("--rate", "nan"), ("--idle-timeout", "1e308")):
        bad = subprocess.run([sys.executable, "-m", "firmware_stub.main", "--airframe",
                              airframe_file(tmp_path), flag, value], capture_output=True,
                             text=True, timeout=60)
        assert bad.returncode == 2 and bad.stderr.startswith(f"pil-fw: {flag} must be from")


def test_the_autopilot_refuses_a_param_set_out_of_range_and_keeps_the_old_value():
    ep = endpoint()
    host = mavlink.MAVLink(None, srcSystem=250, srcComponent=1)
    ep.receive(host.heartbeat_encode(0, 8, 0, 0, 0).pack(host))
    for bad in (math.nan, 1e30, -1.0):
        reply = ep.receive(host.param_set_encode(1, 1, b"MPC_XY_P", bad, 9).pack(host))
        (msg,) = mavlink.MAVLink(None).parse_buffer(reply)
        assert msg.param_value == pytest.approx(0.95) and ep.fcs.params["MPC_XY_P"] == 0.95
    assert ep.rejected["param_refused"] == 3


@pytest.mark.parametrize("name", ["..", ".", "...-"])
def test_a_name_of_dots_makes_a_folder_under_out(tmp_path, write_scenario, name):
    path = _scenario(write_scenario, 'name = "scenario2"', f'name = "{name}"')
    r = run(load_scenario(str(path)), RunOptions(duration=0.2, out=tmp_path / "runs"))
    assert r.status == "completed" and r.run_dir.parent == tmp_path / "runs"
    assert r.run_dir.resolve().parent == (tmp_path / "runs").resolve()
    assert json.loads((r.run_dir / "run.json").read_text())["scenario"]["name"] == name


@pytest.mark.parametrize("name", ["../../x/y", "a\x00b", "n" * 300, ""])
def test_a_run_folder_is_never_made_outside_out_whatever_the_name(tmp_path, name):
    """A Scenario made in code, past the file's checks: the folder maker refuses it."""
    with pytest.raises(ConfigError) as info:
        make_run_dir(tmp_path / "runs", name, "fcs1", "inproc")
    assert info.value.key == "name" and "run folder" in info.value.reason
    assert not (tmp_path / "runs").exists() and list(tmp_path.iterdir()) == []
