"""The step loop: scenario -> reference, plant, disturbances, sensors -> link -> controller ->
motor commands -> plant, one row per step, until the end, a failure or Ctrl-C.

Order within step k (time t_k = k dt): the wind and disturbances at t_k; the sensors read the
state x_k; the step's messages go out; the controller's answer u_k comes back; the row is logged;
the plant integrates x_k -> x_{k+1} with u_k and the disturbances held over the period (ZOH).
"""

from __future__ import annotations

import math
import platform
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mavhil.contract import ARMED

from . import __version__, disturbances, plant
from .errors import BenchError, ConfigError, LinkError
from .link import REGISTRY, FirmwareSpec, loopback, make_link
from .link.cfirmware import FIRMWARES, IMPL, host_program
from .link.faults import Faults, FaultyLink
from .link.qemu import BUDGET_COLUMNS, budget_summary
from .metrics import COLUMNS as METRIC_COLUMNS
from .metrics import percentiles, percentiles_chunks, run_metrics, run_metrics_chunks
from .options import PACES
from .recorder import Recorder, iter_steps, make_run_dir, read_steps
from .rng import stream
from .scenario import Scenario
from .sensors import HOME, Sensors
from .session import HostSession
from .trajectory import from_config as trajectory_from_config
from .wind import DrydenWind


@dataclass
class RunOptions:
    link: str = "inproc"
    controller: str | None = None  # None: the scenario's
    param_set: str | None = None  # None: the scenario's choice, else the controller's default
    params: dict = field(default_factory=dict)
    pace: str = "lockstep"
    rate: float | None = None
    duration: float | None = None
    seed: int | None = None
    out: Path = Path("runs")
    external: bool = False
    device: str | None = None
    baud: int = 921600
    peer: str | None = None
    bind: str = "127.0.0.1"
    # lockstep: resend after this long without an answer; after `retries` resends (2.2 s of
    # silence by default) the controller is declared silent. The autopilot answers a resent step
    # from its cache, so a resend never changes the flight.
    answer_timeout: float = 0.2  # s
    retries: int = 10
    deadline: float = 0.5  # realtime: answer budget as a fraction of the control period
    max_misses: int = 25  # realtime: consecutive misses that trip the failsafe
    internals: bool = True
    handshake_timeout: float = 15.0  # s without a HEARTBEAT from the autopilot
    faults: dict = field(default_factory=dict)  # fault name -> value, over the scenario's [faults]
    signing_key: Path | None = None  # MAVLink 2 signing key file, given to pil-fw too
    firmware: str = "python"  # python (pil-fw), c (pil-fw in C), qemu (C on the Cortex-M4F)
    qemu_channel: str = "semihosting"  # --firmware qemu: semihosting or usart
    lean: bool = False  # a campaign's flight: no tlog, the rows left in steps.bin (Recorder)
    progress: Callable[[int, int], None] | None = None


@dataclass
class RunResult:
    run_dir: Path
    status: str  # completed | diverged | failed | interrupted | crashed
    reason: str
    metrics: dict
    timing: dict

    @property
    def ok(self) -> bool:
        return self.status == "completed"


def firmware_airframe(vehicle: dict) -> dict:
    """The nominal airframe the firmware is configured with: Table 1 and the rotor constants."""
    t1, rot = vehicle["table1"], vehicle["rotor"]
    return {"mass": t1["mass"], "arm": t1["arm"], "jxx": t1["jxx"], "jyy": t1["jyy"],
            "jzz": t1["jzz"], "g": t1["g"], "ct": rot["ct"], "cd": rot["cd"],
            "omega_max": rot["omega_max"]}


