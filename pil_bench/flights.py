"""Many flights at once (pil-campaign, pil-compare, pil-sweep, pil-report --jobs) on
dask.distributed: a LocalCluster of ``--jobs N`` worker processes (one thread each), or the
cluster a running scheduler serves (``--scheduler tcp://HOST:8786``).

A worker needs pil-bench installed, the same version as the client (``Engine`` checks): the
loopback autopilot is its package ``firmware_stub``, and each flight carries its resolved
scenario and vehicle, so no scenario file, vehicle file or firmware is looked up on the worker.
Flights on a cluster of the user's write their run folder on the worker's disk and send it back
as bytes (``fly``), to the folder it would have had here; on a LocalCluster they write it where
it belongs.

Ctrl-C: the client tells every worker to stop its flights (``stop``); each flight in the air
ends "interrupted" at its next progress tick, its folder kept; flights not started are
cancelled. LocalCluster workers ignore SIGINT themselves (``dask_setup``), so that a Ctrl-C at
the terminal, which reaches every process of the group, stops flights this way rather than
killing the workers under them. Each flight's first and last line go to stderr.
"""

from __future__ import annotations

import io
import logging
import os
import signal
import socket
import sys
import tarfile
import tempfile
import threading
import uuid
from dataclasses import replace
from pathlib import Path

from .errors import BenchError, ConfigError
from .stop import Cancelled

_STOPPED: dict[str, tuple] = {}  # in a worker: the engines whose flights must stop, and why
_LOCK = threading.Lock()
_LANDED: dict = {}  # on the client: future key -> the shipped run folder unpacked here
# On the client: a Ctrl-C was seen. Its KeyboardInterrupt can land in a callback of dask's
# (a weakref or GC hook run by the main thread), where Python swallows it ("Exception
# ignored"); the flag makes the next flight's result raise it again.
_INTERRUPTED = threading.Event()
STOP_TIMEOUT_S = 60.0  # Ctrl-C: how long the flights in the air have to end
NOT_FLOWN = (None, None, "stopped before it started")
CTRL_C = ("stopped by the user (Ctrl-C)", signal.SIGINT)  # why a flight stops, by default
REFUSED = ("cancelled: another flight of the command was refused", None)
SCHEDULER_QUICK_S = 1.0  # s: a running scheduler answers a Client within this
SCHEDULER_TIMEOUT_S = 10.0  # s: dask's wait for one that does not (a refused port: _connect)


def dask_setup(worker) -> None:
    """Run by each LocalCluster worker as it starts (a dask preload): Ctrl-C is the client's
    to handle (module docstring)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _quiet() -> None:
    """dask's own log lines off (its shutdown and reconnection chatter): what matters is said
    by the command, in one line."""
    import distributed  # noqa: F401  (its loggers exist once it is imported)

    names = [n for n in logging.root.manager.loggerDict
             if n.split(".")[0] in ("distributed", "tornado", "asyncio")]
    for name in names + ["distributed", "tornado", "asyncio"]:
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _stop(token: str, why: tuple = CTRL_C) -> None:
    with _LOCK:
        _STOPPED.setdefault(token, tuple(why))


def stopped(token: str | None) -> bool:
    return token is not None and token in _STOPPED


def _version() -> str:
    from . import __version__

    return __version__


def check_scheduler(address: str) -> str:
    """--scheduler: tcp://HOST:PORT (dask's default port 8786)."""
    host, sep, port = address.removeprefix("tcp://").rpartition(":")
    if not address.startswith("tcp://") or not sep or not host or not port.isdigit() \
            or not 0 < int(port) < 65536:
        raise ConfigError("--scheduler", f"expected tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786), "
                                         f"got {address!r}")
    return address


def _connect(client_class, address: str):
    """A dask Client of the scheduler at ``address``. dask keeps retrying a refused connection
    until its timeout (a scheduler may still be starting), so a port where nothing listens was
    named only after SCHEDULER_TIMEOUT_S. A scheduler answers within SCHEDULER_QUICK_S; past
    that, one plain TCP connect tells a refused port or an unknown host at once, and a host
    that never answers after SCHEDULER_TIMEOUT_S; a port that accepts (a slow scheduler, or
    some other server) gets dask's full wait. The plain connect is made only then: a scheduler
    logs a connection closed before dask's handshake."""
    try:
        return client_class(address, timeout=f"{SCHEDULER_QUICK_S}s")
    except OSError:
        host, _, port = address.removeprefix("tcp://").rpartition(":")
        try:
            socket.create_connection((host.strip("[]"), int(port)),
                                     timeout=SCHEDULER_TIMEOUT_S).close()
        except ConnectionRefusedError:
            raise OSError(f"connection refused: nothing listens on {host}:{port}") from None
        except socket.gaierror as err:
            raise OSError(f"unknown host {host!r}: {err.strerror}") from None
        except TimeoutError:
            raise OSError(f"no answer from {host}:{port} within {SCHEDULER_TIMEOUT_S:g} s") \
                from None
    return client_class(address, timeout=f"{SCHEDULER_TIMEOUT_S}s")


