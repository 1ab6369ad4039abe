"""One run: scenario -> reference, plant, disturbances, sensors -> link -> controller -> motor
commands -> plant, one row per step, until the end, a failure or Ctrl-C. The step loop itself
belongs to the autopilot profile (pil_bench/autopilot/); this module builds the world, the run
folder and the link around it and says how the run ended."""

from __future__ import annotations

import functools
import math
import platform
import re
import shutil
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from mavhil import airframes

from . import __version__, autopilot, disturbances, plant
from .autopilot import Plan
from .errors import BenchError, ConfigError, LinkError, StorageError
from .link import REGISTRY, FirmwareSpec, loopback, make_link
from .link.cfirmware import FIRMWARES, IMPL, host_program
from .link.faults import Faults, FaultyLink
from .link.qemu import BUDGET_COLUMNS, budget_summary
from .metrics import COLUMNS as METRIC_COLUMNS
from .metrics import percentiles, percentiles_chunks, run_metrics, run_metrics_chunks
from .options import PACES
from .outputs import Outputs
from .recorder import (
    RESERVE_BYTES,
    Recorder,
    iter_steps,
    make_run_dir,
    read_steps,
    step_columns,
)
from .rng import stream
from .scenario import SCENARIO_SCHEMA, Scenario
from .schema import Field, check_field
from .sensors import Sensors
from .session import HostSession
from .stop import EX_IOERR, Cancelled, Terminated, signal_status, signals_stop_the_run
from .trajectory import cache as reference_cache
from .trajectory import from_config as trajectory_from_config
from .vehicle import TlogStream
from .versions import scipy_version
from .wind import DrydenWind

NOTHING_FLOWN = "nothing flown"  # a run's reason starts so when it ended before its first step


@dataclass
class RunOptions:
    link: str = "inproc"
    autopilot: str = "pil"  # the profile of pil_bench/autopilot/: who is on the other end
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
    # realtime: the failsafe trips too when this fraction of the answers of the last
    # ``miss_window`` seconds missed their deadline (a late or flooded link that still lets a
    # few through)
    max_miss_rate: float = 0.5
    miss_window: float = 1.0  # s
    internals: bool = True
    tlog: bool = True  # keep mavlink.tlog, both directions, in the run folder
    handshake_timeout: float = 15.0  # s without a HEARTBEAT from the autopilot
    faults: dict = field(default_factory=dict)  # fault name -> value, over the scenario's [faults]
    # --autopilot px4 (pil_bench/autopilot/px4.py): the plant step, the rows, how a flight ends,
    # the wire budget, PX4 SITL's API link, how long PX4's estimator may take
    plant_rate: float | None = None  # Hz, None: PX4's simulator IMU rate (250 Hz)
    log_rows: str = "decimated"  # "decimated" (the scenario's rate) or "every-step"
    px4_end: str = "land"  # land (AUTO.LAND until PX4 disarms), disarm (forced) or none
    thin: bool = False  # over the serial budget: thin HIL_STATE_QUATERNION and HIL_GPS
    api_bind: str = "127.0.0.1:14540"  # where PX4 SITL's API link sends
    api_peer: str = "127.0.0.1:14580"  # where it listens
    ready_timeout: float = 60.0  # s of simulated time for PX4's first LOCAL_POSITION_NED
    emulation_gps_check: float | None = None  # s, the PX4 emulation's GPS check (None: 10 s)
    signing_key: Path | None = None  # MAVLink 2 signing key file, given to pil-fw too
    firmware: str = "python"  # python (pil-fw), c (pil-fw in C), qemu (C on the Cortex-M4F)
    qemu_channel: str = "semihosting"  # --firmware qemu: semihosting or usart
    lean: bool = False  # a campaign's flight: no tlog, the rows left in steps.bin (Recorder)
    progress: Callable[[int, int], None] | None = None
    notify: Callable[[str], None] | None = None  # a line for the user: what the run waits for
    outputs: list = field(default_factory=list)  # pil_bench.outputs.Output: --gcs, --flightgear