class World:
    """Everything on the host side of the link for one run: plant, reference, disturbances,
    sensors, each source with its own random stream."""

    def __init__(self, sc: Scenario, seed: int, dt: float, steps: int) -> None:
        d = sc.data
        unc = d["uncertainty"]
        on = unc["enabled"]
        self.params = plant.PlantParams.from_vehicle(
            sc.vehicle, mass_scale=unc["mass_scale"] if on else 1.0,
            inertia_scale=unc["inertia_scale"] if on else 1.0,
            unmodelled=d["unmodelled"]["enabled"],
            axis_scales=tuple(unc[f"{j}_scale"] if on else 1.0 for j in ("jxx", "jyy", "jzz")),
            ct_scale=unc["ct_scale"] if on else 1.0, cd_scale=unc["cd_scale"] if on else 1.0)
        self.method = d["plant"]["integrator"]
        self.substeps = d["plant"]["substeps"]
        self.state = plant.initial_state(d["initial"]["position"], d["initial"]["attitude_deg"])
        self.reference = ReferenceChunks(trajectory_from_config(d["trajectory"]), dt, steps)
        self.wind = DrydenWind.from_config(d["wind"], dt, stream(seed, "wind"))
        aero = d["aero_disturbance"]
        self.k_d = tuple(aero["k_d"]) if aero["enabled"] else None
        self.torque = disturbances.AttitudeTorque(d["attitude_disturbance"])
        self.sensors = Sensors(d["sensors"], seed)
        self.crash_speed = sc.vehicle["limits"]["crash_speed"]
        self.crash_tilt = math.radians(sc.vehicle["limits"]["crash_tilt_deg"])
        if self.state[plant.Z] >= 0.0 and plant.tilt(self.state) > self.crash_tilt:
            # on the ground past its crash tilt, the run would end at its first step
            raise ConfigError("initial.attitude_deg", (
                f"tilts the vehicle {math.degrees(plant.tilt(self.state)):.0f} deg on the ground, "
                f"past its vehicle's crash_tilt_deg ({math.degrees(self.crash_tilt):g}): start it "
                f"level or in the air"), str(sc.path))
        self.lost_distance = sc.vehicle["limits"]["lost_distance"]


class ReferenceChunks:
    """The reference at step k, sampled ``chunk`` steps at a time (the samples of the whole run
    would grow with the flight): t_k = k dt as one arange over the run would give it."""

    def __init__(self, trajectory, dt: float, steps: int, chunk: int = 4096) -> None:
        self.trajectory, self.dt, self.steps, self.chunk = trajectory, dt, steps, chunk
        self._from, self._to = 0, 0
        self._pos = self._vel = self._acc = self._yaw = self._yaw_rate = []

    def __call__(self, k: int) -> tuple[list, list, list, float, float]:
        """Position, velocity, acceleration (NED), yaw and yaw rate at step k."""
        if not self._from <= k < self._to:
            self._from = k - k % self.chunk
            self._to = min(self._from + self.chunk, self.steps)
            ref = self.trajectory.sample(np.arange(self._from, self._to) * self.dt)
            self._pos, self._vel = ref.pos.tolist(), ref.vel.tolist()
            self._acc, self._yaw = ref.acc.tolist(), ref.yaw.tolist()
            self._yaw_rate = ref.yaw_rate.tolist()
        i = k - self._from
        return self._pos[i], self._vel[i], self._acc[i], self._yaw[i], self._yaw_rate[i]


COLUMNS_STATE = ["x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r"]
COLUMNS = (
    ["t", "step"] + COLUMNS_STATE
    + ["meas_x", "meas_y", "meas_z", "meas_vx", "meas_vy", "meas_vz",
       "meas_phi", "meas_theta", "meas_psi", "gyro_p", "gyro_q", "gyro_r"]
    + ["ref_x", "ref_y", "ref_z", "ref_vx", "ref_vy", "ref_vz", "ref_ax", "ref_ay", "ref_az",
       "ref_yaw", "ref_yaw_rate"]
    + ["m0", "m1", "m2", "m3", "u_z", "u_phi", "u_theta", "u_psi",
       "cmd_u_z", "cmd_u_phi", "cmd_u_theta", "cmd_u_psi", "armed"]
    + ["wind_n", "wind_e", "wind_d", "d_x", "d_y", "d_z", "d_phi", "d_theta", "d_psi",
       "gyro_err_p", "gyro_err_q", "gyro_err_r", "pos_err_x", "pos_err_y", "pos_err_z"]
)
COLUMNS_TIMING = ["t_send", "t_recv", "rtt_ms", "late_ms", "retries", "missed"]
PERCENTILE_COLUMNS = ("rtt_ms", "late_ms")  # run.json's timing: p50, p99, max of each


