"""The C core (firmware/core) held to its Python twin (firmware_stub), block by block.

Two builds of the same C source are run beside the Python on the same inputs:

* the diagnostic double build (firmware/core/fw_double.h: every float a double) must reproduce
  the Python bit for bit: the C follows firmware_stub operation for operation, so any porting
  error shows here with no tolerance to hide in;
* the firmware's float build must stay within what float32's rounding (u = 2^-24 = 6e-8) can
  explain, stated per block:
  - memoryless maps (scalar helpers, the Levant solver, the mixer, the estimator, eq. (80)):
    a closed-form bound, u times the map's condition (derived at each test);
  - blocks with state, run over long sequences (observers, differentiators, sliding surfaces,
    whole controllers): the condition is measured on the Python twin itself (``spread``), as
    the largest change of its outputs when float32's resolution is imposed on it: its inputs
    moved by +-u relative (three draws), and, in a fourth run, every float it keeps rounded to
    float32 after each step (what dominates in an integrator's running sum). The float build
    also rounds inside each step, a dozen operations per state, so it may differ by several
    times that (measured: up to 5.9 times, FCS3's yaw torque): the tolerance is
    10 spread + 16 u |output|max, the second term for outputs that no such change moves
    (integrals of sign()), where float32's representation alone shows.
The inputs given to both are float32-exact, as the MAVLink messages deliver them.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from c_core import AIRFRAME, U, f32, load, perturbed, smooth_signal
from hypothesis import example, given, settings
from hypothesis import strategies as st

from firmware import binding, gen_params
from firmware.twin import to_float32
from firmware_stub.attitude_reference import AngleReferenceFilter, thrust_and_attitude
from firmware_stub.differentiators import REDBTD, SMBF, solve_levant2
from firmware_stub.estimator import Estimator
from firmware_stub.fcs import lookup, names
from firmware_stub.fcs.fcs4 import BSITSMCAxis, CNTSMCAttitude, reaching_flow
from firmware_stub.mixer import Mixer
from firmware_stub.observers import FTO, FXESO
from firmware_stub.scalar import fal, fal_slope, spow, wrap_pi
from firmware_stub.signals import Setpoint, StateEstimate, Wrench

DT = 0.04  # s: the paper's 25 Hz
N = 1500  # steps: 60 s at 25 Hz


@pytest.fixture(scope="module")
def c32():
    return load("float")


@pytest.fixture(scope="module")
def c64():
    return load("double")


# ---------------------------------------------------------------- registry and parameters
def test_the_c_registry_is_firmware_stubs_with_the_same_parameter_sets(c32):
    """One source of truth: names, sets, values (as float32), default set and internal signals
    of every controller are the Python's, in the registry's sorted order (FW_FCS_ID)."""
    ffi, lib = c32
    assert [ffi.string(lib.fw_fcs_at(i).name).decode()
            for i in range(lib.fw_fcs_count())] == names()
    for i, name in enumerate(names()):
        py = lookup(name)
        entry = lib.fw_fcs_at(i)
        params = binding.strings(ffi, entry.param_names, entry.n_params)
        sets = binding.strings(ffi, entry.set_names, entry.n_sets)
        assert sorted(params) == sorted(py.parameter_sets[py.default_set])
        assert sets == list(py.parameter_sets)
        assert sets[entry.default_set] == py.default_set
        assert binding.strings(ffi, entry.internal_names, entry.n_internals) == list(py.internals)
        for k, set_name in enumerate(sets):
            row = [entry.set_values[k * entry.n_params + j] for j in range(entry.n_params)]
            assert row == [f32(py.parameter_sets[set_name][p]) for p in params], set_name
        assert all(len(p) <= 16 for p in params)  # MAVLink param_id


def test_the_generator_refuses_sets_that_cannot_be_one_table(monkeypatch):
    class Odd:
        parameter_sets = {"a": {"k1": 1.0, "k2": 2.0}, "b": {"k1": 1.0}}
        default_set = "a"
        internals = ("s",)

    monkeypatch.setattr(gen_params, "names", lambda: ["odd"])
    monkeypatch.setattr(gen_params, "lookup", lambda name: Odd)
    with pytest.raises(ValueError, match=r"odd: set 'b' and the default set 'a' differ in k2"):
        gen_params.controllers()
    Odd.parameter_sets = {"a": {"a_name_longer_than_16": 1.0}}
    with pytest.raises(ValueError, match="at most 16 characters"):
        gen_params.controllers()


# ---------------------------------------------------------------- the core's configuration
def _core(precision="float", **kw):
    args = dict(airframe=AIRFRAME, controller="fcs4", dt=DT)
    args.update(kw)
    return binding.Core(args.pop("airframe"), args.pop("controller"), args.pop("dt"),
                        precision=precision, **args)


@pytest.mark.parametrize("kwargs, reason", [
    ({"controller": "fcs9"}, "unknown controller 'fcs9'; known: fcs1, fcs2, fcs3, fcs4"),
    ({"param_set": "nope"}, "fcs4: unknown parameter set 'nope'; known: paper, readings, 25hz, "
                            "matched"),
    ({"overrides": {"k9": 1.0}}, "fcs4: unknown parameter 'k9'"),
    ({"dt": 0.0}, "fcs4: control period must be positive"),
    ({"airframe": AIRFRAME.__class__(**dict(AIRFRAME.as_dict(), jyy=-1.0))},
     "airframe.jyy must be a positive finite number"),
    ({"overrides": {"eso_disc": 3.0}}, "fcs4: eso_disc must be 0 (explicit), 1 "
                                       "(predictor-corrector), 2 (linearly implicit)"),
    ({"overrides": {"fto_disc": 0.5}}, "fcs4: fto_disc must be 0 (explicit) or 1"),
    ({"overrides": {"xi": 0.9}}, "fcs4: reaching law needs xi > 1 and 0 < eps < 1 (Lemma 4)"),
    ({"overrides": {"k1_y": 0.0}}, "fcs4: BSITSMC needs k1, k2 > 0 and alpha > 1/2 (Remark 17) "
                                   "(axis y)"),
    ({"overrides": {"tsm_fal_delta": 0.0}}, "fcs4: s2dot_exact = 1 needs tsm_fal_delta > 0"),
    ({"controller": "fcs2", "overrides": {"rp_beta": 2.5}},
     "fcs2: need 1 < beta < 2 and alpha > beta (channel 3)"),
    ({"controller": "fcs3", "overrides": {"yaw_c1": 0.0}},
     "fcs3: need c1 > 0 and lam, k1, k2 >= 0 (channel 5)"),
])
def test_the_core_refuses_a_bad_configuration_with_a_one_line_reason(c32, kwargs, reason):
    with pytest.raises(ValueError) as exc:
        _core(**kwargs)
    assert str(exc.value).startswith(reason)
    assert "\n" not in str(exc.value)


def test_python_refuses_what_the_core_refuses_where_firmware_stub_checks():
    """The shared checks say the same (the core only adds the switches' documented values)."""
    for ctrl, over in (("fcs2", {"rp_beta": 2.5}), ("fcs3", {"yaw_c1": 0.0}),
                       ("fcs4", {"xi": 0.9})):
        with pytest.raises(ValueError):
            lookup(ctrl)(AIRFRAME, DT, None, over)


def test_param_set_reinitialises_and_keeps_the_held_value_when_refused(c32):
    core = _core(param_set="paper")
    assert core.params["k1_phi"] == 10.0 and core.params["xi"] == 1.5
    assert core.set_param("k1_phi", 53.0) == 0
    assert core.params["k1_phi"] == 53.0
    assert core.set_param("xi", 0.5) == -2  # the reaching law refuses it: 1.5 is kept
    assert core.params["xi"] == 1.5
    assert core.set_param("no_such", 1.0) == -1


def test_the_core_stays_disarmed_until_origin_gps_attitude_and_target(c32):
    core = _core()
    assert not core.control() and list(core.motors) == [0.0] * 4
    core.origin(473977420, 85455940, 488000)
    core.gps(473977420, 85455940, 488000, 0, 0, 0)
    core.attitude((1.0, 0.0, 0.0, 0.0))
    assert not core.ready
    core.target((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0)
    assert core.ready and core.control()
    assert all(0.0 < m <= 1.0 for m in core.motors)
    assert len(core.internals()) == len(lookup("fcs4").internals)
    core.reset()
    assert not core.ready


def test_the_core_behind_firmware_stubs_endpoint_reports_and_sets_what_it_holds(c32):
    """binding.CoreEndpoint (in-process flights of the C core): the parameter protocol answers
    with the values the core holds, float32 of firmware_stub's set, and PARAM_SET reaches the
    core, which keeps the old value when its controller refuses the new one."""
    from pymavlink.dialects.v20 import common as mavlink

    from pil_bench.hil import HostEncoder

    ep = binding.CoreEndpoint(AIRFRAME, "fcs4", DT, "paper")
    enc = HostEncoder()

    def ask(msg):
        return [m for m in mavlink.MAVLink(None).parse_buffer(ep.receive(msg.pack(enc.mav)))
                or () if m.get_type() != "HEARTBEAT"]

    ep.receive(enc.heartbeat())
    hello, *values = ask(mavlink.MAVLink_param_request_list_message(1, 1))
    assert hello.text == "pil-fw fcs4 paper c-host"
    paper = lookup("fcs4").parameter_sets["paper"]
    got = {m.param_id: m.param_value for m in values}
    assert got == {**{k: f32(v) for k, v in paper.items()}, "FW_FCS_ID": 3.0, "FW_RATE_HZ": 25.0}
    (held,) = ask(mavlink.MAVLink_param_set_message(1, 1, b"k1_phi", 53.0, 9))
    assert held.param_value == 53.0 and ep.core.params["k1_phi"] == 53.0
    (kept,) = ask(mavlink.MAVLink_param_set_message(1, 1, b"xi", 0.5, 9))
    assert kept.param_value == 1.5 and ep.rejected == {"param_refused": 1}


# ---------------------------------------------------------------- scalar helpers
# 0 or 1e-6 .. 1e3 in magnitude, the signals' range: far below it a power underflows float32
# (a subnormal keeps fewer digits than u promises).
finite = st.floats(-1e3, 1e3, allow_nan=False, width=32).filter(
    lambda v: v == 0.0 or abs(v) >= 1e-6)
expo = st.floats(f32(0.05), 3.0, width=32)


# delta float32-exact as the core holds it: with 0.3 in double, x = float32(0.3) lay outside
# Python's zone and on the C's zone's edge (slope delta^(a-1) against a |x|^(a-1)), found so.
@settings(max_examples=300, deadline=None)
@given(x=finite, a=expo, delta=st.sampled_from([0.0, f32(0.02), f32(0.3)]))
@example(x=f32(0.3), a=0.5, delta=f32(0.3))
def test_signed_power_and_fal_within_their_condition(c32, c64, x, a, delta):
    """[x]^a in float32: powf (< 1 ulp) of an exact x with a rounded to float32, a(1 + d),
    |d| <= u, moves the result by the relative a u |ln|x||; fal's linear zone adds delta^(a-1)
    with (a-1) u |ln delta|. Tolerance (4 + a |ln|x|| + |a-1| |ln delta|) u relative."""
    (_, l32), (_, l64) = c32, c64
    lx = abs(math.log(abs(x))) if x else 0.0
    ld = abs(math.log(delta)) if delta else 0.0
    cases = [(spow, "fw_spow", (x, a)), (fal, "fw_fal", (x, a, delta))]
    if delta > 0.0:  # (fal' is unbounded at 0 without a zone; FCS4 refuses that combination)
        cases.append((fal_slope, "fw_fal_slope", (x, a, delta)))
    for py, name, args in cases:
        want = py(*args)
        assert getattr(l64, name)(*args) == want
        tol = (4.0 + a * lx + abs(a - 1.0) * ld) * U * abs(want)
        assert abs(getattr(l32, name)(*args) - want) <= tol, (name, args)


def test_signed_power_and_fal_at_zero_and_at_the_zone_edges(c32):
    _, lib = c32
    for a in (1.0 / 3.0, 2.0 / 3.0, 0.5, 1.2):
        assert lib.fw_spow(0.0, a) == 0.0 and lib.fw_spow(-0.0, a) == 0.0
        assert lib.fw_fal(0.0, a, 0.0) == 0.0 and lib.fw_fal(0.0, a, 0.02) == 0.0
        d = f32(0.02)
        for x in (d, -d):  # on the edge: the straight line, which meets the power there
            assert lib.fw_fal(x, a, d) == pytest.approx(fal(x, a, d), rel=8 * U)
            assert lib.fw_fal(x, a, d) == pytest.approx(math.copysign(d ** a, x), rel=8 * U)
        assert lib.fw_fal_slope(0.0, a, d) == pytest.approx(d ** (a - 1.0), rel=8 * U)
    assert [lib.fw_sign(v) for v in (-2.0, -0.0, 0.0, 3.0)] == [-1.0, 0.0, 0.0, 1.0]
    assert [lib.fw_clamp(v, -1.0, 2.0) for v in (-5.0, 0.5, 5.0)] == [-1.0, 0.5, 2.0]


@settings(max_examples=300, deadline=None)
@given(a=st.floats(-50.0, 50.0, width=32))
def test_wrap_pi_within_float32_of_the_angle(c32, c64, a):
    """a - 2 pi floor((a + pi)/2 pi): float32's pi and the product are off by ~u (|a| + 2 pi);
    at the edges (-pi, pi] the two builds may land a hair either side of pi, so angles are
    compared on the circle."""
    want = wrap_pi(a)
    assert c64[1].fw_wrap_pi(a) == want
    got = c32[1].fw_wrap_pi(a)
    assert -math.pi - 1e-6 < got <= math.pi + 1e-6
    assert abs(wrap_pi(got - want)) <= 8.0 * U * (abs(a) + 2.0 * math.pi)


@settings(max_examples=300, deadline=None)
@given(r=st.floats(-2.0, 2.0, allow_subnormal=False, width=32),
       a=st.floats(0.0, f32(0.2), width=32), b=st.floats(0.0, f32(0.02), width=32),
       c=st.floats(0.0, f32(2e-4), width=32))
def test_the_implicit_euler_solver_within_the_roots_condition(c32, c64, r, a, b, c):
    """The root y of y^3 + a y^2 + b y = |r| - c: float32 evaluates the residual to within
    ~6 u (|y|^3 + a y^2 + b |y| + |r| + c) (the cancellation |r| - c included); dividing by the
    cubic's slope 3 y^2 + 2 a |y| + b gives the root's error, plus 2 u |y| for its rounding.
    Python stops Newton at 1e-10, the float build at 1e-5 ((dy/y)^2 = 1e-10 left)."""
    want = solve_levant2(r, a, b, c)
    assert c64[1].fw_solve_levant2(r, a, b, c) == want
    y = abs(want)
    slope = 3.0 * y * y + 2.0 * a * y + b
    resid = 6.0 * U * (y ** 3 + a * y * y + b * y + abs(r) + c)
    tol = (resid / slope if slope > 0.0 else math.cbrt(resid)) + 2.0 * U * y
    assert abs(c32[1].fw_solve_levant2(r, a, b, c) - want) <= tol


# ---------------------------------------------------------------- blocks with state
def _trace(block, inputs, round_state=False) -> np.ndarray:
    step, read, state = block
    out = []
    for args in inputs:
        step(*args)
        if round_state:
            to_float32(state)
        out.append(read())
    return np.array(out, dtype=float)


def _perturb(inputs, seed):
    cols = list(zip(*inputs))
    return list(zip(*(perturbed(col, seed + 17 * i) for i, col in enumerate(cols))))


def spread(py_make, inputs, ref) -> np.ndarray:
    """How far float32's resolution moves the Python twin: its inputs moved by +-u (three
    draws), and its state rounded to float32 after every step; the largest change per output."""
    runs = [_trace(py_make(), _perturb(inputs, s)) for s in (1, 2, 3)]
    runs.append(_trace(py_make(), inputs, round_state=True))
    return np.max([np.abs(r - ref).max(axis=0) for r in runs], axis=0)


def check_block(py_make, c_make, inputs, c32, c64):
    """Python vs the double build (bit for bit) and vs the float build (10 spread + 16 u max)."""
    ref = _trace(py_make(), inputs)
    np.testing.assert_array_equal(_trace(c_make(*c64), inputs), ref)
    tol = 10.0 * spread(py_make, inputs, ref) + 16.0 * U * np.abs(ref).max(axis=0)
    dev = np.abs(_trace(c_make(*c32), inputs) - ref).max(axis=0)
    assert np.all(dev <= tol), (dev, tol)
    return dev, tol


def _fields(obj, names):
    return lambda: tuple(getattr(obj, n) for n in names)


def _c_block(ctype, init, step, names):
    def make(ffi, lib):
        b = ffi.new(ctype + " *")
        why = init(lib, b)  # NULL (or nothing) on success
        assert why is None or why == ffi.NULL
        return (lambda *a: step(lib, b, *a)), _fields(b, names), b
    return make


def _py_block(make, step, names):
    def build():
        b = make()
        return (lambda *a: step(b, *a)), _fields(b, names), b
    return build


RHO = (5.7, 11.0, 4.7)  # the 25hz set's x axis


def _blocks():
    """name -> (python block, C block, inputs): each discretisation every set selects."""
    out = {}
    for noise in (0.0, 0.002):  # a smooth desired angle, and one with the position noise's
        s = [(x,) for x in smooth_signal(N, DT, noise)]
        sa = [(x, f32(0.5 * math.cos(0.5 * k * DT))) for k, (x,) in enumerate(s)]
        for imp in (0, 1):
            out[f"REDBTD(19) implicit={imp} noise={noise}"] = (
                _py_block(lambda imp=imp: REDBTD(DT, 2.5, bool(imp)), REDBTD.update,
                          ("z0", "z1", "z2")),
                _c_block("fw_redbtd", lambda lib, b, imp=imp: lib.fw_redbtd_init(b, DT, 2.5, imp),
                         lambda lib, b, x: lib.fw_redbtd_update(b, x), ("z0", "z1", "z2")), s)
            out[f"SMBF(68) implicit={imp} noise={noise}"] = (
                _py_block(lambda imp=imp: SMBF(DT, 1.5, 1.2, 1.6, 2.5, bool(imp)), SMBF.update,
                          ("zm1", "z0", "z1")),
                _c_block("fw_smbf",
                         lambda lib, b, imp=imp: lib.fw_smbf_init(b, DT, 1.5, 1.2, 1.6, 2.5, imp),
                         lambda lib, b, x: lib.fw_smbf_update(b, x), ("zm1", "z0", "z1")), s)
            out[f"FTO(22) implicit={imp} noise={noise}"] = (
                _py_block(lambda imp=imp: FTO(DT, 20.0, 15.0, 2.0, 3.0, implicit=bool(imp)),
                          FTO.step, ("g0", "g1", "g2", "lam0", "accel")),
                _c_block("fw_fto", lambda lib, b, imp=imp: lib.fw_fto_init(
                    b, DT, 20.0, 15.0, 2.0, 3.0, 1e3, imp),
                    lambda lib, b, x, u: lib.fw_fto_step(b, x, u),
                    ("g0", "g1", "g2", "lam0", "accel")), sa)
        for cur in (0, 1, 2):
            for fd in (0.0, 0.02):
                out[f"FXESO(48) current={cur} fal_delta={fd} noise={noise}"] = (
                    _py_block(lambda cur=cur, fd=fd: FXESO(DT, RHO, 5.0, 0.74, 1.2, 5.0, 20.0,
                                                           delta=0.3, current=cur, fal_delta=fd),
                              FXESO.step, ("g1", "g2", "g3")),
                    _c_block("fw_fxeso", lambda lib, b, cur=cur, fd=fd: lib.fw_fxeso_init(
                        b, DT, RHO, 5.0, 0.74, 1.2, 5.0, 20.0, 2.0, 50.0, 50.0, 0.3, cur, fd),
                        lambda lib, b, x, u: lib.fw_fxeso_step(b, x, u), ("g1", "g2", "g3")), sa)
        out[f"angle reference filter noise={noise}"] = (
            _py_block(lambda: AngleReferenceFilter(12.0, DT), AngleReferenceFilter.update,
                      ("phi", "phi_rate", "phi_acc", "theta", "theta_rate", "theta_acc")),
            _c_block("fw_angle_ref", lambda lib, b: lib.fw_angle_ref_init(b, 12.0, DT),
                     lambda lib, b, x, y: lib.fw_angle_ref_update(b, x, y),
                     ("phi", "phi_rate", "phi_acc", "theta", "theta_rate", "theta_acc")),
            [(x, f32(-0.5 * x)) for (x,) in s])
    return out


BLOCKS = _blocks()


@pytest.mark.parametrize("name", list(BLOCKS))
def test_block_beside_its_python_twin(c32, c64, name):
    py, c, inputs = BLOCKS[name]
    check_block(py, c, inputs, c32, c64)


# ---------------------------------------------------------------- memoryless maps
def _real(ffi) -> str:
    """The C type of a real in this build: "float" or "double"."""
    return ffi.typeof("fw_wrench").fields[0][1].type.cname


@settings(max_examples=200, deadline=None)
@given(uz=st.floats(0.0, 80.0, width=32), roll=st.floats(-4.0, 4.0, width=32),
       pitch=st.floats(-4.0, 4.0, width=32), yaw=st.floats(-0.5, 0.5, width=32))
def test_mixer_saturation_within_float32(c32, c64, uz, roll, pitch, yaw):
    """Omega_i^2 = a +- r +- p + k s y sums terms of size |a| + |r| + |p| + |y| (and, clipped,
    Omega_max^2) with a few roundings each and float32 gains: its error E <= 8 u (|a| + |r| +
    |p| + |y| + Omega_max^2). A command sqrt(Omega^2)/Omega_max then moves by at most
    sqrt(E)/Omega_max (+2 u for sqrt and the product), an achieved row by its coefficient
    times 4 E (+4 u of itself). The yaw share k and the clips are continuous, so a branch taken
    differently near a threshold moves nothing more."""
    py = Mixer(AIRFRAME)
    want = py.mix(uz, roll, pitch, yaw, [0.0] * 4)
    for (ffi, lib), exact in ((c64, True), (c32, False)):
        m = ffi.new("fw_mixer *")
        af = ffi.new("fw_airframe *", AIRFRAME.as_dict())
        lib.fw_mixer_init(m, af)
        out = ffi.new(f"{_real(ffi)}[4]")
        lib.fw_mixer_mix(m, uz, roll, pitch, yaw, out)
        got, ach = list(out), list(m.achieved)
        if exact:
            assert got == want and ach == py.achieved and bool(m.saturated) == py.saturated
            continue
        a, r = uz / (4 * py.ct), roll / (4 * py.l_ct)
        p, y = pitch / (4 * py.l_ct), yaw / (4 * py.cd)
        e = 8.0 * U * (abs(a) + abs(r) + abs(p) + abs(y) + py.w2_max)
        assert all(abs(g - w) <= math.sqrt(e) * py.inv_omega_max + 2 * U
                   for g, w in zip(got, want))
        coef = (py.ct, py.l_ct, py.l_ct, py.cd)
        assert all(abs(g - w) <= k * 4 * e + 4 * U * abs(w)
                   for g, w, k in zip(ach, py.achieved, coef))


@settings(max_examples=200, deadline=None)
@given(fx=st.floats(-30.0, 30.0, width=32), fy=st.floats(-30.0, 30.0, width=32),
       fz=st.floats(-30.0, 30.0, width=32), psi=st.floats(-3.0, 3.0, width=32))
def test_eq80_thrust_and_attitude_within_float32(c32, c64, fx, fy, fz, psi):
    """(80) with its guards is well conditioned where it is used: the tilt is held <= 35 deg, so
    the arcsin's argument stays <= sin 35 = 0.57 (slope <= 1.22) and the arctan's denominator
    >= w_min. A dozen roundings: u_z within 16 u relative, the angles within 32 u rad."""
    tilt, m = math.radians(35.0), AIRFRAME.mass
    uz_max = 4.0 * AIRFRAME.rotor_thrust_max
    want = thrust_and_attitude(fx, fy, fz, psi, m, AIRFRAME.g, tilt, 2.0, uz_max, [0.0] * 3)
    for (ffi, lib), exact in ((c64, True), (c32, False)):
        out = ffi.new(f"{_real(ffi)}[3]")
        lib.fw_thrust_and_attitude(fx, fy, fz, psi, m, AIRFRAME.g, tilt, 2.0, uz_max, out)
        if exact:
            assert list(out) == want
            continue
        assert abs(out[0] - want[0]) <= 16 * U * want[0]
        assert abs(out[1] - want[1]) <= 32 * U and abs(out[2] - want[2]) <= 32 * U


@settings(max_examples=200, deadline=None)
@given(s=st.floats(-20.0, 20.0, width=32), dt=st.sampled_from([0.04, 0.02, 0.005]))
def test_reaching_flow_within_float32(c32, c64, s, dt):
    """(37)'s sampled flow chains three powers (exponents 1-eps, -(xi-1)^-1 = -2, ...) of |s|
    and a difference |s|^(1-eps) - (1-eps) mu h that cancels where the flow reaches 0, so its
    error is of float32's size of |s| itself: 64 u |s| absolute."""
    args = (s, 3.5, 1.5, 12.0, 0.001, dt)
    want = reaching_flow(*args)
    assert c64[1].fw_reaching_flow(*args) == want
    assert abs(c32[1].fw_reaching_flow(*args) - want) <= 64 * U * abs(s)
    assert abs(c32[1].fw_reaching_flow(*args)) <= abs(s)  # a contraction in float32 too


def _ned_origin():
    return 473977420, 85455940, 488000  # 1e-7 deg, 1e-7 deg, mm


def test_estimator_within_float32(c32, c64):
    """Positions: the integer difference from the origin is exact in float32 up to 186 km, times
    one float32 constant: 4 u relative (Python's own float64 error, ~1e-9 m from subtracting
    two 47-degree latitudes, is the double build's tolerance). Angles from the quaternion:
    atan2/asin of arguments with ~4 u absolute error, conditioned by 1/cos(theta) (|theta| <=
    1.2 rad here): 16 u / cos(theta) + 4 u pi. Euler rates: the angles' error through the
    1/cos^2(theta) of tan(theta), with |p| + |q| + |r| <= 9 rad/s."""
    rng = random.Random(5)
    lat0, lon0, alt0 = _ned_origin()
    for (ffi, lib), exact in ((c64, True), (c32, False)):
        e = ffi.new("fw_estimator *")
        lib.fw_estimator_reset(e)
        lib.fw_estimator_origin(e, lat0, lon0, alt0)
        py = Estimator()
        py.on_origin(lat0, lon0, alt0)
        for _ in range(400):
            gps = type("GPS", (), dict(lat=lat0 + rng.randint(-20000, 20000),
                                       lon=lon0 + rng.randint(-30000, 30000),
                                       alt=alt0 + rng.randint(-5000, 50000),
                                       vn=rng.randint(-900, 900), ve=rng.randint(-900, 900),
                                       vd=rng.randint(-300, 300)))
            phi, theta, psi = rng.uniform(-1, 1), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)
            q = [f32(v) for v in _quat(phi, theta, psi)]
            gyro = [f32(rng.uniform(-3, 3)) for _ in range(3)]
            py.on_gps(gps)
            py.on_attitude(type("Att", (), dict(attitude_quaternion=q)))
            py.on_sensor(type("Imu", (), dict(time_usec=0, xgyro=gyro[0], ygyro=gyro[1],
                                              zgyro=gyro[2])))
            lib.fw_estimator_gps(e, gps.lat, gps.lon, gps.alt, gps.vn, gps.ve, gps.vd)
            lib.fw_estimator_attitude(e, q)
            lib.fw_estimator_sensor(e, *gyro)
            w = py.est
            c = e.est
            cth = math.cos(w.theta)
            for f in ("x", "y", "z"):
                tol = 1e-8 if exact else 4 * U * abs(getattr(w, f)) + 1e-9
                assert abs(getattr(c, f) - getattr(w, f)) <= tol, f
            for f in ("vx", "vy", "vz", "p", "q", "r"):  # cm/s * 0.01: one rounding
                assert abs(getattr(c, f) - getattr(w, f)) <= 2 * U * abs(getattr(w, f)), f
            ang = 0.0 if exact else 16 * U / cth + 4 * U * math.pi
            for f in ("phi", "theta", "psi"):
                assert abs(getattr(c, f) - getattr(w, f)) <= ang, f
            rate = 0.0 if exact else (16 * U + ang) * 9.0 * (1.0 + 1.0 / cth ** 2)
            for f in ("phi_dot", "theta_dot", "psi_dot"):
                assert abs(getattr(c, f) - getattr(w, f)) <= rate, f


def _quat(phi, theta, psi):
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


# ---------------------------------------------------------------- FCS4's sliding surfaces
def _c_params(ffi, name, pset):
    """The parameter vector of a set in the C table's order."""
    entry = binding.table_entry(name, _real(ffi))
    values = lookup(name).parameter_sets[pset]
    order = binding.strings(ffi, entry.param_names, entry.n_params)
    return ffi.new(f"{_real(ffi)}[]", [values[p] for p in order])


def _attitude_inputs(n, noise, seed=7):
    """Measured angles and Euler rates near the references, the references' triple and the
    model input f + g u: smooth, plus the noise the attitude measurement carries."""
    rng = random.Random(seed)
    rows = []
    for k in range(n):
        t = k * DT
        ref = [0.1 * math.sin(0.5 * t), -0.08 * math.sin(0.4 * t), 0.3 * math.sin(0.1 * t),
               0.05 * math.cos(0.5 * t), -0.032 * math.cos(0.4 * t), 0.03 * math.cos(0.1 * t),
               -0.025 * math.sin(0.5 * t), 0.0128 * math.sin(0.4 * t), 0.0]
        ang = [ref[i] + 0.02 * math.sin(1.3 * t + i) + rng.gauss(0.0, noise) for i in range(3)]
        rate = [ref[3 + i] + 0.026 * math.cos(1.3 * t + i) + rng.gauss(0.0, 10 * noise)
                for i in range(3)]
        model = [0.5 * math.sin(0.9 * t + i) for i in range(3)]
        rows.append(tuple(f32(v) for v in (*ang, *rate, *ref, *model)))
    return rows


def _cntsmc_py(pset):
    def make():
        a = CNTSMCAttitude(AIRFRAME, DT, lookup("fcs4").parameter_sets[pset])
        est = StateEstimate()

        def step(*row):
            est.phi, est.theta, est.psi, est.phi_dot, est.theta_dot, est.psi_dot = row[:6]
            a.ref[:] = row[6:15]
            a.update(est, list(row[15:18]))
        return step, lambda: (*a.u, *a.s, *a.dhat, *a.ur), a
    return make


def _cntsmc_c(pset):
    def make(ffi, lib):
        a = ffi.new("fw_cntsmc *")
        af = ffi.new("fw_airframe *", AIRFRAME.as_dict())
        assert lib.fw_cntsmc_init(a, af, DT, _c_params(ffi, "fcs4", pset)) == ffi.NULL
        est = ffi.new("fw_estimate *")
        model = ffi.new(f"{_real(ffi)}[3]")

        def step(*row):
            est.phi, est.theta, est.psi, est.phi_dot, est.theta_dot, est.psi_dot = row[:6]
            a.ref[0:9] = row[6:15]
            model[0:3] = row[15:18]
            lib.fw_cntsmc_update(a, est, model)
        return step, lambda: (*a.u, *a.s, *a.dhat, *a.ur), a
    return make


def _position_inputs(n, noise, seed=8):
    """BSITSMC: position error e, velocity error, P_d'' and the FXESO's d^."""
    rng = random.Random(seed)
    rows = []
    for k in range(n):
        t = k * DT
        e = 0.05 * math.sin(0.3 * t) + 0.02 * math.sin(1.7 * t) + rng.gauss(0.0, noise)
        ev = 0.015 * math.cos(0.3 * t) + 0.034 * math.cos(1.7 * t) + rng.gauss(0.0, 5 * noise)
        rows.append(tuple(f32(v) for v in (e, ev, -0.1 * math.sin(0.2 * t),
                                            0.3 * math.sin(0.05 * t))))
    return rows


def _bsitsmc_py(pset, axis="x"):
    def make():
        p = lookup("fcs4").parameter_sets[pset]
        b = BSITSMCAxis(DT, p["k1_" + axis], p["k2_" + axis], p)
        out = [0.0]

        def step(*row):
            out[0] = b.update(*row)
        return step, lambda: (out[0], b.s1, b.s2, b.phi1, b.e1, b.smbf.z1), b
    return make


def _bsitsmc_c(pset, axis="x"):
    def make(ffi, lib):
        p = lookup("fcs4").parameter_sets[pset]
        b = ffi.new("fw_bsitsmc *")
        assert lib.fw_bsitsmc_init(b, DT, p["k1_" + axis], p["k2_" + axis],
                                   _c_params(ffi, "fcs4", pset)) == ffi.NULL
        out = [0.0]

        def step(*row):
            out[0] = lib.fw_bsitsmc_update(b, *row)
        return step, lambda: (out[0], b.s1, b.s2, b.phi1, b.e1, b.smbf.z1), b
    return make


@pytest.mark.parametrize("noise", [0.0, 0.001])
@pytest.mark.parametrize("pset", list(lookup("fcs4").parameter_sets))
def test_cntsmc_attitude_and_fto_beside_python(c32, c64, pset, noise):
    """(22), (26), (28), (32), (33) on three axes; each set selects its discretisations."""
    check_block(_cntsmc_py(pset), _cntsmc_c(pset), _attitude_inputs(N, noise), c32, c64)


@pytest.mark.parametrize("noise", [0.0, 0.002])
@pytest.mark.parametrize("pset", list(lookup("fcs4").parameter_sets))
def test_bsitsmc_axis_and_smbf_beside_python(c32, c64, pset, noise):
    """(54), (61), (64), (67)-(69), (72), (77) with the SMBF (68), x-axis gains."""
    check_block(_bsitsmc_py(pset), _bsitsmc_c(pset), _position_inputs(N, noise), c32, c64)


# ---------------------------------------------------------------- whole controllers
EST_FIELDS = [f for f in StateEstimate.__slots__ if f != "t"]
SP_FIELDS = [f for f in Setpoint.__slots__ if f != "t"]
N_FCS = 1000  # steps: 40 s at 25 Hz (the setpoint step comes at 30 s)


def _fcs_inputs(n, seed=11):
    """A hover at 3 m with the measurement noise of the scenarios, a slow circle, then at 30 s
    a 6 m step of the x setpoint and a yaw step: eq. (80)'s tilt limit, FCS1's velocity and
    rate limits and the integrator bounds all act."""
    rng = random.Random(seed)
    rows = []
    for k in range(n):
        t = k * DT
        step = 6.0 if t >= 30.0 else 0.0
        sp = {"x": 2.0 * math.sin(0.1 * t) + step, "y": 2.0 * math.cos(0.1 * t) - 2.0,
              "z": -3.0, "vx": 0.2 * math.cos(0.1 * t), "vy": -0.2 * math.sin(0.1 * t),
              "vz": 0.0, "ax": -0.02 * math.sin(0.1 * t), "ay": -0.02 * math.cos(0.1 * t),
              "az": 0.0, "yaw": 0.8 if t >= 30.0 else 0.0, "yaw_rate": 0.0}
        lag = 0.5 * math.exp(-(t - 30.0)) if t >= 30.0 else 0.0
        est = {"x": sp["x"] - step * (1.0 - min(1.0, (t - 30.0) / 4.0)) * (t >= 30.0)
               + 0.05 * math.sin(0.7 * t) + rng.gauss(0, 0.02),
               "y": sp["y"] + 0.05 * math.cos(0.6 * t) + rng.gauss(0, 0.02),
               "z": -3.0 + 0.03 * math.sin(0.9 * t) + rng.gauss(0, 0.02),
               "vx": sp["vx"] + rng.gauss(0, 0.05), "vy": sp["vy"] + rng.gauss(0, 0.05),
               "vz": rng.gauss(0, 0.05), "phi": 0.03 * math.sin(1.1 * t) + lag,
               "theta": -0.03 * math.cos(1.2 * t) - lag, "psi": 0.02 * math.sin(0.3 * t),
               "p": 0.033 * math.cos(1.1 * t) + rng.gauss(0, 0.01),
               "q": 0.036 * math.sin(1.2 * t) + rng.gauss(0, 0.01),
               "r": 0.006 * math.cos(0.3 * t) + rng.gauss(0, 0.01)}
        est["phi_dot"], est["theta_dot"], est["psi_dot"] = est["p"], est["q"], est["r"]
        rows.append(tuple(f32(est[f]) for f in EST_FIELDS) + tuple(f32(sp[f])
                                                                   for f in SP_FIELDS))
    return rows


def _fcs_py(cls, name, pset):
    """A controller (Python or C-backed) run as the endpoint runs it: update, the mixer (the
    Python one, on this controller's own wrench), allocated; outputs: wrench and internals."""
    def make():
        fcs = cls(AIRFRAME, DT, pset)
        mixer = Mixer(AIRFRAME)
        est, sp, out = StateEstimate(), Setpoint(), Wrench()
        motors = [0.0] * 4
        internals = [0.0] * len(fcs.internals)
        ne = len(EST_FIELDS)

        def step(*row):
            for f, v in zip(EST_FIELDS, row[:ne]):
                setattr(est, f, v)
            for f, v in zip(SP_FIELDS, row[ne:]):
                setattr(sp, f, v)
            fcs.update(est, sp, out)
            mixer.mix(out.u_z, out.u_phi, out.u_theta, out.u_psi, motors)
            fcs.allocated(mixer.achieved)

        def read():
            fcs.internal_values(internals)
            return (out.u_z, out.u_phi, out.u_theta, out.u_psi, *internals)
        return step, read, fcs
    return make


# Each controller's default set here; its other sets with the long flights (-m slow).
FCS_CASES = [pytest.param(n, s, marks=() if s == lookup(n).default_set else pytest.mark.slow)
             for n in names() for s in lookup(n).parameter_sets]


@pytest.mark.parametrize("name, pset", FCS_CASES)
def test_whole_controller_beside_python_over_a_long_sequence(c32, c64, name, pset):
    """update + allocated of every controller and set for 60 s of inputs with saturation:
    the wrench and every internal signal, the double build bit for bit, the float build within
    10 spread + 16 u max of the Python twin."""
    check_block(_fcs_py(lookup(name), name, pset),
                lambda ffi, lib: _fcs_py(binding.controller_class(name, _real(ffi)), name, pset)(),
                _fcs_inputs(N_FCS), c32, c64)


# ---------------------------------------------------------------- the build
def test_the_build_names_a_missing_compiler_and_reuses_its_cache(c32, monkeypatch, tmp_path):
    from firmware import build

    first = build.host_library()
    assert build.host_library() == first  # the same sources: the cached library
    monkeypatch.setenv("PIL_BENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    with pytest.raises(build.ToolchainMissing, match="gcc not found on PATH"):
        build.host_library()
    with pytest.raises(ValueError, match="precision must be one of float, double"):
        build.host_library("half")


def test_the_estimate_kind_rounds_what_the_controller_is_given_and_nothing_else():
    """firmware.twin.rounded_class(..., ESTIMATE): the controller flies the estimate rounded to
    float32 (numpy's rounding, applied here by hand, gives the same commands from the plain
    controller), and keeps its own state in float64."""
    from firmware.twin import ESTIMATE, rounded_class
    from firmware_stub.fcs import lookup
    from firmware_stub.signals import Setpoint, StateEstimate, Wrench

    def estimate(k: int, rounded: bool) -> StateEstimate:
        est = StateEstimate()
        for i, f in enumerate(est.__slots__):
            v = 0.1 * k + 0.3 * math.sin(1.7 * i + 0.05 * k)  # no float32 has these values
            setattr(est, f, float(np.float32(v)) if rounded else v)
        return est

    sp = Setpoint()
    sp.z = -1.0
    got, want = rounded_class("fcs1", ESTIMATE)(AIRFRAME, 0.04), lookup("fcs1")(AIRFRAME, 0.04)
    for k in range(50):
        a = got.update(estimate(k, False), sp, Wrench())
        b = want.update(estimate(k, True), sp, Wrench())
        assert (a.u_z, a.u_phi, a.u_theta, a.u_psi) == (b.u_z, b.u_phi, b.u_theta, b.u_psi)
    unrounded = lookup("fcs1")(AIRFRAME, 0.04)
    for k in range(50):
        c = unrounded.update(estimate(k, False), sp, Wrench())
    assert (c.u_z, c.u_phi) != (a.u_z, a.u_phi)  # the rounding is felt


def test_a_folder_built_twice_at_once_keeps_the_first_renamed_into_place(tmp_path):
    """Two flights of a fresh machine build the same cached folder (MAVLink's C headers,
    newlib's sources) at once; the one that renames second finds the folder there (a folder
    cannot replace a folder: ENOTEMPTY) and takes it, as the first one's build of the same key."""
    from firmware import build_platform

    def make(tmp):
        (tmp / "include").mkdir()
        (tmp / "include" / "mine.h").write_text("second\n")
        (tmp_path / "include").mkdir()  # the concurrent build wins the race meanwhile
        (tmp_path / "include" / "mine.h").write_text("first\n")
        return tmp / "include"

    got = build_platform._build_once(tmp_path, "include", make)
    assert got == tmp_path / "include"
    assert (got / "mine.h").read_text() == "first\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["include"]  # no temporary left

    def make_file_in_the_way(tmp):  # a file where the folder goes is no build of this key
        (tmp_path / "file").write_text("")
        (tmp / "file").mkdir()
        (tmp / "file" / "x").write_text("")
        return tmp / "file"

    with pytest.raises(OSError):
        build_platform._build_once(tmp_path, "file", make_file_in_the_way)
