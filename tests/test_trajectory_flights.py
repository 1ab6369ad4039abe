"""Every new trajectory kind and every example flown end to end in-process: the reference the
bench sent (steps.csv) is the kind's closed form, and the vehicle follows it; the refusal lines
for bad trajectory values, word for word."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pil_bench.bench import RunOptions, run
from pil_bench.errors import ConfigError
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
# Stated tracking of a nominal flight (no disturbance, no sensor error) once the take-off step
# is behind it (t > 6 s): RMS below 0.15 m on each axis.
RMS, T_SETTLED = 0.15, 6.0


def scenario_file(folder: Path, trajectory: str, name: str = "kind", duration: float = 14.0,
                   extra: str = "") -> Path:
    path = folder / f"{name}.toml"
    path.write_text(f'name = "{name}"\nduration = {duration}\nrate = 25.0\nseed = 1\n'
                    f'vehicle = "paper-quad"\n{extra}\n[trajectory]\n{trajectory}\n')
    return path


def fly(path: Path, controller: str, out: Path, **opts):
    result = run(load_scenario(str(path)), RunOptions(controller=controller, out=out, **opts))
    assert result.status == "completed", result.reason
    return read_steps(result.run_dir)


def sent(c) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The reference as logged: position, velocity, acceleration with z up, and yaw."""
    cols = lambda q: np.stack([c[f"ref_{q}{a}"] for a in "xyz"], axis=1)  # noqa: E731
    return cols(""), cols("v"), cols("a"), c["ref_yaw"]


def assert_tracks(c) -> None:
    settled = c["t"] > T_SETTLED
    for axis in "xyz":
        e = c[axis][settled] - c[f"ref_{axis}"][settled]
        assert np.sqrt(np.mean(e ** 2)) < RMS, axis


def test_hover_flown_by_fcs1(tmp_path):
    c = fly(scenario_file(tmp_path, 'kind = "hover"\nposition = [1.0, -1.0, 2.0]\n'
                                    'yaw_deg = 30.0'), "fcs1", tmp_path)
    pos, vel, acc, yaw = sent(c)
    assert np.array_equal(pos, np.tile([1.0, -1.0, 2.0], (len(c["t"]), 1)))
    assert not vel.any() and not acc.any() and np.allclose(yaw, math.radians(30.0))
    assert_tracks(c)
    assert np.abs(c["psi"][c["t"] > T_SETTLED] - math.radians(30.0)).max() < 0.05


def test_circle_flown_by_fcs4(tmp_path):
    # on the ground under the start point, facing along the track (south)
    start = '[initial]\nposition = [0.0, 2.0, 0.0]\nattitude_deg = [0.0, 0.0, 180.0]'
    c = fly(scenario_file(tmp_path, 'kind = "circle"\nradius = 2.0\nperiod = 16.0\n'
                                    'altitude = 2.0\nstart_deg = 90.0\nyaw_law = "tangent"',
                          extra=start), "fcs4", tmp_path)
    pos, vel, acc, yaw = sent(c)
    theta = math.pi / 2 + 2 * math.pi / 16.0 * c["t"]  # from east of the centre, clockwise
    assert pos[:, 0] == pytest.approx(2.0 * np.cos(theta)) and pos[:, 1] == pytest.approx(
        2.0 * np.sin(theta))
    assert np.all(pos[:, 2] == 2.0)
    assert np.abs(np.angle(np.exp(1j * (yaw - theta - math.pi / 2)))).max() < 1e-9
    assert np.array_equal(c["ref_yaw_rate"], np.full(len(c["t"]), 2 * math.pi / 16.0))
    assert_tracks(c)
    settled = c["t"] > T_SETTLED  # the nose follows the turning yaw, now that its rate is sent
    assert np.abs(np.angle(np.exp(1j * (c["psi"] - yaw)))[settled]).max() < 0.05