def run(sc: Scenario, opt: RunOptions) -> RunResult:
    if opt.pace not in PACES:
        raise ConfigError("--pace", f"must be one of {', '.join(PACES)}, got {opt.pace!r}")
    rate = opt.rate or sc.rate
    dt = 1.0 / rate
    duration = opt.duration or sc.data["duration"]
    steps = int(round(duration * rate))
    if steps < 1:
        raise ConfigError("--duration", f"gives no step at {rate:g} Hz")
    seed = sc.data["seed"] if opt.seed is None else opt.seed
    controller = opt.controller or sc.data["controller"]
    param_set, file_params = opt.param_set, {}
    if loopback.is_param_set_file(param_set):  # a named set of its own: its base and values
        got = loopback.param_set_file(param_set)
        if opt.controller and got["controller"] != opt.controller:
            raise ConfigError("--param-set", f"{param_set} is a set of {got['controller']}, "
                                             f"not of {opt.controller}")
        controller, param_set, file_params = got["controller"], got["base"], got["params"]
    sc_set, sc_params = sc.controller_choice(controller)
    param_set = param_set or sc_set
    overrides = dict(sc_params) | file_params | dict(opt.params)
    loopback.check(controller, param_set, overrides)  # a typo is refused before anything starts
    airframe = firmware_airframe(sc.vehicle)
    faults = _faults(sc, opt)
    key = _signing_key(opt.signing_key)
    link_name = _link_name(opt)
    if not getattr(REGISTRY.get(link_name), "carries_bytes", True) and (faults.active or key):
        raise ConfigError("--link", f"{link_name} carries no bytes: link faults and signing "
                          f"need inproc, udp or serial")
    world = World(sc, seed, dt, steps)
    internals = [f"fcs_{n}" for n in loopback.internals(controller)] if opt.internals else []
    budget = list(BUDGET_COLUMNS) if link_name == "qemu" else []
    columns = COLUMNS + internals + budget + COLUMNS_TIMING
    run_dir = make_run_dir(opt.out, sc.name, controller, link_name)
    info = {
        "scenario": {"name": sc.name, "file": str(sc.path), "variant": sc.variant,
                     "overrides": sc.overrides, "resolved": sc.data},
        "vehicle": {"file": str(sc.vehicle_path), "resolved": sc.vehicle,
                    "plant": world.params.__dict__, "firmware_airframe": airframe},
        # the set and parameters flown are what the autopilot reports (``reported``), once shaken
        # hands; until then, and if it reports none, the set asked for
        "controller": {"name": controller, "param_set": param_set,
                       "overrides": dict(opt.params),  # --param: over the set and the scenario
                       "param_set_file": ({"file": str(opt.param_set), "params": file_params}
                                          if file_params or opt.param_set != param_set
                                          else None)},
        "firmware": {"impl": "external" if opt.external else IMPL[opt.firmware]},
        "link": {"transport": link_name, "external": opt.external, "pace": opt.pace,
                 "faults": faults.as_dict() if faults.active else None,
                 "signing": key is not None},
        "rate_hz": rate, "dt_s": dt, "duration_s": duration, "steps": steps, "seed": seed,
        "versions": _versions(),
        "command": sys.argv,
    }
    rec = Recorder(run_dir, columns, info, lean=opt.lean)
    spec = FirmwareSpec(airframe=airframe, airframe_file=run_dir / "firmware.toml",
                        controller=controller, rate=rate, param_set=param_set,
                        overrides=overrides, internals=opt.internals,
                        log_file=run_dir / "firmware.log",
                        signing_key=Path(opt.signing_key).resolve() if key else None)
    spec.airframe_file.write_text("[airframe]\n" + "".join(
        f"{k} = {v!r}\n" for k, v in airframe.items()))
    link = make_link(link_name, device=opt.device, baud=opt.baud, peer=opt.peer, bind=opt.bind,
                     qemu_channel=opt.qemu_channel)
    if faults.active:
        link = FaultyLink(link, faults, seed)
    session = link.session(rec, opt.answer_timeout, opt.retries, key)
    timing = {"misses": 0, "retries": 0}
    status, reason = "crashed", "unknown"
    t_wall0 = time.perf_counter()
    try:
        if opt.firmware == "c" and not opt.external:
            spec.program = host_program()
            info["firmware"]["executable"] = spec.program[0]
        link.open(None if opt.external else spec)
        info["firmware"].update(getattr(link, "firmware_info", dict)())
        info["link"]["endpoint"] = link.describe()
        session.handshake(HOME, opt.handshake_timeout)
        # the loopback autopilot was started with the overrides; an external one is given them
        reported = session.parameters(overrides if opt.external else None)
        info["controller"].update(_flown(reported, controller, param_set, rate))
        rec.note(controller=info["controller"])
        timing["loop_start"] = time.perf_counter()
        status, reason = _loop(world, session, rec, timing, opt, dt, steps, len(internals),
                               len(budget))
    except KeyboardInterrupt:
        status, reason = "interrupted", f"stopped by the user (Ctrl-C) after {rec.rows} steps"
    except BenchError as err:
        status, reason = "failed", f"{err} (after {rec.rows} steps)"
    except Exception as err:  # a bug: still leave the folder, say what happened
        status, reason = "crashed", f"{type(err).__name__}: {err} (after {rec.rows} steps)"
    finally:
        now = time.perf_counter()
        wall = now - t_wall0
        loop = now - timing.pop("loop_start", now)
        try:
            link.close()
        except Exception:
            pass
        unwritten = rec.end_steps()
        reason += f"; {unwritten}" if unwritten else ""
        metrics, summary = _summary(run_dir, rec.rows, whole=opt.lean)
        timing.update(_timing(summary, rec.rows, wall, loop, session))
        timing["autopilot"] = _autopilot_counts(link, spec.log_file)
        if budget and rec.rows:
            info["firmware"]["budget"] = budget_summary(read_steps(run_dir, budget), rate,
                                                        info["firmware"].get("size"))
        rec.finish(status, reason, metrics=metrics, timing=timing, firmware=info["firmware"])
    return RunResult(run_dir, status, reason, metrics, timing)


