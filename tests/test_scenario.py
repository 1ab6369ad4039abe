"""The scenario loader finds files by name or path and refuses malformed ones before anything
runs, naming the file, the key and what is wrong."""

from pathlib import Path

import pytest

from pil_bench.errors import ConfigError
from pil_bench.scenario import load_scenario


def test_finds_shipped_scenarios_by_name_and_path(scenario_path):
    for name in ("scenario1", "scenario2"):
        sc = load_scenario(name)
        assert sc.name == name and sc.rate == 25.0
        assert load_scenario(str(scenario_path(name))).data == sc.data


def test_unknown_scenario_is_refused():
    with pytest.raises(ConfigError, match="no scenario file 'nosuch'"):
        load_scenario("nosuch")


@pytest.mark.parametrize("old,new,key,reason", [
    ("rate = 25.0", "rate = 0.0", "rate", "at least 1"),
    ("rate = 25.0", 'rate = "fast"', "rate", "must be a number"),
    ("duration = 100.0", "duration = nan", "duration", "finite"),
    ("duration = 100.0", "duration = -5.0", "duration", "positive"),
    ("seed = 2", "seed = 2.5", "seed", "integer"),
    ("seed = 2\n", "seed = 2\nsede = 3\n", "sede", "unknown key"),
    ('name = "scenario2"\n', "", "name", "required but missing"),
    ('name = "scenario2"', 'name = "my/flight"', "name", "must be letters, digits, '-', '_' or "
                                                        "'.' (it names the run folder)"),
    ('kind = "figure_eight"', 'kind = "spiral"', "trajectory.kind", "must be one of"),
    ("omega = 0.2 ", "omgea = 0.2 ", "trajectory.omgea", "unknown key"),
    ("mass_scale = 1.3", "mass_scale = -1.3", "uncertainty.mass_scale", "positive"),
    ("k_d = [0.02, 0.02, 0.02]", "k_d = [0.02, 0.02]", "aero_disturbance.k_d", "3 elements"),
    ("sigma = 0.005", "sigma = -0.005", "sensors.gyro.sigma", "at least 0"),
    ("[attitude_disturbance]\nenabled = true", "[attitude_disturbance]\nenabled = 1",
     "attitude_disturbance.enabled", "true or false"),
])
def test_malformed_scenario_is_refused_with_file_key_and_reason(write_scenario, old, new, key,
                                                                 reason):
    def edit(text):
        assert old in text, old
        return text.replace(old, new, 1)
    path = write_scenario("scenario2", edit)
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    err = info.value
    assert err.key == key
    assert reason in err.reason
    assert str(path) in str(err)


def test_invalid_toml_is_refused(write_scenario):
    path = write_scenario("scenario2", lambda t: t + "\n[oops\n")
    with pytest.raises(ConfigError, match="not valid TOML") as info:
        load_scenario(str(path))
    assert str(path) in str(info.value)


def test_negative_mass_in_vehicle_is_refused(write_scenario, tmp_path):
    path = write_scenario("scenario2", lambda t: t)
    vehicle = tmp_path / "vehicles" / "paper-quad.toml"
    vehicle.write_text(vehicle.read_text().replace("mass = 1.72", "mass = -1.72"))
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert info.value.key == "table1.mass" and str(vehicle) in str(info.value)


def test_unknown_vehicle_is_refused_naming_where_it_was_looked_for(write_scenario, tmp_path):
    path = write_scenario("scenario2", lambda t: t.replace('"paper-quad"', '"no-such-quad"'))
    with pytest.raises(ConfigError, match="no vehicle file 'no-such-quad'") as info:
        load_scenario(str(path))
    for place in (tmp_path / "vehicles" / "no-such-quad.toml", tmp_path / "no-such-quad.toml"):
        assert str(place) in info.value.reason
    assert "paper-quad" in info.value.reason  # the one installed with the bench


def test_a_vehicle_file_beside_the_scenario_is_found(tmp_path):
    """examples/circle.toml copied with its vehicle into one folder, as a user copies them."""
    root = Path(__file__).resolve().parents[1] / "examples"
    (tmp_path / "circle.toml").write_text((root / "circle.toml").read_text())
    (tmp_path / "example-quad.toml").write_text(
        (root / "vehicles" / "example-quad.toml").read_text())
    sc = load_scenario(str(tmp_path / "circle.toml"))
    assert sc.name == "example-circle"
    assert sc.vehicle == load_scenario(str(root / "circle.toml")).vehicle


