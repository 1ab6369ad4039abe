"""A command started with SIGINT, SIGTERM and SIGHUP at their defaults, for the tests that signal
a pil-bench process and check how it stops. A process keeps ignoring a signal its parent ignored,
and pil-bench does so on purpose (pil_bench/stop.py: nohup's SIGHUP, a background job's SIGINT).
Without this, such a test fails whenever pytest itself was started under nohup or in the
background (`nohup bash .ci/run &`): the signal it sends is ignored and the flight flies on.

    subprocess.Popen(default_signals.argv([sys.executable, "-m", "pil_bench.cli", ...]))
"""

from __future__ import annotations

import os
import signal
import sys

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def argv(command: list[str]) -> list[str]:
    """``command`` run by this file, which sets the signals to their defaults and execs it."""
    return [sys.executable, os.path.abspath(__file__), *command]


if __name__ == "__main__":
    for s in SIGNALS:
        signal.signal(s, signal.SIG_DFL)
    os.execvp(sys.argv[1], sys.argv[1:])