def _loop(world: World, session: HostSession, rec: Recorder, timing: dict, opt: RunOptions,
          dt: float, steps: int, n_internals: int, n_budget: int = 0) -> tuple[str, str]:
    p = world.params
    state = world.state
    cmd = [0.0, 0.0, 0.0, 0.0]
    cmd_wrench = [math.nan] * 4
    armed = 0.0
    encoder = session.encoder
    realtime = opt.pace == "realtime"
    budget = opt.deadline * dt
    consecutive = 0
    failsafe = ""
    t_start = time.perf_counter() + (0.05 if realtime else 0.0)
    nan_internals = [math.nan] * n_internals
    nan_budget = [math.nan] * n_budget
    progress = opt.progress
    for k in range(steps):
        t = k * dt
        time_usec = int(round(t * 1e6))
        # Disturbances at t_k, held over the step.
        if world.wind is not None:
            wind = world.wind.sample(t, -state[plant.Z])
        else:
            wind = (0.0, 0.0, 0.0)
        v = (state[plant.VX], state[plant.VY], state[plant.VZ])
        force = disturbances.aero_force(v, wind, world.k_d) if world.k_d else (0.0, 0.0, 0.0)
        torque = world.torque.at(t)
        dist = force + torque
        accel = plant.derivatives(_with_rotors(state, cmd, p), cmd, p, dist)[3:6]
        m = world.sensors.measure(state, accel, p.g)
        rp, rv, ra, ryaw, ryaw_rate = world.reference(k)
        frames = encoder.step(time_usec, m, rp, rv, ra, ryaw, ryaw_rate)
        late = 0.0
        missed = 0
        retries_before = session.retries_used
        if realtime:
            send_at = t_start + k * dt
            _sleep_until(send_at)
            late = time.perf_counter() - send_at
            t_send = session.send_step(frames)
            ans = session.wait_answer(time_usec, send_at + budget)
            if ans is None:
                missed = 1
                timing["misses"] += 1
                consecutive += 1
                if consecutive >= opt.max_misses:  # failsafe: this row, the last, shows idle
                    cmd, armed = [0.0, 0.0, 0.0, 0.0], 0.0
                    failsafe = (f"failsafe: {consecutive} consecutive deadline misses at "
                                f"t={t:.2f} s, motors to idle{session.heard()}")
                    timing["failsafe"] = {"t": t, "step": k, "consecutive_misses": consecutive}
            else:
                consecutive = 0
        else:
            ans, t_send = session.exchange_lockstep(time_usec, frames)
        if ans is not None:
            c = ans.controls
            cmd = [c[0], c[1], c[2], c[3]]
            cmd_wrench = [c[4], c[5], c[6], c[7]]
            armed = 1.0 if ans.mode & ARMED else 0.0
            t_recv = ans.t_recv
            vals = ans.internals[:n_internals]
            internals = vals + nan_internals[len(vals):]
            spent = ans.budget[:n_budget]
            internals += spent + nan_budget[len(spent):]
        else:
            t_recv = math.nan
            internals = nan_internals + nan_budget
        u = plant.rotor_wrench(_clip_speeds(cmd, p), p)[:4]
        rates = plant.body_rates(state)
        # Positions, velocities, accelerations, forces and position errors are logged with z
        # altitude up (the paper's convention); the wind keeps its NED name and sign (wind_d).
        mp, mv, pe, g = m.position, m.velocity, m.position_error, m.gyro
        row = [t, k, state[0], state[1], -state[2], state[3], state[4], -state[5],
               *state[6:9], *rates, mp[0], mp[1], -mp[2], mv[0], mv[1], -mv[2], *state[6:9], *g,
               rp[0], rp[1], -rp[2], rv[0], rv[1], -rv[2], ra[0], ra[1], -ra[2], ryaw, ryaw_rate,
               *cmd, *u, *cmd_wrench, armed, *wind, dist[0], dist[1], -dist[2], *dist[3:6],
               g[0] - m.gyro_true[0], g[1] - m.gyro_true[1], g[2] - m.gyro_true[2],
               pe[0], pe[1], -pe[2]] + internals \
            + [t_send - t_start, t_recv - t_start, (t_recv - t_send) * 1e3, late * 1e3,
               session.retries_used - retries_before, missed]
        rec.row(row)
        if failsafe:
            return "failed", failsafe
        if progress is not None and (k % 50 == 0 or k == steps - 1):
            progress(k + 1, steps)
        off = math.dist((state[plant.X], state[plant.Y], state[plant.Z]), rp)
        if off > world.lost_distance:
            return "diverged", (f"the vehicle lost its reference: {off:.0f} m from it at "
                                f"t={t:.2f} s (lost distance {world.lost_distance:g} m)")
        airborne, sink = state[plant.Z] < 0.0, state[plant.VZ]
        state = plant.step(state, cmd, p, dist, dt, world.method, world.substeps)
        if not _sane(state):
            return "diverged", f"the vehicle diverged at t={t + dt:.2f} s (state out of bounds)"
        if state[plant.Z] == 0.0:
            if airborne and sink > world.crash_speed:
                return "diverged", (f"the vehicle hit the ground at {sink:.1f} m/s at "
                                    f"t={t + dt:.2f} s (crash speed {world.crash_speed:g} m/s)")
            tilt = plant.tilt(state)
            if tilt > world.crash_tilt:
                return "diverged", (f"the vehicle is on the ground at {math.degrees(tilt):.0f} deg "
                                    f"of tilt at t={t + dt:.2f} s: its propellers strike it "
                                    f"(crash tilt {math.degrees(world.crash_tilt):g} deg)")
    return "completed", f"all {steps} steps flown"


