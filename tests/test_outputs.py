"""The outputs of the step loop (docs/outputs.md): one that fails never ends the flight;
FlightGear's native-FDM stream, decoded with flightgear-python's own structures and checked
against the step rows; the live view of a realtime run, rendered by rich."""

from __future__ import annotations

import math
import socket
import statistics
import struct

import pytest
from flightgear_python.fdm_v24 import fdm_struct as fdm_v24
from flightgear_python.fdm_v25 import fdm_struct as fdm_v25
from pymavlink.mavextra import gps_offset
from rich.console import Console

from pil_bench.bench import RunOptions, run
from pil_bench.flightgear import FlightGearOutput, euler_rates, propagate
from pil_bench.live import LiveView
from pil_bench.outputs import Flight, Output
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario
from pil_bench.sensors import HOME

SC = load_scenario("scenario1")


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


class Breaks(Output):
    name = "breaks"

    def __init__(self):
        self.rows = 0

    def step(self, row):
        self.rows += 1
        if self.rows == 10:
            raise RuntimeError("display gone")


def test_an_output_that_fails_is_dropped_and_named_and_the_flight_flies_on(tmp_path):
    out = Breaks()
    r = run(SC, RunOptions(duration=2.0, out=tmp_path, outputs=[out]))
    assert r.status == "completed", r.reason
    assert out.rows == 10 and len(read_steps(r.run_dir, ["t"])["t"]) == 50
    assert r.outputs == {"failures": {"breaks": "RuntimeError: display gone"}}


@pytest.mark.parametrize("version, parser", [(24, fdm_v24), (25, fdm_v25)])
def test_flightgear_packets_are_the_steps_decimated_in_lockstep(tmp_path, version, parser):
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.settimeout(0.5)
    port = sink.getsockname()[1]
    r = run(SC, RunOptions(duration=10.0, out=tmp_path,
                           outputs=[FlightGearOutput(f"127.0.0.1:{port}", version)]))
    packets = []
    try:
        while True:
            packets.append(parser.parse(sink.recv(65536)))
    except TimeoutError:
        pass
    finally:
        sink.close()
    assert r.status == "completed", r.reason
    rows = read_steps(r.run_dir)
    assert 1 <= len(packets) < len(rows["t"])  # decimated: never a packet a step
    seen = []
    for p in packets:
        lat, lon = math.degrees(p.lat_rad), math.degrees(p.lon_rad)
        # the step it shows: the one nearest in position (pymavlink's map to latitude and
        # longitude) and in attitude
        def off(i, lat=lat, lon=lon, p=p):
            la, lo = gps_offset(HOME[0], HOME[1], rows["y"][i], rows["x"][i])
            return (((la - lat) * 1.1e5) ** 2 + ((lo - lon) * 7.5e4) ** 2
                    + (HOME[2] + rows["z"][i] - p.alt_m) ** 2 + (rows["phi"][i] - p.phi_rad) ** 2
                    + (rows["theta"][i] - p.theta_rad) ** 2 + (rows["psi"][i] - p.psi_rad) ** 2)

        k = min(range(len(rows["t"])), key=off)
        want = gps_offset(HOME[0], HOME[1], rows["y"][k], rows["x"][k])
        assert (lat, lon) == pytest.approx(want, abs=1e-8)  # 1 mm: flat earth, sphere
        assert p.alt_m == pytest.approx(HOME[2] + rows["z"][k], abs=1e-9)
        assert (p.phi_rad, p.theta_rad, p.psi_rad) == (
            _f32(rows["phi"][k]), _f32(rows["theta"][k]), _f32(rows["psi"][k]))
        assert p.v_north_ft_per_s == pytest.approx(rows["vx"][k] / 0.3048, rel=1e-6, abs=1e-6)
        seen.append(k)
    assert seen == sorted(seen) and seen[-1] == len(rows["t"]) - 1  # the last step, last


def test_euler_rates_and_propagation_by_hand():
    # level: the Euler rates are the body rates
    assert euler_rates(0.0, 0.0, 0.1, 0.2, 0.3) == pytest.approx((0.1, 0.2, 0.3))
    # rolled 90 deg, a pitch rate q turns into yaw: psi' = q sin(phi)/cos(theta)
    assert euler_rates(math.pi / 2, 0.0, 0.0, 0.2, 0.0) == pytest.approx((0.0, 0.0, 0.2),
                                                                          abs=1e-12)
    v = dict(t=1.0, x=1.0, y=2.0, z=3.0, vx=0.5, vy=-1.0, vz=2.0, phi=0.0, theta=0.0, psi=0.1,
             p=0.0, q=0.0, r=0.4)
    w = propagate(v, 0.02)
    assert (w["t"], w["x"], w["y"], w["z"], w["psi"]) == pytest.approx(
        (1.02, 1.01, 1.98, 3.04, 0.108))


def test_realtime_packets_carry_the_newest_step_forward_for_the_time_since_it_came():
    out = FlightGearOutput("127.0.0.1:9", 24)
    columns = ["t", "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r",
               "wind_n", "wind_e", "wind_d", "m0", "m1", "m2", "m3", "armed"]
    flight = Flight(columns, 25.0, 100, "realtime", HOME, "t", None, "not reported", None)
    out.struct, out.index, out.home = fdm_v24, list(range(len(columns))), HOME
    out.dt, out.realtime, out.omega_max = flight.dt, True, 1000.0
    row = [2.0, 10.0, 0.0, 5.0, 3.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
           0.0, 0.0, 0.0, 0.5, 0.5, 0.5, 0.5, 1.0]
    out.latest = (100.0, row)
    p = fdm_v24.parse(out.packet(100.01))  # 10 ms after the step: 3 cm north, 1 cm down
    assert math.degrees(p.lat_rad) == pytest.approx(gps_offset(HOME[0], HOME[1], 0.0,
                                                               10.03)[0], abs=1e-9)
    assert p.alt_m == pytest.approx(HOME[2] + 4.99, abs=1e-9)
    p = fdm_v24.parse(out.packet(101.0))  # never more than one step (40 ms) ahead
    assert p.alt_m == pytest.approx(HOME[2] + 4.96, abs=1e-9)
    assert list(p.rpm) == pytest.approx([500 * 60 / (2 * math.pi)] * 4, rel=1e-6)


def test_live_view_shows_position_attitude_commands_and_round_trips(tmp_path):
    console = Console(record=True, width=140, force_terminal=False)
    live = LiveView(console)
    r = run(SC, RunOptions(duration=2.0, pace="realtime", out=tmp_path, outputs=[live]))
    assert r.status == "completed", r.reason
    rows = read_steps(r.run_dir)
    f = live.figures()
    k = len(rows["t"]) - 1
    assert f["step"] == k + 1
    for a in "xyz":
        assert f["position"][a] == (rows[a][k], rows["ref_" + a][k])
    assert f["attitude"]["psi"][0] == pytest.approx(math.degrees(rows["psi"][k]))
    assert f["motors"] == [rows[m][k] for m in ("m0", "m1", "m2", "m3")]
    rtt = [v for v in rows["rtt_ms"] if v == v]
    q = statistics.quantiles(rtt, n=100, method="inclusive")  # a second implementation
    assert (f["rtt_p50_ms"], f["rtt_p99_ms"]) == pytest.approx((q[49], q[98]))
    assert f["misses"] == int(sum(rows["missed"]))
    console.print(live)
    text = console.export_text()
    assert f"{rows['x'][k]:8.3f}".strip() in text and "RTT p50" in text