def test_helix_flown_by_fcs2(tmp_path):
    c = fly(scenario_file(tmp_path, 'kind = "helix"\ncentre = [1.0, 1.0]\nradius = 1.5\n'
                                     'speed = 0.8\naltitude = 1.0\nclimb_rate = 0.1\n'
                                     'direction = "counterclockwise"'), "fcs2", tmp_path)
    pos, vel, acc, _ = sent(c)
    assert pos[:, 2] == pytest.approx(1.0 + 0.1 * c["t"])
    assert vel[:, 2] == pytest.approx(np.full(len(c["t"]), 0.1))
    assert np.hypot(vel[:, 0], vel[:, 1]) == pytest.approx(np.full(len(c["t"]), 0.8))
    assert np.hypot(pos[:, 0] - 1.0, pos[:, 1] - 1.0) == pytest.approx(np.full(len(c["t"]), 1.5))
    assert_tracks(c)


def test_waypoints_flown_by_fcs3(tmp_path):
    c = fly(scenario_file(tmp_path, 'kind = "waypoints"\n'
                                     'points = [[0, 0, 0], [0, 0, 2], [2, 1, 2], [2, 3, 2.5]]\n'
                                     'times = [0, 3, 7, 11]'), "fcs3", tmp_path)
    pos, vel, acc, _ = sent(c)
    for t_pass, point in zip((3.0, 7.0, 11.0), ([0, 0, 2], [2, 1, 2], [2, 3, 2.5])):
        assert pos[np.argmin(np.abs(c["t"] - t_pass))] == pytest.approx(point, abs=1e-9)
    assert not vel[c["t"] > 11.0].any()  # held after the last point
    assert_tracks(c)


def test_setpoints_flown_by_fcs4(tmp_path):
    """A CSV of a circle of 1.5 m at 2 m, rows every 0.2 s, read back as the circle."""
    t_rows = np.round(np.arange(0.0, 14.01, 0.2), 6)
    w = 2 * math.pi / 14.0
    rows = "".join(f"{t!r},{1.5 * math.cos(w * t)!r},{1.5 * math.sin(w * t)!r},2.0\n"
                   for t in t_rows.tolist())
    (tmp_path / "circle.csv").write_text("t,x,y,z\n" + rows)
    c = fly(scenario_file(tmp_path, 'kind = "setpoints"\nfile = "circle.csv"\n'
                                     'ends = "not-a-knot"'), "fcs4", tmp_path)
    pos, vel, acc, _ = sent(c)
    t = c["t"]
    # quintic interpolation of rows 0.2 s apart: (0.2)^6 w^6 r ~ 1e-7 m; acceleration to 1e-4
    assert np.abs(pos[:, 0] - 1.5 * np.cos(w * t)).max() < 1e-6
    assert np.abs(vel[:, 1] - 1.5 * w * np.cos(w * t)).max() < 1e-5
    assert np.abs(acc[:, 0] + 1.5 * w * w * np.cos(w * t)).max() < 1e-4
    assert_tracks(c)


@pytest.mark.parametrize("example, controller, seconds", [
    ("circle.toml", None, 12.0), ("setpoints.toml", None, 12.0), ("setpoints.toml", "fcs2", 12.0)])
def test_examples_fly(tmp_path, example, controller, seconds):
    """The examples as shipped (wind and sensor errors on), shortened: they complete, and the
    stated nominal tracking holds within twice its bound."""
    sc = load_scenario(str(EXAMPLES / example))
    result = run(sc, RunOptions(controller=controller, duration=seconds, out=tmp_path))
    assert result.status == "completed", result.reason
    c = read_steps(result.run_dir)
    settled = c["t"] > T_SETTLED
    for axis in "xyz":
        assert np.sqrt(np.mean((c[axis] - c[f"ref_{axis}"])[settled] ** 2)) < 2 * RMS, axis


def test_example_vehicle_is_the_one_flown():
    sc = load_scenario(str(EXAMPLES / "circle.toml"))
    assert sc.vehicle_path == EXAMPLES / "vehicles" / "example-quad.toml"
    assert sc.vehicle["table1"]["mass"] == 1.2


CIRCLE = 'kind = "circle"\nradius = 2.0\nperiod = 16.0\naltitude = 2.0'