def _with_rotors(state: list, cmd, p) -> list:
    if p.motor_tau > 0.0:
        return state
    s = list(state)
    s[12:16] = _clip_speeds(cmd, p)
    return s


def _clip_speeds(cmd, p) -> list:
    return [(0.0 if c < 0.0 else 1.0 if c > 1.0 else c) * p.omega_max for c in cmd]


def _sane(s: list) -> bool:
    for v in s:
        if not math.isfinite(v):
            return False
    return (abs(s[plant.X]) < 1e4 and abs(s[plant.Y]) < 1e4 and abs(s[plant.Z]) < 1e4
            and abs(s[plant.DPHI]) < 1e3 and abs(s[plant.DTHETA]) < 1e3
            and abs(s[plant.DPSI]) < 1e3)


def _sleep_until(when: float) -> None:
    while True:
        remaining = when - time.perf_counter()
        if remaining <= 0:
            return
        # sleep most of the way, then yield in short slices for a sub-millisecond edge
        time.sleep(remaining - 0.001 if remaining > 0.002 else 0)


def _summary(run_dir: Path, rows: int, whole: bool = False) -> tuple[dict, dict]:
    """The figures of merit and the round-trip and lateness percentiles, from the rows on disk
    read chunk by chunk, or (``whole``: a campaign's short flight) each column read once."""
    if not rows:
        return {}, {}
    if whole:
        cols = read_steps(run_dir, METRIC_COLUMNS + PERCENTILE_COLUMNS)
        return run_metrics(cols), {n: percentiles(cols[n]) for n in PERCENTILE_COLUMNS}

    def column(name):
        return lambda: (chunk[name] for chunk in iter_steps(run_dir, [name]))

    return (run_metrics_chunks(iter_steps(run_dir, METRIC_COLUMNS)),
            {name: percentiles_chunks(column(name), (50, 99)) for name in PERCENTILE_COLUMNS})