class Engine:
    """The dask client of one command. ``local``: a LocalCluster this process started (its
    workers share this disk)."""

    def __init__(self, jobs: int = 1, scheduler: str | None = None) -> None:
        from distributed import Client, LocalCluster

        _quiet()
        self.token = uuid.uuid4().hex
        self.local = scheduler is None
        self.cluster = None
        self.futures: list = []  # every flight submitted, for shutdown
        self._sigint = None  # the SIGINT handler before this engine's, given back at close
        try:
            if self.local:
                self.cluster = LocalCluster(
                    n_workers=jobs, threads_per_worker=1, processes=True,
                    dashboard_address=None, silence_logs=logging.CRITICAL,
                    preload=["pil_bench.flights"], worker_class="distributed.Nanny",
                    # The scheduler serves its HTTP routes even without a dashboard, on
                    # dask's port 8787 when it is free: a second command at once (or a user's
                    # own dashboard) then met a three-line warning. Any free port of loopback.
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
                self.client = Client(self.cluster)
                # The LocalCluster's scheduler runs in this process and hooks distributed's GC
                # diagnosis into gc.callbacks: a Ctrl-C whose KeyboardInterrupt lands in that
                # callback is swallowed ("Exception ignored"), and the command flies on. Its
                # only output is log lines, silenced above.
                from distributed.gc import disable_gc_diagnosis

                disable_gc_diagnosis(force=True)
            else:
                self.client = _connect(Client, check_scheduler(scheduler))
        except OSError as err:
            raise BenchError(f"--scheduler {scheduler}: cannot reach it ({err})") from None
        # Ctrl-C is this command's to handle, unless it started ignoring it (a background job
        # of a script): then it stays ignored, as pil-run leaves it (stop.signals_stop_the_run)
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN):
            _INTERRUPTED.clear()
            self._sigint = signal.signal(signal.SIGINT, _on_sigint)
        if not self.local:
            versions = self.client.run(_version)
            mine = _version()
            other = sorted({v for v in versions.values() if v != mine})
            if not versions:
                self.close()
                raise BenchError(f"--scheduler {scheduler}: no worker is connected to it")
            if other:
                self.close()
                raise BenchError(f"--scheduler {scheduler}: workers run pil-bench "
                                 f"{', '.join(other)}, this is {mine}: install the same "
                                 f"version on every worker")

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def submit(self, fn, *args, **kwargs):
        """``fn(*args)`` on a worker: a dask Future (``pure=False``: each call flies)."""
        future = self.client.submit(fn, *args, pure=False, **kwargs)
        self.futures.append(future)
        return future

    def map(self, fn, items) -> list:
        """``[fn(x) for x in items]``, on the workers, in order."""
        items = list(items)
        if not items:
            return []
        return self.client.gather(self.client.map(fn, items, pure=False))

    def hush(self) -> None:
        """Ctrl-C unheeded from now until ``close``: the command is stopping (or writing what
        its flights left), and a second SIGINT must not cut that short: one Ctrl-C can reach the
        process twice (`timeout -s INT` signals its child, then the child's process group)."""
        if self._sigint is not None:
            signal.signal(signal.SIGINT, signal.SIG_IGN)

    def stop(self, why: tuple = CTRL_C) -> None:
        """Every flight of this engine in the air ends "interrupted" at its next tick, its reason
        ``why`` (text, and the signal it stands for or None)."""
        try:
            self.client.run(_stop, self.token, why)
        except Exception:  # a lost worker or scheduler: nothing of ours flies there any more
            pass

    def shutdown(self, wait: bool = True, cancel_futures: bool = False,
                 why: tuple = CTRL_C) -> None:
        """concurrent.futures' call, on the cluster. ``cancel_futures``: every flight of this
        engine in the air is told to stop and ends "interrupted" (its reason ``why``), every one
        not started ends unflown (``fly``); ``wait``: until they have, their folders landed."""
        if self.client is None:
            return
        if cancel_futures:
            self.stop(why)
            futures = self.futures
            if wait and futures:
                from distributed import wait as wait_for

                try:
                    wait_for(futures, timeout=STOP_TIMEOUT_S)
                except Exception:  # a lost worker or scheduler: what came back is landed
                    pass
                for f in futures:
                    if f.status == "finished":
                        _landed(f)
            self.client.cancel([f for f in futures if not f.done()])
        self.close()

    def close(self) -> None:
        if self._sigint is not None:
            signal.signal(signal.SIGINT, self._sigint)
            self._sigint = None
        for part in ("client", "cluster"):
            obj = getattr(self, part, None)
            if obj is not None:
                try:
                    obj.close()
                except Exception:
                    pass
                setattr(self, part, None)

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def pool(jobs: int, scheduler: str | None = None) -> Engine:
    """The engine of a command's ``--jobs N`` / ``--scheduler ADDRESS``."""
    return Engine(jobs, scheduler)