@pytest.mark.parametrize("trajectory, line", [
    ('kind = "spiral"', "trajectory.kind: must be one of bspline, figure_eight, hover, circle, "
                        "helix, waypoints, setpoints; got 'spiral'"),
    (CIRCLE.replace("radius = 2.0", "radius = 0"),
     "trajectory.radius: must be positive, got 0 (range > 0 and ≤ 1000 m)"),
    (CIRCLE + "\nspeed = 1.0", "trajectory.speed: cannot be given with period: give one of them"),
    (CIRCLE.replace("period = 16.0", ""), "trajectory.period: is required but missing (or give "
                                          "speed)"),
    (CIRCLE + '\ndirection = "left"', "trajectory.direction: must be one of clockwise, "
                                      "counterclockwise; got 'left'"),
    (CIRCLE + '\nyaw_law = "north"', "trajectory.yaw_law: must be one of fixed, tangent, centre; "
                                     "got 'north'"),
    (CIRCLE + "\nclimb_rate = 1.0", "trajectory.climb_rate: unknown key (known here: kind, "
                                    "centre, radius, period, speed, altitude, direction, "
                                    "start_deg, yaw_law, yaw_deg)"),
    (CIRCLE.replace('"circle"', '"helix"') + "\nclimb_rate = 20",
     "trajectory.climb_rate: must be at most 10, got 20 (range -10 to 10 m/s)"),
    ('kind = "hover"\nposition = [1, 2]', "trajectory.position: must have 3 elements, got 2"),
    ('kind = "hover"\nposition = [0, 0, 1]\nyaw_deg = 270',
     "trajectory.yaw_deg: must be at most 180, got 270 (range -180 to 180 deg)"),
    ('kind = "waypoints"\npoints = [[0, 0, 0], [0, 0, 1], [1, 0, 1]]\ntimes = [0, 2]',
     "trajectory.times: has 2 times for 3 points: give one time per point"),
    ('kind = "waypoints"\npoints = [[0, 0, 0], [0, 0, 1], [1, 0, 1]]\ntimes = [0, 2, 2]',
     "trajectory.times: must increase: times[2] = 2 is not after times[1] = 2"),
    ('kind = "waypoints"\npoints = [[0, 0, 0], [0, 0, 1], [1, 0, 1]]\ntimes = [0, -2, 4]',
     "trajectory.times[1]: must be at least 0, got -2 (range 0 to 86400 s)"),
    ('kind = "waypoints"\npoints = [[0, 0, 0], [0, 0, 1], [1, 0, 1]]\ntimes = [0, 2, 4]\n'
     'ends = "not-a-knot"', "trajectory.points: has 3 points; ends = 'not-a-knot' needs at "
                            "least 6"),
    ('kind = "waypoints"\npoints = [[0, 0, 0]]\ntimes = [0]',
     "trajectory.points: has 1 points; ends = 'rest' needs at least 2"),
    ('kind = "setpoints"\nfile = "path.csv"\nends = "clamped"',
     "trajectory.ends: must be one of rest, not-a-knot; got 'clamped'"),
])
def test_bad_trajectory_values_are_refused_in_one_line(tmp_path, trajectory, line):
    path = scenario_file(tmp_path, trajectory)
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert str(info.value) == f"{path}: {line}"


def test_pil_run_refuses_a_bad_csv_in_one_line_and_writes_nothing(tmp_path):
    (tmp_path / "path.csv").write_text("t,x,y,z\n0,0,0,0\n1,0,0,1\n2,0,0,1\n3,1,0,1\n"
                                       "4,1,1,1\n5,1,1,abc\n")
    path = scenario_file(tmp_path, 'kind = "setpoints"\nfile = "path.csv"')
    out = tmp_path / "runs"
    done = subprocess.run([sys.executable, "-m", "pil_bench.cli", str(path), "--quiet",
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr == (f"pil-run: {path}: trajectory.file: {(tmp_path / 'path.csv').resolve()}"
                           f", line 7, column z: 'abc' is not a number\n")
    assert not out.exists()


def test_pil_run_refuses_a_bad_radius_in_one_line(tmp_path):
    path = scenario_file(tmp_path, CIRCLE.replace("radius = 2.0", "radius = 0"))
    done = subprocess.run([sys.executable, "-m", "pil_bench.cli", str(path), "--quiet",
                           "--out", str(tmp_path / "runs")], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2
    assert done.stderr == (f"pil-run: {path}: trajectory.radius: must be positive, got 0 "
                           f"(range > 0 and ≤ 1000 m)\n")
