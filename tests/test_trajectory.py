"""Each trajectory kind against a closed form computed here: hover's zeros, the circle's and the
helix's derivatives by hand and by finite differences, the waypoint spline through its points
with its end conditions (the minimum-jerk polynomial, a quintic reproduced, the first-order
condition of minimum jerk), a setpoints CSV sampled from a known function reproduced within
the quintic interpolation error, and the CSV's refusals line by line."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial.legendre import leggauss
from scipy.interpolate import BSpline

from pil_bench.errors import ConfigError
from pil_bench.trajectory import check, from_config

T = np.linspace(0.0, 30.0, 3001)  # 10 ms apart


def build(table: dict, folder: Path = Path(".")):
    return from_config(check(table, folder))


def finite_difference(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.gradient(y, t, axis=0, edge_order=2)


def angle_error(a, b):
    return np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))


def test_hover_holds_its_point_at_rest_in_ned():
    ref = build({"kind": "hover", "position": [1.5, -2.0, 3.0], "yaw_deg": -45.0}).sample(T)
    assert np.array_equal(ref.pos, np.tile([1.5, -2.0, -3.0], (T.size, 1)))  # altitude -> down
    assert not ref.vel.any() and not ref.acc.any() and not ref.yaw_rate.any()
    assert np.allclose(ref.yaw, -math.pi / 4)


CIRCLE = {"kind": "circle", "centre": [1.0, 2.0], "radius": 3.0, "period": 12.0,
          "altitude": 2.5}


def test_circle_by_hand_at_the_quarter_turns():
    """r = 3 m, 12 s a turn: w = pi/6 rad/s, speed pi/2 m/s, centripetal 3 (pi/6)^2 m/s^2."""
    w, speed = math.pi / 6, math.pi / 2
    t = np.array([0.0, 3.0, 6.0])
    cw = build(CIRCLE | {"yaw_law": "tangent"}).sample(t)
    # from north of the centre, clockwise seen from above: east of it after a quarter, south
    assert cw.pos == pytest.approx(np.array([[4, 2, -2.5], [1, 5, -2.5], [-2, 2, -2.5]]))
    assert cw.vel[0] == pytest.approx([0.0, speed, 0.0])  # moving east at first
    assert cw.acc[0] == pytest.approx([-3 * w * w, 0.0, 0.0])  # towards the centre (south)
    assert cw.yaw == pytest.approx([math.pi / 2, math.pi, -math.pi / 2])  # east, south, west
    ccw = build(CIRCLE | {"direction": "counterclockwise", "yaw_law": "centre"}).sample(t)
    assert ccw.pos[1] == pytest.approx([1, -1, -2.5]) and ccw.vel[0] == pytest.approx(
        [0.0, -speed, 0.0])
    assert ccw.yaw == pytest.approx([math.pi, math.pi / 2, 0.0])  # the nose to the centre
    east = build(CIRCLE | {"start_deg": 90.0, "yaw_deg": 10.0}).sample(t)
    assert east.pos[0] == pytest.approx([1, 5, -2.5]) and east.yaw == pytest.approx(
        [math.radians(10.0)] * 3)
    by_speed = build({k: v for k, v in CIRCLE.items() if k != "period"} | {"speed": speed})
    assert by_speed.sample(T).pos == pytest.approx(build(CIRCLE).sample(T).pos)


@pytest.mark.parametrize("direction", ["clockwise", "counterclockwise"])
@pytest.mark.parametrize("law", ["tangent", "centre"])
def test_circle_derivatives_are_those_of_its_position(direction, law):
    ref = build(CIRCLE | {"direction": direction, "start_deg": -120.0, "yaw_law": law}).sample(T)
    w = 2 * math.pi / 12.0
    c = np.array([1.0, 2.0, 0.0])
    # central differences at 10 ms: error h^2/6 |P'''| = 1.7e-5 * 3 w^3, far below 1e-4
    assert ref.vel == pytest.approx(finite_difference(ref.pos, T), abs=1e-4)
    assert ref.acc == pytest.approx(finite_difference(ref.vel, T), abs=1e-4)
    assert np.linalg.norm(ref.vel, axis=1) == pytest.approx(np.full(T.size, 3 * w))
    assert ref.acc[:, :2] == pytest.approx(-w * w * (ref.pos - c)[:, :2])
    heading = np.arctan2(ref.vel[:, 1], ref.vel[:, 0])
    to_centre = np.arctan2(c[1] - ref.pos[:, 1], c[0] - ref.pos[:, 0])
    target = heading if law == "tangent" else to_centre
    assert np.abs(angle_error(ref.yaw, target)).max() < 1e-9
    assert np.all((ref.yaw > -math.pi) & (ref.yaw <= math.pi))  # the message's range
    sense = 1.0 if direction == "clockwise" else -1.0
    assert ref.yaw_rate == pytest.approx(np.full(T.size, sense * w))
    assert ref.yaw_rate == pytest.approx(finite_difference(np.unwrap(ref.yaw), T), abs=1e-6)
    assert not build(CIRCLE).sample(T).yaw_rate.any()  # a fixed nose


def test_helix_is_the_circle_climbing_at_its_rate():
    circle = build(CIRCLE).sample(T)
    helix = build(CIRCLE | {"kind": "helix", "climb_rate": -0.05}).sample(T)
    assert helix.pos[:, :2] == pytest.approx(circle.pos[:, :2])
    assert helix.vel[:, :2] == pytest.approx(circle.vel[:, :2])
    assert helix.pos[:, 2] == pytest.approx(-(2.5 - 0.05 * T))  # altitude 2.5 m - 5 cm/s
    assert helix.vel[:, 2] == pytest.approx(np.full(T.size, 0.05))  # down in NED
    assert not helix.acc[:, 2].any()
    assert helix.vel == pytest.approx(finite_difference(helix.pos, T), abs=1e-4)


POINTS = [[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [3.0, 1.0, 2.5], [4.0, 4.0, 2.0], [0.0, 3.0, 1.0]]
TIMES = [1.0, 4.0, 8.0, 13.0, 20.0]


def test_waypoints_pass_their_points_and_rest_at_both_ends():
    ref = build({"kind": "waypoints", "points": POINTS, "times": TIMES}).sample(np.array(TIMES))
    ned = np.array(POINTS) * [1, 1, -1]
    assert ref.pos == pytest.approx(ned, abs=1e-12)
    for end in (0, -1):
        assert ref.vel[end] == pytest.approx(np.zeros(3), abs=1e-12)
        assert ref.acc[end] == pytest.approx(np.zeros(3), abs=1e-12)
    before_after = build({"kind": "waypoints", "points": POINTS, "times": TIMES}).sample(
        np.array([0.0, 0.5, 25.0]))
    assert before_after.pos == pytest.approx(ned[[0, 0, -1]])  # held before and after, at rest
    assert not before_after.vel.any() and not before_after.acc.any()


def test_two_waypoints_at_rest_give_the_minimum_jerk_polynomial():
    """Flash and Hogan (1985): from rest to rest in T, the minimum-jerk path is
    p0 + (p1 - p0)(10 s^3 - 15 s^4 + 6 s^5), s = t / T."""
    p0, p1, dur = np.array([1.0, -2.0, 0.5]), np.array([4.0, 2.0, 3.0]), 6.0
    t = np.linspace(0.0, dur, 61)
    s = (t / dur)[:, None]
    d = (p1 - p0) * [1, 1, -1]
    ref = build({"kind": "waypoints", "points": [p0.tolist(), p1.tolist()],
                 "times": [0.0, dur]}).sample(t)
    assert ref.pos == pytest.approx(p0 * [1, 1, -1] + d * (10 * s**3 - 15 * s**4 + 6 * s**5))
    assert ref.vel == pytest.approx(d / dur * (30 * s**2 - 60 * s**3 + 30 * s**4), abs=1e-12)
    assert ref.acc == pytest.approx(d / dur**2 * (60 * s - 180 * s**2 + 120 * s**3), abs=1e-12)


def test_not_a_knot_waypoints_reproduce_a_quintic():
    """With no end conditions the quintic spline through samples of a quintic polynomial is that
    polynomial (the spline space contains it and the interpolant is unique)."""
    coef = np.array([[0.5, -1.0, 2.0], [0.3, 0.2, -0.1], [-0.05, 0.04, 0.02],
                     [0.004, -0.003, 0.001], [-2e-4, 1e-4, 5e-5], [3e-6, -2e-6, 1e-6]])
    q = np.polynomial.polynomial
    times = [0.0, 1.5, 4.0, 5.0, 8.5, 11.0, 15.0]
    pts = q.polyval(np.array(times), coef).T
    ref = build({"kind": "waypoints", "points": pts.tolist(), "times": times,
                 "ends": "not-a-knot"})
    t = np.linspace(0.0, 15.0, 301)
    r = ref.sample(t)
    up = [1, 1, -1]
    assert r.pos == pytest.approx(q.polyval(t, coef).T * up, abs=1e-9)
    assert r.vel == pytest.approx(q.polyval(t, q.polyder(coef)).T * up, abs=1e-9)
    assert r.acc == pytest.approx(q.polyval(t, q.polyder(coef, 2)).T * up, abs=1e-9)


def _jerk_inner(f: BSpline, g, knots: np.ndarray) -> float:
    """The integral of f''' g''' over the knot span, Gauss-Legendre per interval (exact for the
    polynomial pieces here)."""
    x, wts = leggauss(10)
    total = 0.0
    for a, b in zip(knots[:-1], knots[1:]):
        tt = 0.5 * (b - a) * x + 0.5 * (a + b)
        total += 0.5 * (b - a) * float(np.sum(wts * f(tt, 3) * g(tt, 3)))
    return total


@settings(max_examples=25, deadline=None)
@given(gaps=st.lists(st.floats(0.5, 3.0), min_size=3, max_size=5),
       values=st.lists(st.floats(-5.0, 5.0), min_size=6, max_size=6))
def test_rest_waypoints_are_the_minimum_jerk_interpolant(gaps, values):
    """The first-order condition of min integral (p''')^2 over paths through the points with
    velocity and acceleration zero at both ends: any admissible perturbation w (zero at every
    point, w' = w'' = 0 at the ends) is orthogonal, the integral of p''' w''' is 0, so p + e w
    has more jerk."""
    times = np.concatenate([[0.0], np.cumsum(gaps)])
    pts = [[v, 0.0, 0.0] for v in values[:len(times)]]
    spline = build({"kind": "waypoints", "points": pts, "times": times.tolist()}).spline
    x = lambda tt, nu=0: spline(tt, nu)[:, 0]  # noqa: E731
    w = np.polynomial.Polynomial.fromroots(
        [times[0]] * 3 + list(times[1:-1]) + [times[-1]] * 3)
    w = w / np.abs(w(np.linspace(times[0], times[-1], 200))).max()
    wv = lambda tt, nu=0: w.deriv(nu)(tt) if nu else w(tt)  # noqa: E731
    pp, ww = _jerk_inner(x, x, times), _jerk_inner(wv, wv, times)
    assert abs(_jerk_inner(x, wv, times)) <= 1e-6 * math.sqrt(pp * ww) + 1e-9
    for e in (-0.5, 0.5):
        moved = lambda tt, nu=0, e=e: x(tt, nu) + e * wv(tt, nu)  # noqa: E731
        assert _jerk_inner(moved, moved, times) >= pp


def write_csv(path: Path, header: str, rows) -> Path:
    path.write_text(header + "\n" + "".join(",".join(repr(float(v)) for v in r) + "\n"
                                          for r in rows))
    return path


def known(t):
    """A smooth motion and its derivatives (NED): x = 2 sin(t/2), y = 1.5 cos(0.3 t),
    altitude 2 + 0.1 t + 0.5 sin(0.7 t); yaw = 170 + 40 sin(0.2 t) deg, through 180."""
    pos = np.stack([2 * np.sin(0.5 * t), 1.5 * np.cos(0.3 * t),
                    -(2 + 0.1 * t + 0.5 * np.sin(0.7 * t))], axis=1)
    vel = np.stack([np.cos(0.5 * t), -0.45 * np.sin(0.3 * t),
                    -(0.1 + 0.35 * np.cos(0.7 * t))], axis=1)
    acc = np.stack([-0.5 * np.sin(0.5 * t), -0.135 * np.cos(0.3 * t),
                    0.245 * np.sin(0.7 * t)], axis=1)
    yaw_deg = 170 + 40 * np.sin(0.2 * t)
    return pos, vel, acc, yaw_deg


def test_setpoints_csv_reproduces_its_function_within_the_quintic_error(tmp_path):
    """Rows every 0.1 s for 20 s, the yaw written wrapped to [-180, 180). The error of quintic
    interpolation is of order h^6 |f^(6)| = 1e-6 * 0.03 = 3e-8 m, one power of h less per
    derivative: stated tolerances 1e-6 m, 1e-5 m/s, 1e-4 m/s^2 and 1e-6 rad."""
    rows_t = np.round(np.arange(0.0, 20.0 + 1e-9, 0.1), 10)
    pos, _, _, yaw_deg = known(rows_t)
    wrapped = (yaw_deg + 180.0) % 360.0 - 180.0
    csv = write_csv(tmp_path / "path.csv", "t,x,y,z,yaw_deg",
                    zip(rows_t, pos[:, 0], pos[:, 1], -pos[:, 2], wrapped))
    traj = build({"kind": "setpoints", "file": "path.csv", "ends": "not-a-knot"}, tmp_path)
    assert traj.file == csv.resolve()
    t = np.arange(0.05, 19.96, 0.1)  # between the rows
    ref = traj.sample(t)
    p, v, a, y = known(t)
    assert np.abs(ref.pos - p).max() < 1e-6
    assert np.abs(ref.vel - v).max() < 1e-5
    assert np.abs(ref.acc - a).max() < 1e-4
    assert np.abs(angle_error(ref.yaw, np.radians(y))).max() < 1e-6
    assert np.abs(ref.yaw_rate - np.radians(8.0 * np.cos(0.2 * t))).max() < 1e-5  # d/dt of y


def test_setpoints_at_rest_and_without_yaw(tmp_path):
    write_csv(tmp_path / "p.csv", "z,t,y,x", [(0.0, 0.0, 0.0, 0.0), (2.0, 3.0, 1.0, 1.0),
                                             (2.0, 6.0, 3.0, 2.0)])
    ref = build({"kind": "setpoints", "file": str(tmp_path / "p.csv")}).sample(
        np.array([0.0, 3.0, 6.0]))
    assert ref.pos == pytest.approx(np.array([[0, 0, 0], [1, 1, -2], [2, 3, -2]]), abs=1e-12)
    assert not ref.yaw.any() and not ref.yaw_rate.any()
    for end in (0, -1):
        assert ref.vel[end] == pytest.approx(np.zeros(3), abs=1e-12)
        assert ref.acc[end] == pytest.approx(np.zeros(3), abs=1e-12)


GOOD = "t,x,y,z\n0,0,0,0\n1,0,0,1\n2,1,0,1\n"


@pytest.mark.parametrize("text, ends, where_why", [
    ("t,x,y,z\n0,0,0,0\n1,0,0,1\n2,1,0,abc\n", "rest", ", line 4, column z: 'abc' is not a number"),
    ("t,x,y,z\n0,0,0,0\n1,0,nan,1\n", "rest", ", line 3, column y: 'nan' is not finite"),
    ("t,x,y,alt\n0,0,0,0\n", "rest",
     ", line 1: unknown column 'alt' (the columns are t, x, y, z and optionally yaw_deg)"),
    ("t,x,y\n0,0,0\n", "rest",
     ", line 1: no column 'z' (the header names t, x, y, z and optionally yaw_deg)"),
    ("t,x,y,z,x\n0,0,0,0,0\n", "rest", ", line 1: column 'x' given twice"),
    ("t,x,y,z\n0,0,0,0\n1,0,0\n", "rest", ", line 3: 3 fields, the header has 4"),
    ("t,x,y,z\n0,0,0,0\n1,0,0,1\n\n1,1,0,1\n", "rest",
     ", line 5, column t: 1 s is not after the row before's 1 s (times must increase)"),
    ("t,x,y,z\n-1,0,0,0\n1,0,0,1\n", "rest",
     ", line 2, column t: must be at least 0, got -1 (range 0 to 86400 s)"),
    ("t,x,y,z\n0,0,0,0\n", "rest", ": has 1 setpoints; ends = 'rest' needs at least 2"),
    (GOOD, "not-a-knot", ": has 3 setpoints; ends = 'not-a-knot' needs at least 6"),
    ("\n\n", "rest", ": is empty; it needs a header t,x,y,z (and optionally yaw_deg)"),
])
def test_a_bad_csv_is_refused_with_file_line_column_and_why(tmp_path, text, ends, where_why):
    csv = tmp_path / "bad.csv"
    csv.write_text(text)
    with pytest.raises(ConfigError) as info:
        build({"kind": "setpoints", "file": "bad.csv", "ends": ends}, tmp_path)
    assert str(info.value) == f"trajectory.file: {csv.resolve()}{where_why}"


def test_a_missing_csv_is_refused(tmp_path):
    with pytest.raises(ConfigError) as info:
        build({"kind": "setpoints", "file": "none.csv"}, tmp_path)
    assert str(info.value) == (f"trajectory.file: {(tmp_path / 'none.csv').resolve()}: cannot "
                               f"be read: No such file or directory")
