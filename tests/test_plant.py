"""The plant against hand-computed cases: hover equilibrium, free fall, mixer round trip,
gyroscopic coupling sign, the ground."""

import math
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from firmware_stub.airframe import Airframe
from firmware_stub.mixer import Mixer
from pil_bench import plant
from pil_bench.bench import firmware_airframe
from pil_bench.scenario import load_scenario


@pytest.fixture(scope="module")
def vehicle():
    return load_scenario(str(Path(__file__).parents[1] / "scenarios" / "scenario2.toml")).vehicle


@pytest.fixture(scope="module")
def params(vehicle):
    return plant.PlantParams.from_vehicle(vehicle, unmodelled=False)


NO_DIST = (0.0,) * 6


def airborne(z=-10.0):
    s = [0.0] * plant.N_STATE
    s[plant.Z] = z
    return s


def test_hover_throttle_is_between_50_and_60_percent(vehicle, params):
    c = math.sqrt(params.mass * params.g / 4 / params.ct) / params.omega_max
    assert 0.50 <= c <= 0.60
    d = plant.derivatives(_rotors(airborne(), c, params), [c] * 4, params, NO_DIST)
    assert d[3:6] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    assert d[9:12] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)


def _rotors(s, c, p):
    s = list(s)
    s[12:16] = [c * p.omega_max] * 4
    return s


def test_hover_equilibrium_holds_over_time(params):
    c = math.sqrt(params.mass * params.g / 4 / params.ct) / params.omega_max
    s = airborne()
    for _ in range(250):
        s = plant.step(s, [c] * 4, params, NO_DIST, 0.04)
    assert s[plant.Z] == pytest.approx(-10.0, abs=1e-6)
    assert s[plant.VZ] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("method,substeps", [("euler", 1), ("rk4", 4)])
def test_free_fall(params, method, substeps):
    s = airborne(-100.0)
    dt, n = 0.04, 50
    for _ in range(n):
        s = plant.step(s, [0.0] * 4, params, NO_DIST, dt, method, substeps)
    t = n * dt
    # RK4 is exact on constant acceleration; explicit Euler lags by g t dt / 2.
    expected = -100.0 + 0.5 * params.g * t * t
    tol = 1e-9 if method == "rk4" else 0.5 * params.g * t * dt + 1e-9
    assert s[plant.Z] == pytest.approx(expected, abs=tol)
    assert s[plant.VZ] == pytest.approx(params.g * t, rel=1e-12)


def test_cannot_sink_below_ground(params):
    s = [0.0] * plant.N_STATE
    for _ in range(100):
        s = plant.step(s, [0.0] * 4, params, NO_DIST, 0.04)
    assert s[plant.Z] == 0.0 and s[plant.VZ] == 0.0
    # dropped from 1 m it lands and stays at z = 0
    s = airborne(-1.0)
    for _ in range(100):
        s = plant.step(s, [0.0] * 4, params, NO_DIST, 0.04)
        assert s[plant.Z] <= 0.0
    assert s[plant.Z] == 0.0


@pytest.mark.parametrize("method,substeps", [("euler", 1), ("rk4", 4)])
def test_the_ground_holds_a_touchdown_still(params, method, substeps):
    """Touching down drifting, spinning and tilted, with thrust short of the weight: held still,
    its velocity and body rates are zero (what GPS and gyro read), its attitude the one it
    touched down at."""
    c = 0.5 * math.sqrt(params.mass * params.g / 4 / params.ct) / params.omega_max
    s = _rotors(airborne(-0.01), c, params)
    s[plant.VX], s[plant.VY], s[plant.VZ] = 0.3, -0.2, 0.7
    s[plant.PHI], s[plant.THETA] = 0.03, -0.04
    s[plant.DPHI], s[plant.DTHETA], s[plant.DPSI] = 0.2, -0.1, 0.4
    landed = None
    for _ in range(50):
        s = plant.step(s, [c] * 4, params, NO_DIST, 0.004, method, substeps)
        if s[plant.Z] == 0.0 and landed is None:
            landed = s[plant.PHI], s[plant.THETA], s[plant.PSI]
            assert s[plant.VX:plant.VZ + 1] == [0.0, 0.0, 0.0]
            assert plant.body_rates(s) == (0.0, 0.0, 0.0)
    assert landed is not None
    assert (s[plant.PHI], s[plant.THETA], s[plant.PSI]) == landed
    assert s[plant.VX:plant.VZ + 1] == [0.0, 0.0, 0.0]
    assert plant.body_rates(s) == (0.0, 0.0, 0.0)


@settings(max_examples=200, deadline=None)
@given(u_z=st.floats(5.0, 40.0), u_phi=st.floats(-0.5, 0.5), u_theta=st.floats(-0.5, 0.5),
       u_psi=st.floats(-0.2, 0.2))
