"""Many flights, N at once (pil-sweep, the studies' comparisons): each in a worker process of its
own, or here one after the other; each flight's first and last line on stderr."""

from __future__ import annotations

import sys
from concurrent.futures import Future
from pathlib import Path

from .errors import BenchError


def pool(jobs: int):
    """--jobs N > 1: N worker processes; 1: every task here, in order (``Here``)."""
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(jobs) if jobs > 1 else Here()


class Here:
    """--jobs 1: each flight flown at once, in this process, as submitted."""

    def submit(self, fn, *args) -> Future:
        f = Future()
        try:
            f.set_result(fn(*args))
        except Exception as err:  # as a worker's would, raised again by result()
            f.set_exception(err)
        return f

    map = staticmethod(map)

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        pass


def fly(label: str, scenario, options) -> tuple:
    """One flight of pil-compare or pil-sweep, in a worker or here: (run folder, status,
    reason), or (None, the error's text) for a BenchError, whose subclasses do not all survive
    pickling."""
    from .bench import run

    line(label)
    try:
        r = run(scenario, options)
    except BenchError as err:
        return None, str(err)
    return r.run_dir, r.status, r.reason


def _flown(what: str, future: Future) -> None:
    """How a flight ended, once its future holds it (so that what is printed is recorded)."""
    if future.cancelled():
        return
    if future.exception() is not None:
        text = f"failed: {future.exception()!r}"
    else:
        done = future.result()
        text = f"refused: {done[1]}" if done[0] is None else f"{done[1]}: {done[2]}"
    line(f"  {what}: {text}")


def line(text: str) -> None:
    """One line to stderr in one write: workers and the parent share it."""
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


def start(pool, label: str, scenario, options) -> Future:
    """Submit one flight to ``pool``. A flight stopped by Ctrl-C while it is flown here
    (``Here``) stops what would follow, as in a worker pool."""
    future = pool.submit(fly, label, scenario, options)
    what = label.split(": flying ", 1)[-1]
    future.add_done_callback(lambda f: _flown(what, f))
    if future.done() and future.exception() is None and future.result()[1] == "interrupted":
        raise KeyboardInterrupt
    return future


def result(future) -> Path:
    """The run folder of a finished flight; a refused flight stops the comparison, a flight
    stopped by Ctrl-C stops it too."""
    done = future.result()
    if done[0] is None:
        raise BenchError(done[1])
    if done[1] == "interrupted":
        raise KeyboardInterrupt
    return done[0]
