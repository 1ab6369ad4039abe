"""One interface for every transport: open (starting the loopback firmware unless the autopilot is
external), move bytes both ways, close. MAVLink framing lives above this, in pil_bench.session."""

from __future__ import annotations

import os
import select
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from ..errors import LinkError, StorageError


@dataclass
class FirmwareSpec:
    """How to start the loopback autopilot, ``pil-fw``."""

    airframe: dict  # the firmware's nominal airframe (the fields of pil-fw's [airframe] table)
    airframe_file: Path | str  # pil-fw's --airframe: the same written as TOML, or a vehicle
    controller: str
    rate: float
    param_set: str | None = None
    overrides: dict = field(default_factory=dict)
    internals: bool = True
    log_file: Path | None = None  # pil-fw's stderr goes here
    signing_key: Path | None = None  # MAVLink 2 signing key file, the same on both sides
    program: tuple[str, ...] = ()  # pil-fw in C (link/cfirmware.py); empty: firmware_stub
    behave: str | None = None  # pil-fw --behave: whose rules it follows (None: our contract)
    extra: list = field(default_factory=list)  # further pil-fw options (the PX4 emulation's)

    def argv(self, *transport_args: str) -> list[str]:
        # -P: not the working folder first (firmware_env says where firmware_stub comes from)
        program = self.program or (sys.executable, "-P", "-m", "firmware_stub.main")
        cmd = [*program, *transport_args,
               "--controller", self.controller, "--airframe", str(self.airframe_file),
               "--rate", repr(self.rate)]
        if self.param_set:
            cmd += ["--param-set", self.param_set]
        for k, v in self.overrides.items():
            cmd += ["--param", f"{k}={v!r}"]
        if not self.internals:
            cmd.append("--no-internals")
        if self.signing_key is not None:
            cmd += ["--signing-key", str(self.signing_key)]  # the path, never the key itself
        if self.behave is not None:
            cmd += ["--behave", self.behave]
        return cmd + list(self.extra)


class Link:
    name: ClassVar[str] = ""
    stream: ClassVar[bool] = False  # a byte stream (serial), not datagrams: faults keep order
    foreign: int = 0  # units from anyone but the peer (another address), dropped by the link
    refused = None  # mavhil.sources.RefusedSources of those units, on a link that has them
    carries_bytes: ClassVar[bool] = True  # False: values without frames (direct): no faults
    # True: the autopilot answers inside send, in this process (inproc): nothing can run while
    # it computes, so the step loop's bookkeeping goes before the send, not during the wait
    answers_in_send: ClassVar[bool] = False

    def session(self, recorder, answer_timeout: float, retries: int,
                signing_key: bytes | None = None, rate: float = 25.0, signing_stamps=None):
        """The host's MAVLink session over this link (session.HostSession)."""
        from ..session import HostSession

        return HostSession(self, recorder, answer_timeout, retries, signing_key=signing_key,
                           rate=rate, signing_stamps=signing_stamps)

    def open(self, firmware: FirmwareSpec | None) -> None:
        """Connect; start the loopback firmware from ``firmware`` unless it is None (external)."""
        raise NotImplementedError

    def send(self, data: bytes) -> None:
        raise NotImplementedError

    def recv(self, timeout: float) -> bytes:
        """Bytes that arrived within ``timeout`` seconds (b"" if none)."""
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def describe(self) -> str:
        return self.name

    def source(self) -> str:
        """Where what this link hands over came from (the peer), for the record of refusals."""
        return self.describe()

    def peer_alive(self) -> bool:
        """False once a firmware process this link started has exited."""
        return True

    def unreachable(self) -> str:
        """What the link was told of the peer's address, for an error message ("" if nothing):
        over UDP, that it refused the bench's datagrams."""
        return ""

    def dropped(self) -> dict:
        """What the system dropped unread for a full receive buffer, where it says (over UDP,
        ``mavhil.ports.PeerSocket.drops``); {} where there is no such count."""
        return {}

    def peer_exit(self) -> str:
        """How the firmware process this link started ended, in a few words ("" if it runs)."""
        fw = getattr(self, "firmware", None)
        return fw.exit_text() if fw is not None else ""

    def autopilot_pid(self) -> int | None:
        """The process id of the autopilot this link started (None: an external one)."""
        fw = getattr(self, "firmware", None)
        return fw.proc.pid if fw is not None else None


def firmware_env() -> dict:
    """pil-fw's environment: this process's, with the folder this process imported
    firmware_stub from first on PYTHONPATH. pil-fw (``python -P``) then runs the same Python
    autopilot, and its kernels as compiled or not (docs/architecture.md), as --link inproc
    would here, from whatever folder pil-run was started in: the installed package's under the
    installed pil-run, a source tree's under tests and PYTHONPATH=."""
    import firmware_stub

    first = str(Path(firmware_stub.__file__).resolve().parents[1])
    return dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, (
        first, os.environ.get("PYTHONPATH")))))


class FirmwareProcess:
    """A pil-fw child process: started, watched, stopped. Its first stdout line says where it
    listens; its stderr goes to the run folder."""

    START_TIMEOUT = 20.0

    def __init__(self, argv: list[str], log_file: Path | None) -> None:
        try:
            self.log = open(log_file, "wb") if log_file else subprocess.DEVNULL
        except OSError as err:
            raise StorageError(f"cannot write {log_file}: {err.strerror}") from None
        self.log_file = log_file
        try:
            self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                         stderr=self.log, env=firmware_env())
        except OSError as err:
            raise LinkError(f"cannot start the loopback firmware: {err}") from None
        self.banner = self._read_banner()

    def _read_banner(self) -> str:
        deadline = time.monotonic() + self.START_TIMEOUT
        out = self.proc.stdout
        while time.monotonic() < deadline:
            r, _, _ = select.select([out], [], [], 0.1)
            if r:
                line = out.readline().decode(errors="replace").strip()
                if line:
                    return line
            if self.proc.poll() is not None:
                raise LinkError(f"the loopback firmware exited at start (status "
                                f"{self.proc.returncode}): {self.stderr_tail()}")
        self.stop()
        raise LinkError(f"the loopback firmware did not start within {self.START_TIMEOUT:g} s")

    def stderr_tail(self) -> str:
        if not self.log_file:
            return ""
        try:
            if hasattr(self.log, "flush"):
                self.log.flush()
            lines = Path(self.log_file).read_text(errors="replace").strip().splitlines()
            return lines[-1] if lines else "(no message)"
        except OSError:
            return "(no message)"

    def alive(self) -> bool:
        return self.proc.poll() is None

    def exit_text(self) -> str:
        code = self.proc.poll()
        if code is None:
            return ""
        how = f"killed by signal {-code}" if code < 0 else f"exit status {code}"
        tail = self.stderr_tail()
        return f"{how}: {tail}" if tail and tail != "(no message)" else how

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=3.0)
        if self.proc.stdout:
            self.proc.stdout.close()
        if hasattr(self.log, "close"):
            self.log.close()
