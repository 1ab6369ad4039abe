"""The paper's disturbances, uncertainty and sensor errors as seeded data: repeatable bit for
bit, independent per source, and a scenario with every source off is the nominal plant."""

import math
import re

import numpy as np
import pytest

from pil_bench import disturbances, plant
from pil_bench.bench import RunOptions, run
from pil_bench.errors import ConfigError
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

DURATION = 24.0  # s: past the t = 15 s switch-on of the wind and torques
WALL_CLOCK = {"t_send", "t_recv", "rtt_ms", "late_ms", "retries", "missed"}


def _fly(tmp_path, path="scenario2", **kw):
    result = run(load_scenario(str(path)), RunOptions(duration=DURATION, out=tmp_path, **kw))
    assert result.status == "completed", result.reason
    return read_steps(result.run_dir), result


def _same(a, b, names):
    return all(np.array_equal(a[n], b[n], equal_nan=True) for n in names)


def test_eq82_opposes_the_relative_wind():
    f = disturbances.aero_force((2.0, -1.0, 0.0), (5.0, 1.0, 0.0), (0.1, 0.2, 0.3))
    assert f == pytest.approx((0.1 * 9.0, 0.2 * 4.0, 0.0))


def test_eq83_switches_on_and_has_the_paper_form(scenario_path):
    sc = load_scenario("scenario2")
    torque = disturbances.AttitudeTorque(sc.data["attitude_disturbance"])
    assert torque.at(14.99) == (0.0, 0.0, 0.0)
    t = 20.0
    assert torque.at(t) == pytest.approx(
        (0.5 * math.cos(0.4 * t), 0.5 * math.sin(0.5 * t), 0.5 * math.sin(0.7 * t)), abs=1e-12)


def test_logged_errors_are_what_the_autopilot_read_in_the_frame_of_the_logged_positions(tmp_path):
    """The position each HIL_GPS carried to the autopilot (the tlog, decoded by pymavlink, mapped
    back to north, east and altitude up by the inverse of the flat-earth map at home) is the
    true position plus the logged position error, on every axis, to within the message's
    rounding (1e-7 deg, 1 mm): the logged error is what the autopilot read, z altitude up."""
    from pymavlink import mavutil

    from pil_bench.sensors import EARTH_RADIUS, HOME

    c, result = _fly(tmp_path)
    log = mavutil.mavlink_connection(str(result.run_dir / "mavlink.tlog"))
    sent = []
    while (msg := log.recv_match(type="HIL_GPS")) is not None:
        sent.append((msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3))
    assert len(sent) == len(c["t"])  # one per step, none re-sent in lockstep
    lat, lon, alt = np.array(sent).T
    read = {"x": np.radians(lat - HOME[0]) * EARTH_RADIUS,
            "y": np.radians(lon - HOME[1]) * EARTH_RADIUS * math.cos(math.radians(HOME[0])),
            "z": alt - HOME[2]}
    half_step = {"x": np.radians(0.5e-7) * EARTH_RADIUS,
                 "y": np.radians(0.5e-7) * EARTH_RADIUS * math.cos(math.radians(HOME[0])),
                 "z": 0.5e-3}
    for a in "xyz":
        gap = np.abs(read[a] - (c[a] + c[f"pos_err_{a}"]))
        assert gap.max() <= half_step[a] * (1 + 1e-6), a
        assert np.std(c[f"pos_err_{a}"]) > 3 * half_step[a]  # the error is more than rounding
    on = c["t"] >= 15.0
    assert np.any(c["d_z"][on] != 0.0)


def test_same_seed_same_run_other_seed_other_gusts(tmp_path):
    a, _ = _fly(tmp_path)
    b, _ = _fly(tmp_path)
    c, _ = _fly(tmp_path, seed=99)
    names = [n for n in a if n not in WALL_CLOCK]
    assert _same(a, b, names)
    on = a["t"] >= 15.0
    assert not np.array_equal(a["wind_n"][on], c["wind_n"][on])
    assert not np.array_equal(a["gyro_err_p"], c["gyro_err_p"])
    assert np.all(a["wind_n"][~on] == 0.0) and np.any(a["wind_n"][on] != 0.0)


def test_one_sources_parameters_leave_the_others_draws_alone(tmp_path, write_scenario):
    base, _ = _fly(tmp_path)
    noisier = write_scenario("scenario2", lambda t: t.replace("sigma = 0.005", "sigma = 0.02"))
    other, _ = _fly(tmp_path, noisier)
    # the gyro noise is four times larger, drawn from the same normals ...
    on = base["gyro_err_p"] != 0.0
    bias = 0.002
    ratio = (other["gyro_err_p"][on] - bias) / (base["gyro_err_p"][on] - bias)
    assert np.allclose(ratio, 4.0)
    # ... while the position error stream is untouched (the flight itself differs, of course)
    for n in ("pos_err_x", "pos_err_y", "pos_err_z"):
        assert np.array_equal(base[n], other[n])


