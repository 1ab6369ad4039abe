"""A parameter-set file (as pil-campaign --search writes one) flown by pil-run in-process and by
pil-fw in its own process: the autopilot reports the values the file gives, over its base set."""

from __future__ import annotations

import json

import pytest

from firmware_stub.fcs import lookup
from firmware_stub.paramfile import read, write
from pil_bench.bench import RunOptions, run
from pil_bench.errors import ConfigError
from pil_bench.scenario import load_scenario


def test_a_written_file_reads_back_the_same_values(tmp_path):
    path = tmp_path / "s.toml"
    values = {"k1_x": 0.1 + 0.2, "k1_y": 1e-7 / 3}
    write(str(path), "fcs4", "mine", "25hz", values, "a test")
    assert read(str(path)) == {"controller": "fcs4", "name": "mine", "base": "25hz",
                               "params": values}
    path.write_text('controller = "fcs4"\nname = "x"\nbase = "25hz"\nspeed = 3\n')
    with pytest.raises(ValueError, match="speed: unknown key"):
        read(str(path))


@pytest.mark.parametrize("link", ["inproc", "udp"])
def test_pil_run_and_pil_fw_fly_the_file(tmp_path, link):
    path = tmp_path / "searched.toml"
    write(str(path), "fcs4", "searched", "25hz", {"k1_x": 0.125, "k1_y": 0.375})
    r = run(load_scenario("scenario2"), RunOptions(link=link, param_set=str(path), duration=0.4,
                                                   params={"k1_y": 0.5}, out=tmp_path))
    assert r.ok, r.reason
    info = json.loads((r.run_dir / "run.json").read_text())["controller"]
    base = lookup("fcs4").parameter_sets["25hz"]
    reported = info["reported"]["params"]
    assert info["name"] == "fcs4" and info["param_set"] == "25hz"
    assert reported["k1_x"] == 0.125 and reported["k1_y"] == 0.5  # --param over the file
    assert reported["k2_x"] == base["k2_x"]
    assert info["param_set_file"]["params"] == {"k1_x": 0.125, "k1_y": 0.375}


def test_a_file_of_another_controller_is_refused(tmp_path):
    path = tmp_path / "s.toml"
    write(str(path), "fcs4", "s", "25hz", {})
    with pytest.raises(ConfigError, match="is a set of fcs4, not of fcs2"):
        run(load_scenario("scenario2"), RunOptions(controller="fcs2", param_set=str(path),
                                                   out=tmp_path))
