"""What one control period of each flight control system costs on the autopilot side alone:
``update`` + ``allocated`` on a slowly moving measured state near hover, no link, no plant.
Prints the median over repeats, in microseconds; asserts nothing.

    python benchmarks/fcs_update.py
    python benchmarks/fcs_update.py --controllers fcs4 --param-set paper --steps 20000
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from rich.console import Console
from rich.table import Table

from firmware_stub.airframe import Airframe
from firmware_stub.fcs import lookup, names
from firmware_stub.signals import Setpoint, StateEstimate, Wrench
from pil_bench.bench import firmware_airframe
from pil_bench.scenario import load_scenario


def per_step_us(fcs, steps: int) -> float:
    est, sp, out = StateEstimate(), Setpoint(), Wrench()
    sp.z = -3.0
    achieved = [0.0, 0.0, 0.0, 0.0]
    t0 = time.perf_counter()
    for k in range(steps):
        t = k * fcs.dt
        est.x, est.y, est.z = 0.01 * math.sin(t), 0.02 * math.cos(t), -3.0 + 0.01 * math.sin(2 * t)
        est.phi, est.theta, est.psi = 0.01 * math.sin(3 * t), 0.01 * math.cos(3 * t), 0.001
        est.phi_dot, est.theta_dot = 0.03 * math.cos(3 * t), -0.03 * math.sin(3 * t)
        fcs.update(est, sp, out)
        achieved[:] = out.u_z, out.u_phi, out.u_theta, out.u_psi
        fcs.allocated(achieved)
    return (time.perf_counter() - t0) / steps * 1e6


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--controllers", default=",".join(names()))
    p.add_argument("--param-set", default=None,
                   help="one set for every controller (default: each one's)")
    p.add_argument("--scenario", default="scenario2", help="its vehicle and rate are used")
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args()
    sc = load_scenario(a.scenario)
    airframe = Airframe.from_mapping(firmware_airframe(sc.vehicle))
    table = Table(title=f"update + allocated, median of {a.repeat} x {a.steps} periods at "
                        f"{sc.rate:g} Hz")
    for col in ("controller", "set", "us per period", "min..max"):
        table.add_column(col, justify="right")
    for name in a.controllers.split(","):
        cls = lookup(name)
        runs = [per_step_us(cls(airframe, sc.dt, a.param_set), a.steps) for _ in range(a.repeat)]
        table.add_row(name, a.param_set or cls.default_set, f"{statistics.median(runs):.1f}",
                      f"{min(runs):.1f}..{max(runs):.1f}")
    Console(width=120).print(table)


if __name__ == "__main__":
    main()