def test_without_switches_off_exactly_the_named_sources():
    from pil_bench.scenario import SOURCES

    sc = load_scenario("scenario2")
    on = sc.sources_on()
    assert "wind" in on and "sensors.position" in on and "sensors.velocity" not in on
    for k in on:
        v = sc.without(k)
        assert v.variant == f"-{k}" and v.sources_on() == [s for s in on if s != k]
        assert sc.sources_on() == on  # the scenario itself is left as it was
    both = sc.without("wind").without("sensors.gyro")
    assert both.variant == "-wind -sensors.gyro"
    assert sc.without("sensors.velocity").variant is None  # already off: the same flight
    assert sc.nominal().sources_on() == [] and sc.nominal().variant == "nominal"
    assert list(sc.without(*SOURCES).data.items()) == list(sc.nominal().data.items())
    with pytest.raises(ConfigError, match="source: unknown rain; known: wind,"):
        sc.without("rain")


def test_set_overrides_a_scenario_value_and_bad_ones_are_refused_by_name():
    from pil_bench.scenario import parse_overrides

    sc = load_scenario("scenario2", parse_overrides(
        ["sensors.velocity.enabled=true", "sensors.velocity.sigma=[0.05, 0.05, 0.05]",
         "wind.w20 = 30", 'trajectory.kind="figure_eight"']))
    assert sc.data["sensors"]["velocity"] == {"enabled": True, "sigma": [0.05, 0.05, 0.05]}
    assert sc.data["wind"]["w20"] == 30.0 and "sensors.velocity" in sc.sources_on()
    assert sc.overrides["wind.w20"] == 30 and load_scenario("scenario2").overrides is None
    for items, words in ((["wind.w20"], "--set: expected KEY=VALUE"),
                         (["wind.w20=abc"], "--set: wind.w20: 'abc' is not a TOML value"),
                         ([".x=1"], "--set: expected KEY=VALUE")):
        with pytest.raises(ConfigError, match=words):
            parse_overrides(items)
    for items, words in ((["wind.bogus=1"], r"with --set: wind\.bogus: unknown key"),
                         (["duration=-1"], "with --set: duration: must be positive"),
                         (["duration.x=1"], "with --set: duration.x: duration is not a table")):
        with pytest.raises(ConfigError, match=words):
            load_scenario("scenario2", parse_overrides(items))


def test_scaled_multiplies_one_size_of_a_source_and_names_the_variant():
    sc = load_scenario("scenario2")
    half = sc.scaled("sensors.position", ("sigma", "p_e"), 0.5)
    assert half.data["sensors"]["position"]["sigma"] == [0.5 * v for v in
                                                         sc.data["sensors"]["position"]["sigma"]]
    assert half.variant == "sensors.position*0.5"
    assert sc.data["sensors"]["position"]["sigma"] == [0.02, 0.02, 0.02]  # the original kept
    uniform = load_scenario("scenario2", {"sensors.position.distribution": "uniform",
                                          "sensors.position.sigma": [0.0] * 3,
                                          "sensors.position.p_e": [0.02] * 3})
    assert uniform.scaled("sensors.position", ("sigma", "p_e"), 0.25).data["sensors"][
        "position"]["p_e"] == [0.005] * 3
    with pytest.raises(ConfigError, match="source: unknown gps"):
        sc.scaled("gps", ("sigma",), 0.5)


def test_finer_step_keeps_the_sensor_noise_density():
    """At k times the rate the per-sample std of white noise goes up by sqrt(k): the same
    density, so only the step changes; biases stay."""
    sc = load_scenario("scenario2")
    fine = sc.finer_step(4)
    assert fine.variant == "step/4"
    s0, s1 = sc.data["sensors"], fine.data["sensors"]
    assert s1["position"]["sigma"] == pytest.approx([2.0 * v for v in s0["position"]["sigma"]])
    assert s1["gyro"]["sigma"] == pytest.approx(2.0 * s0["gyro"]["sigma"])
    assert s1["gyro"]["bias"] == s0["gyro"]["bias"]
    assert s0["position"]["sigma"] == [0.02, 0.02, 0.02]  # the original kept


def test_pil_fw_knows_the_keys_pil_run_knows_in_the_tables_it_reads():
    """pil-fw (mavhil.airframes.KNOWN, in C too) refuses an unknown key of [table1] and [rotor]:
    it must refuse no key there that pil-run takes, and take none that pil-run refuses."""
    from dataclasses import fields

    from firmware_stub.airframe import Airframe
    from mavhil.airframes import FIELDS, KNOWN
    from pil_bench.scenario import VEHICLE_SCHEMA

    assert set(KNOWN) == {"airframe", *FIELDS.values()}
    for table in set(FIELDS.values()):
        assert set(KNOWN[table]) == set(VEHICLE_SCHEMA[table]), table
    assert set(KNOWN["airframe"]) == {f.name for f in fields(Airframe)} == set(FIELDS)
