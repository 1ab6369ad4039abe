"""What every autopilot profile shares: the plan of a run (``Plan``), what a profile is given to
fly it (``Flight``), and the pieces of a step every loop needs: the rotor model's inputs, the
sanity bound of the state, waiting for a wall-clock instant."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .. import disturbances, plant
from ..outputs import Flight as Shown
from ..outputs import Outputs
from ..sensors import HOME

if TYPE_CHECKING:
    from ..bench import RunOptions, World
    from ..link import Link
    from ..recorder import Recorder
    from ..session import HostSession


@dataclass
class Plan:
    """What a profile makes of a scenario and the options, before anything starts."""

    autopilot: str  # the profile's name
    controller: str  # run.json's controller.name and the run folder's name
    param_set: str | None  # the set asked for (run.json)
    overrides: dict  # parameters over the set, for the loopback autopilot
    rate: float  # Hz: rows per second of the log (the control rate of our contract)
    dt: float  # s: the plant's step
    steps: int  # plant steps of the scenario
    rows: int  # rows the scenario's flight logs (run.json's "steps")
    columns: list  # the step file's columns
    n_internals: int = 0  # controller internals logged (DEBUG_FLOAT_ARRAY)
    n_budget: int = 0  # the firmware's instruction budget logged (fw_budget: --firmware qemu)
    # how the bench starts the loopback autopilot (pil-fw) for this profile
    firmware_controller: str = ""
    firmware_param_set: str | None = None
    firmware_rate: float = 0.0
    behave: str | None = None  # pil-fw --behave
    firmware_args: list = field(default_factory=list)  # further pil-fw options
    extra: dict = field(default_factory=dict)  # the profile's own settings
    # run.json's controller.param_set_file: the parameter-set file flown ({"file", "params"})
    param_set_file: dict | None = None


@dataclass
class Flight:
    """One run as a profile flies it; bench.run builds it and reads it back when the run ends."""

    world: World
    link: Link
    rec: Recorder
    opt: RunOptions
    info: dict
    plan: Plan
    signing_key: bytes | None = None
    signing_stamps: Any = None  # mavhil.signing.SigningStamps beside the key, with signing
    timing: dict = field(default_factory=lambda: {"misses": 0, "retries": 0})
    session: HostSession | None = None  # the profile's session on ``link``, once opened
    others: list[Any] = field(default_factory=list)  # further links the profile opened
    # what watches the flight (pil_bench/outputs.py): the profile starts them and hands them
    # each row it logs (outputs.step); bench.run ends them
    outputs: Outputs = field(default_factory=lambda: Outputs([]))

    def start_outputs(self, reported: dict | str, pace: str) -> None:
        """Tell the outputs what they show, once the autopilot has said what it flies (its
        parameters, or "not reported"); ``pace``: "lockstep" or "realtime", as the loop flies."""
        title = f"{self.info['scenario']['name']} {self.plan.controller} {self.opt.link}"
        self.outputs.start(Shown(self.plan.columns, self.plan.rate, self.plan.rows, pace, HOME,
                                 title, self.world.reference.sample, reported,
                                 self.rec.tlog, self.info))

    def close(self) -> None:
        for link in [self.link, *self.others]:
            try:
                link.close()
            except Exception:
                pass


def with_rotors(state: list, cmd, p) -> list:
    if p.motor_tau > 0.0:
        return state
    s = list(state)
    s[12:16] = clip_speeds(cmd, p)
    return s


def clip_speeds(cmd, p) -> list:
    return [(0.0 if c < 0.0 else 1.0 if c > 1.0 else c) * p.omega_max for c in cmd]


def sane(s: list) -> bool:
    if not all(map(math.isfinite, s)):
        return False
    return (abs(s[plant.X]) < 1e4 and abs(s[plant.Y]) < 1e4 and abs(s[plant.Z]) < 1e4
            and abs(s[plant.DPHI]) < 1e3 and abs(s[plant.DTHETA]) < 1e3
            and abs(s[plant.DPSI]) < 1e3)


def sleep_until(when: float) -> None:
    while True:
        remaining = when - time.perf_counter()
        if remaining <= 0:
            return
        # sleep most of the way, then yield in short slices for a sub-millisecond edge
        time.sleep(remaining - 0.001 if remaining > 0.002 else 0)


def sense(world: World, state: list, cmd, t: float) -> tuple:
    """(wind, dist, m): the wind and disturbances at t, held over the step, and what the sensors
    read of the state (its specific force with the rotors at ``cmd``)."""
    p = world.params
    if world.wind is not None:
        wind = world.wind.sample(t, -state[plant.Z])
    else:
        wind = (0.0, 0.0, 0.0)
    v = (state[plant.VX], state[plant.VY], state[plant.VZ])
    force = disturbances.aero_force(v, wind, world.k_d) if world.k_d else (0.0, 0.0, 0.0)
    torque = world.torque.at(t)
    dist = force + torque
    accel = plant.derivatives(with_rotors(state, cmd, p), cmd, p, dist)[3:6]
    return wind, dist, world.sensors.measure(state, accel, p.g)


def row_values(t: float, k: int, state: list, m, ref, cmd, cmd_wrench, armed: float, wind,
               dist, p) -> list:
    """A row's values up to the position error (bench.COLUMNS, in order). Positions,
    velocities, accelerations, forces and position errors are logged with z altitude up (the
    paper's convention); the wind keeps its NED name and sign (wind_d). ``m`` is what the
    sensors read of ``state`` (``sense``): its true gyro is the state's body rates."""
    rp, rv, ra, ryaw, ryaw_rate = ref
    u = plant.rotor_wrench(clip_speeds(cmd, p), p)[:4]
    rates = m.gyro_true  # plant.body_rates(state), as the sensors computed it
    mp, mv, pe, g = m.position, m.velocity, m.position_error, m.gyro
    return [t, k, state[0], state[1], -state[2], state[3], state[4], -state[5],
            *state[6:9], *rates, mp[0], mp[1], -mp[2], mv[0], mv[1], -mv[2], *state[6:9], *g,
            rp[0], rp[1], -rp[2], rv[0], rv[1], -rv[2], ra[0], ra[1], -ra[2], ryaw, ryaw_rate,
            *cmd, *u, *cmd_wrench, armed, *wind, dist[0], dist[1], -dist[2], *dist[3:6],
            g[0] - m.gyro_true[0], g[1] - m.gyro_true[1], g[2] - m.gyro_true[2],
            pe[0], pe[1], -pe[2]]


def advance(world: World, state: list, cmd, dist, dt: float, t: float,
            rp=None) -> tuple[list, str]:
    """The plant from t to t + dt with the command and disturbances held (ZOH), and why the
    vehicle had lost its reference ``rp`` (unless None), diverged or crashed in that step ("" if
    it did not)."""
    if rp is not None:
        off = math.dist((state[plant.X], state[plant.Y], state[plant.Z]), rp)
        if off > world.lost_distance:
            return state, (f"the vehicle lost its reference: {off:.0f} m from it at "
                           f"t={t:.2f} s (lost distance {world.lost_distance:g} m)")
    p = world.params
    airborne, sink = state[plant.Z] < 0.0, state[plant.VZ]
    state = plant.step(state, cmd, p, dist, dt, world.method, world.substeps)
    if not sane(state):
        return state, f"the vehicle diverged at t={t + dt:.2f} s (state out of bounds)"
    if state[plant.Z] == 0.0:
        if airborne and sink > world.crash_speed:
            return state, (f"the vehicle hit the ground at {sink:.1f} m/s at t={t + dt:.2f} s "
                           f"(crash speed {world.crash_speed:g} m/s)")
        tilt = plant.tilt(state)
        if tilt > world.crash_tilt:
            return state, (f"the vehicle is on the ground at {math.degrees(tilt):.0f} deg of "
                           f"tilt at t={t + dt:.2f} s: its propellers strike it (crash tilt "
                           f"{math.degrees(world.crash_tilt):g} deg)")
    return state, ""