def _timing(percent: dict, steps: int, wall: float, loop: float, session: HostSession) -> dict:
    out = {"wall_s": wall, "loop_s": loop, "steps_flown": steps,
           "steps_per_s": steps / loop if loop > 0 else float("nan"),
           "retries": session.retries_used, "rejected_frames": session.rejected,
           "stale_answers": session.stale, "peer_heartbeats": session.peer_heartbeats,
           "rejected": session.rejections()}
    if isinstance(session.link, FaultyLink):
        out["faults"] = session.link.counts()
    out |= percent
    return out


def _autopilot_counts(link, log_file: Path) -> dict | None:
    """What the loopback autopilot refused, by reason: from the in-process endpoint, or from the
    summary line pil-fw writes to firmware.log when it stops (None for an external autopilot)."""
    ep = getattr(getattr(link, "inner", link), "endpoint", None)
    if ep is not None:
        return {"steps": ep.steps, "answered_again": ep.replayed, "stale": ep.stale,
                "rejected": dict(ep.rejected)}
    try:
        lines = log_file.read_text(errors="replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        m = re.match(r"pil-fw: (\d+) steps answered, (\d+) answered again, (\d+) stale dropped; "
                     r"rejected: (.*)$", line)
        if m:
            rejected = {}
            for item in m.group(4).split(", "):
                name, _, n = item.rpartition(" ")
                if name and n.isdigit():
                    rejected[name] = int(n)
            return {"steps": int(m.group(1)), "answered_again": int(m.group(2)),
                    "stale": int(m.group(3)), "rejected": rejected}
    return None


