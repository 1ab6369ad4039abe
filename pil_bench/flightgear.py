"""FlightGear (``pil-run --flightgear HOST:PORT``): the vehicle in FlightGear's native-FDM protocol
(net_fdm.hxx, versions 24 and 25, packed by flightgear-python's structures), sent over UDP to a
FlightGear started with its own flight model off (docs/outputs.md has the launch line).

Packets go out at ``RATE_HZ`` of wall-clock time from a thread of their own, whatever the step
rate: in a lockstep run, which flies faster than real time, each packet is the newest step
(the steps between are skipped: FlightGear shows the flight fast-forwarded); at realtime pacing,
between two steps, the newest step is carried forward by its velocity and angular rates for
the time since it came (at most one step), so that FlightGear's picture moves smoothly at a step
rate below its frame rate. The step loop only hands the thread its row.
"""

from __future__ import annotations

import math
import socket
import threading
import time

from .errors import ConfigError
from .outputs import Flight, Output
from .sensors import ned_to_geodetic

RATE_HZ = 50.0  # packets a second of wall-clock time, within FlightGear's 30-60 Hz
FT = 0.3048  # m
KNOT = 1852.0 / 3600.0  # m/s
STATE = ("t", "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r",
         "wind_n", "wind_e", "wind_d", "m0", "m1", "m2", "m3", "armed")


def check_address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError("--flightgear", f"must be HOST:PORT of FlightGear's native-fdm input, "
                          f"got {text!r}")
    return host or "127.0.0.1", int(port)


def fdm_struct(version: int):
    if version == 25:
        from flightgear_python.fdm_v25 import fdm_struct as struct
    else:
        from flightgear_python.fdm_v24 import fdm_struct as struct
    return struct


def euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> tuple:
    """ZYX Euler angle rates from FRD body rates."""
    s, c = math.sin(phi), math.cos(phi)
    return (p + (q * s + r * c) * math.tan(theta), q * c - r * s, (q * s + r * c) / math.cos(theta))


def propagate(v: dict, dt: float) -> dict:
    """The state ``dt`` seconds on at its velocity and angular rates (rows give z, vz up)."""
    if dt <= 0.0:
        return v
    dphi, dtheta, dpsi = euler_rates(v["phi"], v["theta"], v["p"], v["q"], v["r"])
    out = dict(v)
    out.update(t=v["t"] + dt, x=v["x"] + v["vx"] * dt, y=v["y"] + v["vy"] * dt,
               z=v["z"] + v["vz"] * dt, phi=v["phi"] + dphi * dt,
               theta=v["theta"] + dtheta * dt, psi=v["psi"] + dpsi * dt)
    return out