def test_plant_flies_perturbed_while_the_firmware_keeps_nominal(tmp_path):
    import json
    import tomllib
    _, result = _fly(tmp_path)
    info = json.loads((result.run_dir / "run.json").read_text())
    fw = tomllib.loads((result.run_dir / "firmware.toml").read_text())["airframe"]
    table1 = info["vehicle"]["resolved"]["table1"]
    assert fw["mass"] == table1["mass"] and fw["jxx"] == table1["jxx"]
    assert info["vehicle"]["plant"]["mass"] == pytest.approx(1.3 * table1["mass"])
    assert info["vehicle"]["plant"]["jzz"] == pytest.approx(1.5 * table1["jzz"])


ALL_OFF = {
    "[uncertainty]\nenabled = true": "[uncertainty]\nenabled = false",
    "[unmodelled]\nenabled = true": "[unmodelled]\nenabled = false",
    "[wind]\nenabled = true": "[wind]\nenabled = false",
    "[aero_disturbance]\nenabled = true": "[aero_disturbance]\nenabled = false",
    "[attitude_disturbance]\nenabled = true": "[attitude_disturbance]\nenabled = false",
    "[sensors.gyro]\nenabled = true": "[sensors.gyro]\nenabled = false",
    "[sensors.position]\nenabled = true": "[sensors.position]\nenabled = false",
}


def test_every_source_off_is_the_nominal_plant_exactly(tmp_path, write_scenario):
    def edit(text):
        for old, new in ALL_OFF.items():
            assert old in text, old
            text = text.replace(old, new)
        return text
    path = write_scenario("scenario2", edit)
    assert load_scenario(str(path)).data == load_scenario("scenario2").nominal().data
    c, _ = _fly(tmp_path, path)
    for n in ("wind_n", "wind_e", "wind_d", "d_x", "d_y", "d_z", "d_phi", "d_theta", "d_psi",
              "gyro_err_p", "gyro_err_q", "gyro_err_r", "pos_err_x", "pos_err_y", "pos_err_z"):
        assert np.all(c[n] == 0.0), n
    # Replaying the logged commands through the nominal plant (Table 1, no unmodelled terms,
    # no disturbance) reproduces every logged state bit for bit.
    sc = load_scenario(str(path))
    p = plant.PlantParams.from_vehicle(sc.vehicle, unmodelled=False)
    s = plant.initial_state([0, 0, 0], [0, 0, 0])
    keys = ["x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi"]
    for k in range(len(c["t"])):
        logged = [c[n][k] for n in keys]
        mine = [s[0], s[1], -s[2], s[3], s[4], -s[5], s[6], s[7], s[8]]
        assert logged == mine, k
        cmd = [c[f"m{i}"][k] for i in range(4)]
        s = plant.step(s, cmd, p, (0.0,) * 6, sc.dt)


def test_a_hard_touchdown_ends_the_run(tmp_path, write_scenario):
    """Starting at 10 m with the thrust capped below hover, the vehicle falls; the run ends
    when it hits the ground, saying so, instead of flying on from there."""
    path = write_scenario("scenario2", lambda t: t.replace(
        "position = [0.0, 0.0, 0.0]      # m, on the ground", "position = [0.0, 0.0, 10.0]"))
    result = run(load_scenario(str(path)),
                 RunOptions(duration=10.0, out=tmp_path, params={"MPC_THR_MAX": 0.2}))
    assert result.status == "diverged"
    assert "hit the ground at" in result.reason


def test_a_tilted_touchdown_ends_the_run(tmp_path, write_scenario):
    """Dropped from 0.15 m at 45 deg of roll with the thrust capped near zero and no roll
    angle gain (the rate loop holds the tilt), the vehicle lands tilted; the ground would hold
    it there, so the run ends, saying at what tilt."""
    path = write_scenario("scenario2", lambda t: t.replace(
        "position = [0.0, 0.0, 0.0]      # m, on the ground", "position = [0.0, 0.0, 0.15]")
        .replace("attitude_deg = [0.0, 0.0, 0.0]", "attitude_deg = [45.0, 0.0, 0.0]"))
    result = run(load_scenario(str(path)),
                 RunOptions(duration=5.0, out=tmp_path,
                            params={"MPC_THR_MAX": 0.02, "MC_ROLL_P": 0.0}))
    assert result.status == "diverged"
    assert re.search(r"on the ground at 4\d deg of tilt at t=0\.\d\d s", result.reason), \
        result.reason
    assert "(crash tilt 30 deg)" in result.reason
    c = read_steps(result.run_dir)  # every step up to the touchdown is kept
    assert len(c["t"]) == round(float(result.reason.split("t=")[1].split(" ")[0]) / 0.04)


