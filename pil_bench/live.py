"""The live view of a realtime run in the terminal (rich Live): per axis the position against the
reference, the attitude against the reference yaw, the motor commands and the commanded wrench,
the round trip's p50/p99 over the last ``WINDOW_S`` seconds, deadline misses and lateness.

The step loop only hands over its row and the round trip (a reference and a deque append); rich's
own thread renders the newest row ``REFRESH_HZ`` times a second. benchmarks/outputs.py
measures what it costs the loop.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from .outputs import Flight, Output

REFRESH_HZ = 4.0
WINDOW_S = 10.0  # the round-trip percentiles are of this many seconds of steps
AXES = ("x", "y", "z")
ANGLES = (("phi", None), ("theta", None), ("psi", "ref_yaw"))
MOTORS = ("m0", "m1", "m2", "m3")
WRENCH = ("cmd_u_z", "cmd_u_phi", "cmd_u_theta", "cmd_u_psi")


class LiveView(Output):
    name = "live"

    def __init__(self, console) -> None:
        self.console = console
        self.row: list | None = None
        self.misses = 0
        self.live = None

    def start(self, flight: Flight) -> None:
        from rich.live import Live

        self.flight = flight
        cols = flight.columns
        self.at = {n: cols.index(n) for n in cols}
        self.i_rtt, self.i_missed = self.at["rtt_ms"], self.at["missed"]
        self.rtts: deque = deque(maxlen=max(1, int(WINDOW_S * flight.rate)))
        self.live = Live(self, console=self.console, refresh_per_second=REFRESH_HZ,
                         transient=False, redirect_stdout=False, redirect_stderr=False)
        self.live.start()

    def step(self, row: list) -> None:
        self.row = row
        rtt = row[self.i_rtt]
        if rtt == rtt:  # a missed step has no round trip
            self.rtts.append(rtt)
        self.misses += int(row[self.i_missed])

    def end(self, status: str, reason: str) -> None:
        if self.live is not None:
            self.live.stop()

    def figures(self) -> dict:
        """The numbers on screen, from the newest row: what ``__rich__`` renders."""
        row = self.row
        if row is None:
            return {}
        at = self.at
        rtts = np.array(self.rtts)  # one C-level copy: the loop may append meanwhile
        p50, p99 = (np.percentile(rtts, [50, 99]).tolist() if rtts.size
                    else (math.nan, math.nan))
        return {
            "t": row[at["t"]], "step": int(row[at["step"]]) + 1, "steps": self.flight.steps,
            "position": {a: (row[at[a]], row[at["ref_" + a]]) for a in AXES},
            "attitude": {a: (math.degrees(row[at[a]]),
                             math.degrees(row[at[r]]) if r else math.nan) for a, r in ANGLES},
            "motors": [row[at[m]] for m in MOTORS],
            "wrench": [row[at[w]] for w in WRENCH],
            "armed": row[at["armed"]] > 0.5,
            "rtt_p50_ms": p50, "rtt_p99_ms": p99, "misses": self.misses,
            "late_ms": row[at["late_ms"]],
        }

    def __rich__(self):
        from rich.console import Group
        from rich.table import Table
        from rich.text import Text

        f = self.figures()
        table = Table(title=f"{self.flight.title}: t = {f.get('t', 0.0):7.2f} s, step "
                            f"{f.get('step', 0)}/{self.flight.steps}", expand=False)
        for name in ("", "x m", "y m", "z m", "φ °", "θ °", "ψ °"):
            table.add_column(name, justify="right")
        if not f:
            return table
        pos, att = f["position"], f["attitude"]
        table.add_row("vehicle", *(f"{pos[a][0]:8.3f}" for a in AXES),
                      *(f"{att[a][0]:7.2f}" for a, _ in ANGLES))
        table.add_row("reference", *(f"{pos[a][1]:8.3f}" for a in AXES),
                      *("" if r is None else f"{att[a][1]:7.2f}" for a, r in ANGLES))
        table.add_row("error", *(f"{pos[a][0] - pos[a][1]:8.3f}" for a in AXES), "", "",
                      f"{att['psi'][0] - att['psi'][1]:7.2f}")
        return Group(table, Text(
            f"motors {' '.join(f'{m:.3f}' for m in f['motors'])}   u_z {f['wrench'][0]:.2f} N  "
            f"u_φ,θ,ψ {' '.join(f'{w:.3f}' for w in f['wrench'][1:])} N m   "
            f"{'armed' if f['armed'] else 'disarmed'}"), Text(
            f"RTT p50 {f['rtt_p50_ms']:.3f} ms  p99 {f['rtt_p99_ms']:.3f} ms (last "
            f"{WINDOW_S:g} s)   misses {f['misses']}   late {f['late_ms']:.3f} ms"))