def test_mixer_round_trip(vehicle, params, u_z, u_phi, u_theta, u_psi):
    mixer = Mixer(Airframe.from_mapping(firmware_airframe(vehicle)))
    cmd = mixer.mix(u_z, u_phi, u_theta, u_psi, [0.0] * 4)
    omega = [c * params.omega_max for c in cmd]
    w = plant.rotor_wrench(omega, params)
    assert mixer.achieved == pytest.approx(list(w[:4]), rel=1e-9, abs=1e-9)
    if not mixer.saturated:
        assert w[:4] == pytest.approx((u_z, u_phi, u_theta, u_psi), rel=1e-9, abs=1e-9)
    assert all(0.0 <= c <= 1.0 for c in cmd)


def test_mixer_saturation_keeps_roll_and_sheds_yaw(vehicle, params):
    mixer = Mixer(Airframe.from_mapping(firmware_airframe(vehicle)))
    cmd = mixer.mix(20.0, 0.3, 0.0, 5.0, [0.0] * 4)  # far more yaw than the rotors can give
    assert mixer.saturated
    w = plant.rotor_wrench([c * params.omega_max for c in cmd], params)
    assert w[0] == pytest.approx(20.0, rel=1e-9)
    assert w[1] == pytest.approx(0.3, rel=1e-9)
    assert 0.0 < w[3] < 5.0


@given(u_z=st.floats(5.0, 40.0), u_phi=st.floats(-0.3, 0.3), u_theta=st.floats(-0.3, 0.3),
       u_psi=st.floats(-3.0, 3.0).filter(lambda v: abs(v) > 1e-3))
def test_mixer_gives_yaw_the_largest_share_that_fits(vehicle, params, u_z, u_phi, u_theta,
                                                      u_psi):
    """PX4's priorities: with thrust, roll and pitch inside the rotors' range, the yaw torque
    made is the largest share k of the one asked for with every rotor inside its range. k is
    found here by bisection on that condition, each candidate checked by the plant's rotor
    model (inside the range: the wrench made is the wrench asked for)."""
    mixer = Mixer(Airframe.from_mapping(firmware_airframe(vehicle)))

    def fits(k: float) -> bool:
        cmd = mixer.mix(u_z, u_phi, u_theta, k * u_psi, [0.0] * 4)
        w = plant.rotor_wrench([c * params.omega_max for c in cmd], params)
        return (w[3] == pytest.approx(k * u_psi, rel=1e-9, abs=1e-12)
                and w[0] == pytest.approx(u_z, rel=1e-9))

    assume(fits(0.0))  # thrust, roll and pitch alone fit
    lo, hi = 0.0, 1.0
    if fits(1.0):
        lo = 1.0
    else:
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    cmd = mixer.mix(u_z, u_phi, u_theta, u_psi, [0.0] * 4)
    w = plant.rotor_wrench([c * params.omega_max for c in cmd], params)
    assert w[3] / u_psi == pytest.approx(lo, abs=1e-6)
    assert w[:3] == pytest.approx((u_z, u_phi, u_theta), rel=1e-9, abs=1e-9)


def test_motor_signs_are_px4_quad_x(params):
    """Front-right (0) alone: roll left (negative), pitch up (positive), CCW spin yaws positive."""
    _, u_phi, u_theta, u_psi, wbar = plant.rotor_wrench([500.0, 0.0, 0.0, 0.0], params)
    assert u_phi < 0 and u_theta > 0 and u_psi > 0 and wbar < 0


def test_gyroscopic_coupling_sign(vehicle):
    """With net CW rotor speed (angular momentum along body +z, down) and a roll rate p, the
    gyroscopic moment -omega x H = (-q h, p h, 0) pitches the body by +p h / J_yy."""
    p = plant.PlantParams.from_vehicle(vehicle, unmodelled=True)
    p = plant.PlantParams(**{**p.__dict__, "c_phi": 0.0, "c_theta": 0.0, "c_psi": 0.0})
    s = airborne()
    s[12:16] = [0.0, 0.0, 400.0, 400.0]  # the CW pair only
    s[plant.DPHI] = 1.0
    d = plant.derivatives(s, [0.0, 0.0, 400 / p.omega_max, 400 / p.omega_max], p, NO_DIST)
    h = p.rotor_inertia * 800.0
    assert d[plant.DTHETA] == pytest.approx(h * 1.0 / p.jyy, rel=1e-12)
    s[plant.DPHI], s[plant.DTHETA] = 0.0, 1.0
    d = plant.derivatives(s, [0.0, 0.0, 400 / p.omega_max, 400 / p.omega_max], p, NO_DIST)
    u_phi = plant.rotor_wrench(s[12:16], p)[1]
    assert d[plant.DPHI] == pytest.approx((-h * 1.0 + u_phi) / p.jxx, rel=1e-12)


def test_uncertainty_scales_the_plant_not_the_firmware(vehicle):
    nominal = plant.PlantParams.from_vehicle(vehicle)
    perturbed = plant.PlantParams.from_vehicle(vehicle, mass_scale=1.3, inertia_scale=1.5)
    assert perturbed.mass == pytest.approx(1.3 * nominal.mass)
    assert perturbed.jxx == pytest.approx(1.5 * nominal.jxx)
    assert firmware_airframe(vehicle)["mass"] == vehicle["table1"]["mass"]