def packet_fields(v: dict, home: tuple, omega_max: float, version: int) -> dict:
    """The net-FDM fields of one state; what a vehicle without wheels, tanks or surfaces leaves
    zero."""
    from flightgear_python.fdm_v24 import FG_MAX_ENGINES, FG_MAX_TANKS, FG_MAX_WHEELS

    lat, lon, alt = ned_to_geodetic(v["x"], v["y"], -v["z"], home)
    dphi, dtheta, dpsi = euler_rates(v["phi"], v["theta"], v["p"], v["q"], v["r"])
    vn, ve, vd = v["vx"], v["vy"], -v["vz"]
    air = math.dist((vn, ve, vd), (v["wind_n"], v["wind_e"], v["wind_d"]))
    running = "running" if v["armed"] > 0.5 else "off"
    rpm = [v[f"m{i}"] * omega_max * 60.0 / (2.0 * math.pi) for i in range(4)]
    zeros = [0.0] * FG_MAX_ENGINES
    fields = dict(
        _padding=b"\0" * 4, lon_rad=math.radians(lon), lat_rad=math.radians(lat), alt_m=alt,
        agl_m=v["z"], phi_rad=v["phi"], theta_rad=v["theta"], psi_rad=v["psi"], alpha_rad=0.0,
        beta_rad=0.0, phidot_rad_per_s=dphi, thetadot_rad_per_s=dtheta, psidot_rad_per_s=dpsi,
        vcas=air / KNOT, climb_rate_ft_per_s=v["vz"] / FT, v_north_ft_per_s=vn / FT,
        v_east_ft_per_s=ve / FT, v_down_ft_per_s=vd / FT, v_body_u=0.0, v_body_v=0.0,
        v_body_w=0.0, A_X_pilot_ft_per_s_per_s=0.0, A_Y_pilot_ft_per_s_per_s=0.0,
        A_Z_pilot_ft_per_s_per_s=0.0, stall_warning=0.0, slip_deg=0.0,
        num_engines=FG_MAX_ENGINES, eng_state=[running] * FG_MAX_ENGINES, rpm=rpm,
        fuel_flow_gal_per_hr=zeros, fuel_px_psi=zeros, egt_deg_F=zeros, cht_deg_F=zeros,
        mp_osi=zeros, tit=zeros, oil_temp_deg_F=zeros, oil_px_psi=zeros, num_tanks=0,
        fuel_quantity=[0.0] * FG_MAX_TANKS, num_wheels=0, wow=[0] * FG_MAX_WHEELS,
        gear_pos=[0.0] * FG_MAX_WHEELS, gear_steer=[0.0] * FG_MAX_WHEELS,
        gear_compression=[0.0] * FG_MAX_WHEELS, cur_time_s=int(time.time()), warp_s=0,
        visibility_m=20000.0, elevator=0.0, elevator_trim_tab=0.0, left_flap=0.0,
        right_flap=0.0, left_aileron=0.0, right_aileron=0.0, rudder=0.0, nose_wheel=0.0,
        speedbrake=0.0, spoilers=0.0)
    if version == 25:
        fields.update(tank_selected=[0] * FG_MAX_TANKS, capacity_m3=[0.0] * FG_MAX_TANKS,
                      unusable_m3=[0.0] * FG_MAX_TANKS, density_kgpm3=[0.0] * FG_MAX_TANKS,
                      level_m3=[0.0] * FG_MAX_TANKS)
    return fields


class FlightGearOutput(Output):
    name = "flightgear"

    def __init__(self, address: str, version: int = 24) -> None:
        self.address = check_address(address)
        self.version = version
        self.latest: tuple | None = None  # (perf_counter when it came, the row)
        self.packets = 0
        self.thread: threading.Thread | None = None
        self.stop = threading.Event()

    def start(self, flight: Flight) -> None:
        self.struct = fdm_struct(self.version)
        self.index = flight.index(*STATE)
        self.home = flight.home
        self.dt = flight.dt
        self.realtime = flight.pace == "realtime"
        rotor = flight.info.get("vehicle", {}).get("resolved", {}).get("rotor", {})
        self.omega_max = rotor.get("omega_max", 0.0)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.thread = threading.Thread(target=self._run, name="flightgear", daemon=True)
        self.thread.start()

    def step(self, row: list) -> None:
        self.latest = (time.perf_counter(), row)  # one assignment: the thread reads it whole

    def packet(self, now: float) -> bytes | None:
        latest = self.latest
        if latest is None:
            return None
        came, row = latest
        v = dict(zip(STATE, [row[i] for i in self.index]))
        if self.realtime:
            v = propagate(v, min(now - came, self.dt))
        return self.struct.build(packet_fields(v, self.home, self.omega_max, self.version))

    def _send(self, now: float) -> None:
        data = self.packet(now)
        if data is not None:
            try:
                self.sock.sendto(data, self.address)
            except OSError:  # FlightGear not listening (yet): the next packet tries again
                return
            self.packets += 1

    def _run(self) -> None:
        period = 1.0 / RATE_HZ
        due = time.perf_counter()
        while not self.stop.is_set():
            now = time.perf_counter()
            if now >= due:
                self._send(now)
                due = max(due + period, now)
            self.stop.wait(max(0.0, due - time.perf_counter()))

    def end(self, status: str, reason: str) -> None:
        self.stop.set()
        if self.thread is not None:
            self.thread.join(timeout=2.0)
        self.realtime = False  # the last step as it was, once more
        self._send(time.perf_counter())
        self.sock.close()

    def summary(self) -> dict:
        return {"address": f"{self.address[0]}:{self.address[1]}", "version": self.version,
                "packets": self.packets}
