"""How a run is stopped from outside, and what its process's exit status then says.

SIGTERM (``kill``, a scheduler, a container stopping) and SIGHUP (the terminal went away) stop
a run as Ctrl-C does: the step in the air ends, the autopilot the bench started is stopped, the
run folder is finished, status ``interrupted``, reason "terminated by signal N". Once the run is
finishing its folder, SIGINT, SIGTERM and SIGHUP no longer interrupt it (a second Ctrl-C would
leave run.json at "running"); they are remembered, and the exit status still says them.

Exit statuses (``exit_status``): 0 a completed run; 1 any other end; 128 + N a run stopped by
signal N (as a shell reports it; Ctrl-C is 130); 74 (sysexits' EX_IOERR) a run stopped because
its folder could not be written (a full disk).
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGTERM, signal.SIGHUP)
EX_IOERR = 74


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where the run is, as Ctrl-C raises KeyboardInterrupt."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


class Cancelled(KeyboardInterrupt):
    """A flight of many stopped by its command (pil-compare, pil-sweep, pil-campaign), raised at
    the flight's next progress tick: for a Ctrl-C at the command (``signum`` SIGINT), or because
    another flight was refused (``signum`` None). ``why`` is the run's reason: a flight stopped
    for another's refusal must not say the user pressed Ctrl-C."""

    def __init__(self, why: str, signum: int | None = None) -> None:
        super().__init__(why)
        self.why = why
        self.signum = signum


# The signal whose interruption was raised in this run, if one was: where it lands in a
# __del__, a weakref or a GC callback (a library's), Python swallows it ("Exception ignored")
# and the flight would fly on; ``check``, once a step, raises it again.
_raised: list[int] = []


def check() -> None:
    """Raise again an interruption this run's signal handler raised and something swallowed."""
    if _raised:
        raise KeyboardInterrupt if _raised[0] == signal.SIGINT else Terminated(_raised[0])


class Stopping:
    """The state of a run's signal handling: in flight, a signal interrupts; once ``finishing``,
    it is only remembered in ``late``."""

    def __init__(self) -> None:
        self.finishing = False
        self.late: int | None = None

    def handle(self, signum, _frame) -> None:
        if self.finishing:
            self.late = self.late or signum
            return
        self.finishing = True  # one interruption: the next signal must not cut the ending short
        _raised[:] = [signum]
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise Terminated(signum)


@contextmanager
def signals_stop_the_run():
    """SIGINT, SIGTERM and SIGHUP handled as above while the block runs (in the main thread
    only: Python delivers signals there; elsewhere the block runs as it is). A signal this
    process ignores stays ignored (``nohup`` ignores SIGHUP)."""
    stopping = Stopping()
    _raised.clear()
    if threading.current_thread() is not threading.main_thread():
        yield stopping
        return
    old = {s: signal.signal(s, stopping.handle) for s in (signal.SIGINT, *SIGNALS)
           if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield stopping
    finally:
        _raised.clear()
        for s, handler in old.items():
            signal.signal(s, handler)


def signal_status(signum: int) -> int:
    return 128 + signum