# The range of every number a run is given besides its scenario (RunOptions' fields, pil-run's
# options of the same names); --rate, --duration and --seed take the scenario's own ranges.
OPTION_FIELDS = {
    "rate": SCENARIO_SCHEMA["rate"],
    "duration": SCENARIO_SCHEMA["duration"],
    "seed": SCENARIO_SCHEMA["seed"],
    "answer_timeout": Field("float", positive=True, maximum=60.0, unit="s"),
    "retries": Field("int", minimum=0, maximum=10_000),
    "deadline": Field("float", positive=True, maximum=1.0, unit="1"),
    "max_misses": Field("int", minimum=1, maximum=1_000_000),
    "max_miss_rate": Field("float", positive=True, maximum=1.0, unit="1"),
    "miss_window": Field("float", positive=True, maximum=3600.0, unit="s"),
    "baud": Field("int", minimum=1, maximum=20_000_000, unit="baud"),
    "handshake_timeout": Field("float", positive=True, maximum=3600.0, unit="s"),
    # --autopilot px4 (the plant rate's multiple of the scenario's rate: autopilot/px4.py)
    "plant_rate": Field("float", minimum=1.0, maximum=2000.0, unit="Hz"),
    "ready_timeout": Field("float", positive=True, maximum=3600.0, unit="s"),
    "emulation_gps_check": Field("float", minimum=0.0, maximum=600.0, unit="s"),
}


def check_options(opt) -> None:
    """Refuse a number of ``opt`` (RunOptions, or pil-run's parsed arguments) out of its range,
    as its command-line option (ConfigError "--answer-timeout: ...")."""
    for name, f in OPTION_FIELDS.items():
        value = getattr(opt, name, None)
        if value is not None:
            check_field("--" + name.replace("_", "-"), value, f)


@dataclass
class RunResult:
    run_dir: Path
    status: str  # completed | diverged | failed | interrupted | crashed
    reason: str
    metrics: dict
    timing: dict
    outputs: dict = field(default_factory=dict)  # what run.json says of each output
    exit_status: int = 1  # what pil-run exits with (pil_bench.stop)
    unrecorded: str | None = None  # what run.json could not hold (a full disk), or None
    record: dict = field(default_factory=dict)  # what run.json was written from, whole

    @property
    def ok(self) -> bool:
        return self.status == "completed"


