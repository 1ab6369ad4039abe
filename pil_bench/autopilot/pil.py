"""The ``pil`` profile: our own contract (docs/link.md), spoken by pil-fw and the C firmware
(--firmware c on udp or serial, --firmware qemu on QEMU's channel, whose answers carry the
firmware's instruction budget: the fw_budget columns), or handed its values in this process
(--link direct).

Order within step k (time t_k = k dt): the wind and disturbances at t_k; the sensors read the
state x_k; the step's messages go out; the controller's answer u_k comes back; the row is logged;
the plant integrates x_k -> x_{k+1} with u_k and the disturbances held over the period (ZOH).
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

from mavhil.contract import ARMED

from .. import stop
from ..errors import LinkError
from ..link import loopback
from ..link.qemu import BUDGET_COLUMNS
from ..sensors import HOME
from .base import Flight, Plan, advance, row_values, sense, sleep_until

if TYPE_CHECKING:
    from ..bench import RunOptions, World
    from ..outputs import Outputs
    from ..recorder import Recorder
    from ..scenario import Scenario
    from ..session import HostSession

NAME = "pil"


def plan(sc: Scenario, opt: RunOptions, duration: float) -> Plan:
    """The controller of the scenario (or --controller) with its set and parameters (or a
    parameter-set file's: its controller, base set and values), checked against the loopback
    autopilot's registry; one plant step and one row per control period."""
    from ..bench import COLUMNS, COLUMNS_TIMING
    from ..errors import ConfigError

    if opt.link == "tcp":
        raise ConfigError("--link", "tcp is PX4 SITL's simulator link: give --autopilot px4")
    rate = opt.rate or sc.rate
    steps = int(round(duration * rate))
    if steps < 1:
        raise ConfigError("--duration", f"gives no step at {rate:g} Hz")
    controller = opt.controller or sc.data["controller"]
    param_set, file_params = opt.param_set, {}
    if loopback.is_param_set_file(param_set):  # a named set of its own: its base and values
        got = loopback.param_set_file(param_set)
        if opt.controller and got["controller"] != opt.controller:
            raise ConfigError("--param-set", f"{param_set} is a set of {got['controller']}, "
                                             f"not of {opt.controller}")
        controller, param_set, file_params = got["controller"], got["base"], got["params"]
    sc_set, sc_params = sc.controller_choice(controller)
    if opt.param_set and param_set == opt.param_set:
        # the command line's set, not the scenario's: the error names the option, not the file
        loopback.check_set(controller, param_set, "--param-set")
    param_set = param_set or sc_set
    overrides = dict(sc_params) | file_params | dict(opt.params)
    # a typo or a value out of range is refused before anything starts, naming where it is
    loopback.check(controller, param_set, sc_params, f"controllers.{controller}.params.",
                   str(sc.path))
    loopback.check(controller, param_set, dict(opt.params))
    internals = [f"fcs_{n}" for n in loopback.internals(controller)] if opt.internals else []
    budget = list(BUDGET_COLUMNS) if opt.firmware == "qemu" else []  # the C on the Cortex-M4F
    return Plan(autopilot=NAME, controller=controller, param_set=param_set, overrides=overrides,
                rate=rate, dt=1.0 / rate, steps=steps, rows=steps,
                columns=COLUMNS + internals + budget + COLUMNS_TIMING,
                n_internals=len(internals), n_budget=len(budget),
                firmware_controller=controller, firmware_param_set=param_set,
                firmware_rate=rate,
                param_set_file=({"file": str(opt.param_set), "params": file_params}
                                if file_params or opt.param_set != param_set else None))


def fly(flight: Flight) -> tuple[str, str]:
    """Handshake, the parameters the autopilot reports, then the step loop."""
    opt, plan, rec, info = flight.opt, flight.plan, flight.rec, flight.info
    # HostSession, or the direct link's session on the endpoint's values
    session = flight.link.session(rec, opt.answer_timeout, opt.retries, flight.signing_key,
                                  rate=plan.rate, signing_stamps=flight.signing_stamps)
    flight.session = session
    info["link"]["time_base_usec"] = session.time_base  # this session's steps (docs/link.md)
    session.handshake(HOME, opt.handshake_timeout)
    # the loopback autopilot was started with the overrides; an external one is given them
    reported = session.parameters(plan.overrides if opt.external else None)
    info["controller"].update(_flown(reported, plan.controller, plan.param_set, plan.rate))
    rec.note(controller=info["controller"])
    flight.start_outputs(reported, opt.pace)
    flight.timing["loop_start"] = time.perf_counter()
    return step_loop(flight.world, session, rec, flight.timing, opt, plan.dt, plan.steps,
                     plan.n_internals, flight.outputs, plan.n_budget)


def step_loop(world: World, session: HostSession, rec: Recorder, timing: dict,
              opt: RunOptions, dt: float, steps: int, n_internals: int,
              outputs: Outputs, n_budget: int = 0) -> tuple[str, str]:
    """One exchange per step, lockstep (the echoed time_usec) or realtime; the row, logged and
    handed to the outputs; the plant to the next step. A step's row is logged and handed on
    once the next step's frames are sent, while the autopilot computes their answer (in the
    same order as the log had it: the row, its GCS stream, the next step's frames), and made
    then too, from the step's values; the last one when the flight ends, however it ends."""
    p = world.params
    state = world.state
    cmd = [0.0, 0.0, 0.0, 0.0]
    cmd_wrench = [math.nan] * 4
    armed = 0.0
    encoder = session.encoder
    realtime = opt.pace == "realtime"
    budget = opt.deadline * dt
    consecutive = 0
    window = max(1, round(opt.miss_window / dt))  # steps
    recent = [0] * window  # misses of the last ``window`` steps, a ring
    window_misses = 0  # their sum
    failsafe = ""
    t_start = time.perf_counter() + (0.05 if realtime else 0.0)
    nan_internals = [math.nan] * n_internals
    nan_budget = [math.nan] * n_budget
    progress = opt.progress
    pending = []  # what the last step's row is made of, until it is made and logged

    def log_pending() -> None:
        if pending:
            *values, internals, t_send, t_recv, late, retries, missed = pending.pop()
            row = row_values(*values, p) + internals \
                + [t_send - t_start, t_recv - t_start, (t_recv - t_send) * 1e3, late * 1e3,
                   retries, missed]
            rec.row(row)
            outputs.step(row)

    try:
        for k in range(steps):
            stop.check()
            t = k * dt
            time_usec = session.stamp(k)
            wind, dist, m = sense(world, state, cmd, t)
            ref = world.reference(k)
            rp, rv, ra, ryaw, ryaw_rate = ref
            frames = encoder.step(time_usec, m, rp, rv, ra, ryaw, ryaw_rate)
            late = 0.0
            missed = 0
            retries_before = session.retries_used
            if realtime:
                send_at = t_start + k * dt
                sleep_until(send_at)
                late = time.perf_counter() - send_at
                t_send = session.send_step(frames, log_pending)
                ans = session.wait_answer(time_usec, send_at + budget)
                missed = 1 if ans is None else 0
                window_misses += missed - recent[k % window]
                recent[k % window] = missed
                if missed:
                    timing["misses"] += 1
                    consecutive += 1
                    if consecutive >= opt.max_misses:
                        failsafe = f"{consecutive} consecutive deadline misses"
                    elif k + 1 >= window and window_misses >= opt.max_miss_rate * window:
                        failsafe = (f"{window_misses} of the last {window} answers missed their "
                                    f"deadline (the failsafe's rate: {opt.max_miss_rate:g})")
                    if failsafe:  # this row, the last, shows idle
                        cmd, armed = [0.0, 0.0, 0.0, 0.0], 0.0
                        failsafe = (f"failsafe: {failsafe} at t={t:.2f} s, motors to idle"
                                    f"{session.flooded_by()}{session.heard()}")
                        timing["failsafe"] = {"t": t, "step": k, "consecutive_misses": consecutive,
                                              "window_misses": window_misses,
                                              "window_steps": window}
                else:
                    consecutive = 0
            else:
                ans, t_send = session.exchange_lockstep(time_usec, frames, log_pending)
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
            # row_values' arguments, then the rest of the row: none of these is changed after
            # this step (the plant's step makes a new state)
            pending.append((t, k, state, m, ref, cmd, cmd_wrench, armed, wind, dist, internals,
                            t_send, t_recv, late, session.retries_used - retries_before, missed))
            if failsafe:
                return "failed", failsafe
            if progress is not None and (k % 50 == 0 or k == steps - 1):
                progress(k + 1, steps)
            state, why = advance(world, state, cmd, dist, dt, t, rp)
            if why:
                # in realtime, a vehicle lost while the link was late was lost by the link
                n = min(k + 1, window)
                if realtime and window_misses and window_misses >= 0.5 * opt.max_miss_rate * n:
                    return "failed", (f"the link was late: {window_misses} of the last {n} answers "
                                      f"missed their deadline{session.flooded_by()}; then {why}")
                return "diverged", why
        return "completed", f"all {steps} steps flown"
    finally:
        log_pending()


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