def test_a_scenario_that_starts_tilted_on_the_ground_is_refused(tmp_path, write_scenario):
    path = write_scenario("scenario2", lambda t: t.replace(
        "attitude_deg = [0.0, 0.0, 0.0]", "attitude_deg = [25.0, 25.0, 0.0]"))
    with pytest.raises(ConfigError, match=r"initial\.attitude_deg.*tilts the vehicle 35 deg"):
        run(load_scenario(str(path)), RunOptions(out=tmp_path / "runs"))
    assert not (tmp_path / "runs").exists()  # refused before a run folder is made
    assert math.degrees(plant.tilt(plant.initial_state([0, 0, 0], [25.0, 25.0, 0.0]))) \
        == pytest.approx(math.degrees(math.acos(math.cos(math.radians(25.0)) ** 2)))


def test_sensor_errors_have_the_stated_bias_and_standard_deviation():
    """Eqs. (84), (85) and the optional GPS velocity error, sampled 20 000 times at a state at
    rest: each error's mean is its bias and its std its sigma, within 4 standard errors."""
    from pil_bench.sensors import Sensors

    cfg = {"gyro": {"enabled": True, "bias": [0.002, -0.002, 0.001], "sigma": 0.005},
           "position": {"enabled": True, "distribution": "normal", "sigma": [0.02, 0.03, 0.01]},
           "velocity": {"enabled": True, "sigma": [0.05, 0.05, 0.1]}}
    sensors = Sensors(cfg, seed=4)
    state = [1.0, -2.0, -3.0] + [0.0] * 13
    n = 20000
    gyro, pos, vel = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        m = sensors.measure(state, (0.0, 0.0, 0.0), 9.81)
        gyro[k], pos[k], vel[k] = m.gyro, np.subtract(m.position, state[:3]), m.velocity
    for err, bias, sigma in ((gyro, cfg["gyro"]["bias"], [0.005] * 3),
                             (pos, [0.0] * 3, cfg["position"]["sigma"]),
                             (vel, [0.0] * 3, cfg["velocity"]["sigma"])):
        sigma = np.array(sigma)
        assert np.all(np.abs(err.mean(axis=0) - bias) < 4 * sigma / math.sqrt(n)), err.mean(0)
        # the std of a sample std is sigma / sqrt(2 n)
        assert np.all(np.abs(err.std(axis=0) - sigma) < 4 * sigma / math.sqrt(2 * n)), err.std(0)


def _position_errors(position: dict, n=20000, seed=5):
    from pil_bench.sensors import Sensors

    cfg = {"gyro": {"enabled": False, "bias": [0.0] * 3, "sigma": 0.0},
           "position": {"enabled": True, **position},
           "velocity": {"enabled": False, "sigma": [0.0] * 3}}
    sensors = Sensors(cfg, seed)
    s = plant.initial_state([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])
    return np.array([sensors.measure(s, (0.0, 0.0, 0.0), 9.81).position_error for _ in range(n)])


def test_eq85_as_printed_is_uniform_between_zero_and_p_e():
    """rand(.) as MATLAB's, on (0, 1): the error lies in [0, P_e) with mean P_e/2 and std
    P_e/sqrt(12) (within 4 standard errors), passes Kolmogorov-Smirnov, and is the normal
    reading's draw of the same stream through the normal CDF."""
    from scipy import stats

    p_e = np.array([0.02, 0.05, 0.01])
    uniform = _position_errors({"distribution": "uniform", "sigma": [0.0] * 3, "p_e": list(p_e)})
    n = uniform.shape[0]
    std = p_e / math.sqrt(12.0)
    assert np.all(uniform >= 0.0) and np.all(uniform < p_e)
    assert np.all(np.abs(uniform.mean(axis=0) - p_e / 2) < 4 * std / math.sqrt(n))
    # a uniform sample's variance has std sqrt(4/5) sigma^2 / sqrt(n): its std, half that / sigma
    assert np.all(np.abs(uniform.std(axis=0) - std) < 4 * std * math.sqrt(0.2 / n))
    for i in range(3):
        assert stats.kstest(uniform[:, i] / p_e[i], "uniform").pvalue > 1e-3
    sigma = [0.02, 0.01, 0.03]
    normal = _position_errors({"distribution": "normal", "sigma": sigma, "p_e": [0.0] * 3})
    assert np.allclose(uniform / p_e, stats.norm.cdf(normal / sigma), rtol=0, atol=1e-12)


def test_eq85_refuses_the_magnitude_its_distribution_does_not_read():
    with pytest.raises(ConfigError, match="sensors.position.sigma: is not read with "
                                          "distribution = 'uniform'"):
        load_scenario("scenario2", {"sensors.position.distribution": "uniform",
                                    "sensors.position.p_e": [0.02, 0.02, 0.02]})
    with pytest.raises(ConfigError, match="sensors.position.p_e: is not read with "
                                          "distribution = 'normal'"):
        load_scenario("scenario2", {"sensors.position.p_e": [0.02, 0.02, 0.02]})
    with pytest.raises(ConfigError, match="sensors.position.distribution: must be one of"):
        load_scenario("scenario2", {"sensors.position.distribution": "gauss"})