def firmware_airframe(vehicle: dict) -> dict:
    """The nominal airframe the firmware is configured with: Table 1 and the rotor constants."""
    return airframes.from_vehicle(vehicle)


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
        self.reference = ReferenceChunks(d["trajectory"], dt, steps)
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
    would grow with the flight): t_k = k dt as one arange over the run would give it. 256 steps
    cost ~0.3 ms, within a realtime step's slack at 250 Hz; 4096 at once cost 4-6 ms, a
    deadline missed each time (docs/notebooks/2026-12-17-realtime-stalls.md), at the same cost
    per step. A flight of at most trajectory.cache.MAX_STEPS steps reads the samples a run
    before kept (the trajectory is then never built: scipy is not imported), or samples them,
    chunk by chunk, from the last whole chunk kept on, before its first step, and keeps them for
    the next run."""

    def __init__(self, cfg: dict, dt: float, steps: int, chunk: int = 256) -> None:
        self.cfg, self.dt, self.steps, self.chunk = cfg, dt, steps, chunk
        self._trajectory = None
        self._from, self._to = 0, 0
        self._pos = self._vel = self._acc = self._yaw = self._yaw_rate = []
        self._kept = None
        if steps <= reference_cache.MAX_STEPS:
            path = reference_cache.file(cfg, dt, chunk)
            kept = reference_cache.load(path, steps)
            if kept is None or len(kept) < steps:  # none kept, or a shorter flight's
                start = len(kept) - len(kept) % chunk if kept is not None else 0
                kept = np.concatenate(([kept[:start]] if start else [])
                                      + [self._sampled(a) for a in range(start, steps, chunk)])
                reference_cache.save(path, kept)
            self._kept = kept

    @property
    def trajectory(self):
        """The trajectory itself, built when first asked for."""
        if self._trajectory is None:
            self._trajectory = trajectory_from_config(self.cfg)
        return self._trajectory

    def sample(self, t: np.ndarray):
        """The trajectory sampled at times ``t`` (s), as its ``sample``: what a ground station's
        mission reads, the trajectory built only then."""
        return self.trajectory.sample(t)

    def _sampled(self, start: int) -> np.ndarray:
        """Steps [start, start + chunk) as (n, trajectory.cache.COLUMNS) samples."""
        ref = self.trajectory.sample(np.arange(start, min(start + self.chunk, self.steps))
                                     * self.dt)
        return np.column_stack([ref.pos, ref.vel, ref.acc, ref.yaw, ref.yaw_rate])

    def __call__(self, k: int) -> tuple[list, list, list, float, float]:
        """Position, velocity, acceleration (NED), yaw and yaw rate at step k."""
        if not self._from <= k < self._to:
            self._from = k - k % self.chunk
            self._to = min(self._from + self.chunk, self.steps)
            got = (self._kept[self._from:self._to] if self._kept is not None
                   else self._sampled(self._from))
            self._pos, self._vel = got[:, 0:3].tolist(), got[:, 3:6].tolist()
            self._acc, self._yaw = got[:, 6:9].tolist(), got[:, 9].tolist()
            self._yaw_rate = got[:, 10].tolist()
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


def resolve(sc: Scenario, opt: RunOptions) -> Plan:
    """The options over the scenario, as the autopilot profile plans the flight; a typo
    (controller, set, parameter) or a number out of its range refused by name."""
    if opt.pace not in PACES:
        raise ConfigError("--pace", f"must be one of {', '.join(PACES)}, got {opt.pace!r}")
    check_options(opt)
    _link_name(opt)  # --firmware against --link
    duration = opt.duration or sc.data["duration"]
    return autopilot.profile(opt.autopilot).plan(sc, opt, duration)


def firmware_spec(sc: Scenario, opt: RunOptions, airframe_file: Path | str,
                  log_file: Path | None = None, plan: Plan | None = None) -> FirmwareSpec:
    """How the bench starts the loopback autopilot for this flight (``airframe_file``: what its
    --airframe is given; ``plan``: resolve(sc, opt), if already made)."""
    plan = plan or resolve(sc, opt)
    return FirmwareSpec(airframe=firmware_airframe(sc.vehicle), airframe_file=airframe_file,
                        controller=plan.firmware_controller, rate=plan.firmware_rate,
                        param_set=plan.firmware_param_set, overrides=plan.overrides,
                        internals=opt.internals, log_file=log_file,
                        signing_key=Path(opt.signing_key).resolve() if opt.signing_key else None,
                        behave=plan.behave, extra=plan.firmware_args)


def run(sc: Scenario, opt: RunOptions) -> RunResult:
    opt = replace(opt, link=_link_name(opt))  # --firmware qemu: QEMU's channel is the link
    plan = resolve(sc, opt)  # a typo is refused before anything starts
    profile = autopilot.profile(opt.autopilot)
    duration = opt.duration or sc.data["duration"]
    seed = sc.data["seed"] if opt.seed is None else opt.seed
    airframe = firmware_airframe(sc.vehicle)
    faults = _faults(sc, opt)
    key = _signing_key(opt.signing_key)
    if not getattr(REGISTRY.get(opt.link), "carries_bytes", True) and (faults.active or key):
        raise ConfigError("--link", f"{opt.link} carries no bytes: link faults and signing "
                          f"need inproc, udp or serial")
    world = World(sc, seed, plan.dt, plan.steps)
    link = make_link(opt.link, device=opt.device, baud=opt.baud, peer=opt.peer, bind=opt.bind,
                     qemu_channel=opt.qemu_channel)
    _check_room(opt.out, plan.rows, len(plan.columns), ("--duration", None) if opt.duration else
                ("duration", str(sc.path)), f"{duration:g} s at {plan.rate:g} Hz")
    if faults.active:
        link = FaultyLink(link, faults, seed)
    if opt.external:  # a port that cannot be opened is refused: nothing flown, nothing written
        link.open(None)
    try:
        run_dir = make_run_dir(opt.out, sc.name, plan.controller, opt.link)
    except BenchError:
        link.close()
        raise
    info = {
        "scenario": {"name": sc.name, "file": str(sc.path), "variant": sc.variant,
                     "overrides": sc.overrides, "resolved": sc.data},
        "vehicle": {"file": str(sc.vehicle_path), "resolved": sc.vehicle,
                    "plant": world.params.__dict__, "firmware_airframe": airframe},
        # the set and parameters flown are what the autopilot reports (``reported``), once shaken
        # hands; until then, and if it reports none, the set asked for
        "controller": {"name": plan.controller, "param_set": plan.param_set,
                       "overrides": dict(opt.params),  # --param: over the set and the scenario
                       "param_set_file": plan.param_set_file},
        # who flies: pil-fw, the C on this host or on QEMU's Cortex-M4F, or an external one
        "firmware": {"impl": "external" if opt.external else IMPL[opt.firmware]},
        "link": {"transport": opt.link, "external": opt.external, "pace": opt.pace,
                 "faults": faults.as_dict() if faults.active else None,
                 "signing": key is not None, "tlog": opt.tlog},
        # who was flown: its profile (pil_bench/autopilot/), and the loopback autopilot the
        # bench starts (its process) or an external one (the device or address it was flown on)
        "autopilot": {"profile": plan.autopilot, "external": opt.external, "pid": None,
                      "where": link.describe()},
        "rate_hz": plan.rate, "dt_s": 1.0 / plan.rate, "duration_s": duration,
        "steps": plan.rows, "seed": seed,
        "versions": _versions(),
        "command": sys.argv,
    }
    try:
        rec = Recorder(run_dir, plan.columns, info, tlog=opt.tlog, dt=1.0 / plan.rate,
                       lean=opt.lean)
    except StorageError:
        link.close()
        shutil.rmtree(run_dir, ignore_errors=True)  # nothing flown: no folder without run.json
        raise
    spec = firmware_spec(sc, opt, run_dir / "firmware.toml", run_dir / "firmware.log", plan)
    flight = autopilot.Flight(world=world, link=link, rec=rec, opt=opt, info=info, plan=plan,
                              signing_key=key,
                              signing_stamps=_signing_stamps(opt.signing_key, key),
                              outputs=Outputs(([TlogStream()] if opt.tlog and not opt.lean
                                               else []) + list(opt.outputs)))
    done: list[RunResult] = []
    with signals_stop_the_run() as stopping:
        try:
            _fly(profile, flight, spec, stopping, done)
        except KeyboardInterrupt as sig:  # in the instant between the flight and its end
            if not done:
                raise
            done[0].exit_status = signal_status(getattr(sig, "signum", signal.SIGINT))
    return done[0]


def _fly(profile, flight: autopilot.Flight, spec: FirmwareSpec, stopping, done: list) -> None:
    """The autopilot started (unless external), then its profile flies (handshake, parameters,
    steps); then, however it ended, the folder finished (the autopilot stopped, the outputs
    ended, run.json saying how and why) and its RunResult put in ``done``."""
    link, rec, opt, info, timing = flight.link, flight.rec, flight.opt, flight.info, flight.timing
    status, reason, exit_status = "crashed", "unknown", 1
    t_wall0 = time.perf_counter()
    try:
        rec.write_file(spec.airframe_file.name, airframes.airframe_text(spec.airframe))
        if not opt.external:  # an external port was opened before the run folder
            if opt.firmware == "c":
                spec.program = host_program()
                info["firmware"]["executable"] = spec.program[0]
            link.open(spec)
        info["firmware"].update(getattr(link, "firmware_info", dict)())
        info["link"]["endpoint"] = link.describe()
        info["link"].update(getattr(link, "link_info", dict)())
        info["autopilot"].update(pid=link.autopilot_pid(), where=link.describe())
        rec.note(autopilot=info["autopilot"])
        status, reason = profile.fly(flight)
        exit_status = 0 if status == "completed" else 1
    except Cancelled as stop:
        status, reason = "interrupted", _after(rec, stop.why)
        exit_status = signal_status(stop.signum) if stop.signum else 1
    except Terminated as sig:
        status, exit_status = "interrupted", signal_status(sig.signum)
        reason = _after(rec, f"terminated by signal {sig.signum} "
                             f"({signal.Signals(sig.signum).name})")
    except KeyboardInterrupt:
        status, exit_status = "interrupted", signal_status(signal.SIGINT)
        reason = _after(rec, "stopped by the user (Ctrl-C)")
    except StorageError as err:
        status, reason, exit_status = "failed", _after(rec, str(err)), EX_IOERR
    except BenchError as err:
        status, reason = "failed", _after(rec, str(err))
    except Exception as err:  # a bug: still leave the folder, say what happened
        status, reason = "crashed", _after(rec, f"{type(err).__name__}: {err}")
    finally:
        stopping.finishing = True
        now = time.perf_counter()
        wall = now - t_wall0
        loop = now - timing.pop("loop_start", now)
        if "where" in info["autopilot"]:  # as the flight left it: whom a TCP link accepted
            info["autopilot"]["where"] = info["link"]["endpoint"] = link.describe()
        flight.close()  # the autopilot the bench started stops here, whatever happened
        try:
            flight.outputs.end(status, reason)
        except Exception as err:  # an output that fails at its end leaves the folder whole
            reason += f"; the outputs did not end cleanly ({type(err).__name__}: {err})"
        unwritten = rec.end_steps()
        reason += f"; {unwritten}" if unwritten else ""
        try:
            metrics, summary = _summary(rec.dir, rec.rows, whole=opt.lean)
        except Exception as err:  # the rows are on disk; a report can compute these again
            metrics, summary = {}, {}
            reason += f"; metrics not computed ({type(err).__name__}: {err})"
        session = flight.session
        timing.update(_timing(summary, rec.rows, wall, loop, session))
        unsaved = session.save_stamps() if session is not None else None
        if unsaved:
            info["link"]["signing_stamps"] = unsaved
        timing["autopilot"] = _autopilot_counts(link, spec.log_file)
        if stopping.late:
            exit_status = signal_status(stopping.late)
            reason += f"; signal {stopping.late} came while the run folder was finished"
        if flight.plan.n_budget and rec.rows:
            try:
                info["firmware"]["budget"] = budget_summary(
                    read_steps(rec.dir, list(BUDGET_COLUMNS)), flight.plan.rate,
                    info["firmware"].get("size"))
            except Exception as err:  # the rows are on disk, fw_budget columns and all
                reason += f"; the firmware's budget not computed ({type(err).__name__}: {err})"
        shown = flight.outputs.summary()
        rec.finish(status, reason, metrics=metrics, timing=timing, exit_status=exit_status,
                   outputs=shown, firmware=info["firmware"])
        if rec.unrecorded and exit_status == 0:
            exit_status = EX_IOERR
        done.append(RunResult(rec.dir, status, reason, metrics, timing, outputs=shown,
                              exit_status=exit_status, unrecorded=rec.unrecorded,
                              record=rec.info))


def _after(rec: Recorder, why: str) -> str:
    """Why a run ended early, and how far it flew: the rows on disk (Recorder.settled_rows)."""
    rows = rec.settled_rows()
    return f"{why} (after {rows} steps)" if rows else f"{NOTHING_FLOWN}: {why}"


def _summary(run_dir: Path, rows: int, whole: bool = False) -> tuple[dict, dict]:
    """The figures of merit and the round-trip and lateness percentiles, from the rows on disk
    read chunk by chunk, or (``whole``: a campaign's short flight) each column read once."""
    if not rows:
        return {}, {}
    if whole:
        phased = "phase" in step_columns(run_dir)
        cols = read_steps(run_dir, METRIC_COLUMNS + PERCENTILE_COLUMNS
                          + (("phase",) if phased else ()))
        if phased:  # as _flown_rows: the scenario's flight proper
            keep = cols.pop("phase") == 1.0
            cols = {n: v[keep] for n, v in cols.items()}
        return run_metrics(cols), {n: percentiles(cols[n]) for n in PERCENTILE_COLUMNS}

    def column(name):
        return lambda: (chunk[name] for chunk in iter_steps(run_dir, [name]))

    return (run_metrics_chunks(_flown_rows(run_dir, METRIC_COLUMNS)),
            {name: percentiles_chunks(column(name), (50, 99)) for name in PERCENTILE_COLUMNS})


def _flown_rows(run_dir: Path, names):
    """The rows of the scenario's flight proper: a profile that logs more (px4: the landing
    after it) marks them in its ``phase`` column, and the figures of merit count phase 1."""
    phased = "phase" in step_columns(run_dir)
    for chunk in iter_steps(run_dir, list(names) + (["phase"] if phased else [])):
        if phased:
            keep = chunk.pop("phase") == 1.0
            chunk = {n: v[keep] for n, v in chunk.items()}
        yield chunk


def _timing(percent: dict, steps: int, wall: float, loop: float,
            session: HostSession | None) -> dict:
    out = {"wall_s": wall, "loop_s": loop, "steps_flown": steps,
           "steps_per_s": steps / loop if loop > 0 else float("nan")}
    if session is not None:  # None: the run ended before the profile opened its session
        out |= {"retries": session.retries_used, "rejected_frames": session.rejected,
                "stale_answers": session.stale, "peer_heartbeats": session.peer_heartbeats,
                "rejected": session.rejections(), "refused_sources": session.refused_sources(),
                "flood": session.flood()}
        dropped = session.link.dropped()
        if dropped:  # over UDP: by socket, what the kernel dropped unread (None: not said)
            out["kernel_dropped"] = dropped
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


def _check_room(out: Path, steps: int, n_columns: int, key: tuple[str, str | None],
                flight: str) -> None:
    """Refuse a run whose rows alone (steps.bin, float64 each) would not fit in the free space
    of the disk its folder goes to: it would stop there."""
    need = steps * 8 * n_columns + RESERVE_BYTES
    where = Path(out).absolute()
    while not where.exists():
        where = where.parent
    free = shutil.disk_usage(where).free
    if need > free:
        raise ConfigError(key[0], f"{flight} is {steps} steps, whose rows alone take "
                                  f"{_size(need)}; {where} has {_size(free)} free", key[1])


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000:
            return f"{n:.0f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"


def _signing_stamps(path: Path | None, key: bytes | None):
    """The host's signing timestamps kept beside the key (mavhil.signing.SigningStamps)."""
    if key is None:
        return None
    from mavhil.contract import HOST_SYSID
    from mavhil.signing import SigningStamps

    return SigningStamps(str(path), key, HOST_SYSID)


def _signing_key(path: Path | None) -> bytes | None:
    if path is None:
        return None
    from mavhil.signing import SigningKeyError, load_key

    try:
        return load_key(str(path))
    except SigningKeyError as err:
        raise ConfigError("--signing-key", str(err)) from None


def _versions() -> dict:
    """The versions run.json names: the same for every run of a process (a campaign worker's
    flights), looked up once."""
    return dict(_versions_of_process())


@functools.cache
def _versions_of_process() -> dict:
    import pymavlink

    return {"pil_bench": __version__, "firmware_stub": loopback.version(),
            # the controller's kernels compiled (setup.py) in this process: inproc's controller
            "firmware_stub_compiled": loopback.compiled(),
            "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy_version(),  # without importing scipy, which a run may not need
            "pymavlink": getattr(pymavlink, "__version__", "unknown"),
            "platform": platform.platform()}


__all__ = ["RunOptions", "RunResult", "run", "LinkError"]