def _link_name(opt: RunOptions) -> str:
    """The transport: --firmware qemu flies over QEMU's; c needs one to a process of its own."""
    if opt.firmware not in FIRMWARES:
        raise ConfigError("--firmware", f"must be one of {', '.join(FIRMWARES)}, got "
                          f"{opt.firmware!r}")
    if opt.firmware == "qemu":
        if opt.link not in ("inproc", "qemu"):
            raise ConfigError("--firmware", f"qemu flies over QEMU's own channel (--qemu-channel "
                              f"semihosting or usart), not --link {opt.link}")
        return "qemu"
    if opt.link == "qemu":
        raise ConfigError("--link", "qemu runs the C firmware image: give --firmware qemu")
    if opt.firmware == "c" and opt.link in ("inproc", "direct") and not opt.external:
        raise ConfigError("--firmware", f"c runs as a process of its own: give --link udp or "
                          f"serial ({opt.link} hosts the Python autopilot)")
    return opt.link


def _flown(reported: dict | str, controller: str, param_set: str | None, rate: float) -> dict:
    """run.json's controller fields from what the autopilot reports it flies; a LinkError if
    that is not the controller, set or rate this run asked for."""
    if not isinstance(reported, dict):
        return {"reported": reported}
    said = reported["identity"] or {}
    flies = said.get("controller")
    if flies is None and reported["fcs_id"] is not None:
        names = loopback.controllers()
        flies = names[reported["fcs_id"]] if 0 <= reported["fcs_id"] < len(names) else "?"
    if flies is not None and flies != controller:
        raise LinkError(f"the autopilot reports it flies {flies}, not {controller} (give "
                        f"--controller {flies}, or start it with {controller})")
    flown_set = said.get("param_set")
    if param_set and flown_set and flown_set != param_set:
        raise LinkError(f"the autopilot reports it flies {controller}'s set {flown_set!r}, not "
                        f"{param_set!r} (start it with --param-set {param_set})")
    if reported["rate_hz"] is not None and not math.isclose(reported["rate_hz"], rate,
                                                             rel_tol=1e-6):
        raise LinkError(f"the autopilot reports a control rate of {reported['rate_hz']:g} Hz, "
                        f"not the run's {rate:g} Hz (start it with --rate {rate:g})")
    return {"param_set": flown_set or param_set, "reported": reported}


def _faults(sc: Scenario, opt: RunOptions) -> Faults:
    """The scenario's [faults], with the command line's values over them."""
    try:
        base = Faults.from_mapping(sc.data.get("faults", {}), "faults.")
    except ConfigError as err:
        raise err.in_file(str(sc.path)) from None
    for name, value in opt.faults.items():
        if value is not None:
            try:
                Faults.from_mapping({name: value})
            except ConfigError as err:
                raise ConfigError("--" + name.replace("_", "-"), err.reason) from None
    return base.merged(**opt.faults)


def _signing_key(path: Path | None) -> bytes | None:
    if path is None:
        return None
    from mavhil.signing import SigningKeyError, load_key

    try:
        return load_key(str(path))
    except SigningKeyError as err:
        raise ConfigError("--signing-key", str(err)) from None


def _versions() -> dict:
    from importlib.metadata import version

    import pymavlink

    return {"pil_bench": __version__, "firmware_stub": loopback.version(),
            "python": platform.python_version(), "numpy": np.__version__,
            "scipy": version("scipy"),  # without importing scipy, which a run may not need
            "pymavlink": getattr(pymavlink, "__version__", "unknown"),
            "platform": platform.platform()}


__all__ = ["RunOptions", "RunResult", "run", "LinkError"]