def fly(label: str, scenario, options, token: str | None = None, ship: bool = False) -> tuple:
    """One flight of pil-compare or pil-sweep on a worker: (run folder, status, reason), or
    (None, the error's text) for a BenchError, whose subclasses do not all survive pickling.
    ``ship``: flown into a temporary folder here and sent back as (name, tar bytes) in place of
    the folder, for ``land`` to unpack on the client's disk."""
    from .bench import run

    if stopped(token):
        return NOT_FLOWN
    line(label)
    out = Path(options.out)
    tmp = tempfile.TemporaryDirectory() if ship else None
    options = replace(options, out=Path(tmp.name) if ship else out,
                      progress=lambda done, total: _tick(token))
    try:
        try:
            r = run(scenario, options)
        except BenchError as err:
            return None, str(err)
        if not ship:
            return r.run_dir, r.status, r.reason
        return (out, r.run_dir.name, pack(r.run_dir)), r.status, r.reason
    finally:
        if tmp is not None:
            tmp.cleanup()


def _on_sigint(_signum, _frame) -> None:
    _INTERRUPTED.set()
    raise KeyboardInterrupt


def raise_if_interrupted() -> None:
    """The Ctrl-C seen on the client raised again here, where a dask callback may have swallowed
    its KeyboardInterrupt."""
    if _INTERRUPTED.is_set():
        raise KeyboardInterrupt


def _tick(token: str | None) -> None:
    if stopped(token):  # bench.run: the flight ends "interrupted", its folder kept
        raise Cancelled(*_STOPPED[token])


def pack(folder: Path) -> bytes:
    """A run folder as tar bytes, to cross to the client."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        tar.add(folder, arcname=folder.name)
    return buf.getvalue()


def land(out: Path, name: str, data: bytes) -> Path:
    """A shipped run folder unpacked into ``out`` (under another name if one is taken)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    target, n = out / name, 1
    while target.exists():
        n += 1
        target = out / f"{name}-{n}"
    with tempfile.TemporaryDirectory(dir=out) as tmp, \
            tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(tmp, filter="data")
        os.replace(Path(tmp) / name, target)
    return target


def _landed(future):
    """A finished flight's result with its run folder here: a shipped one unpacked once."""
    done = future.result()
    if not isinstance(done[0], tuple):
        return done
    with _LOCK:
        if future.key not in _LANDED:
            _LANDED[future.key] = land(*done[0])
    return (_LANDED[future.key],) + tuple(done[1:])


def _flown(what: str, future) -> None:
    """How a flight ended, once its future holds it (so that what is printed is recorded)."""
    if future.cancelled():
        return
    try:
        done = _landed(future)
    except Exception as err:
        line(f"  {what}: failed: {err!r}")
        return
    if done == NOT_FLOWN:
        return
    text = f"refused: {done[1]}" if done[0] is None else f"{done[1]}: {done[2]}"
    line(f"  {what}: {text}")


def line(text: str) -> None:
    """One line to stderr in one write: workers and the client share it."""
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


def start(engine: Engine, label: str, scenario, options):
    """Submit one flight to ``engine``; ``result`` gives its run folder."""
    future = engine.submit(fly, label, scenario, options, engine.token, not engine.local)
    what = label.split(": flying ", 1)[-1]
    future.add_done_callback(lambda f: _flown(what, f))
    return future


def result(future) -> Path:
    """The run folder of a finished flight (unpacked here if it was shipped); a refused flight
    stops the comparison, a flight stopped by Ctrl-C, or not flown for it, stops it too."""
    raise_if_interrupted()
    done = _landed(future)
    raise_if_interrupted()
    if done == NOT_FLOWN or done[1] == "interrupted":
        raise KeyboardInterrupt
    if done[0] is None:
        raise BenchError(done[1])
    return done[0]
