"""qemu: the C firmware on an emulated Cortex-M4F, QEMU's netduinoplus2 (STM32F405), in lockstep.

The image is built or found in the build cache (``python -m firmware.build_platform target``).
QEMU runs it with ``-icount`` (one virtual clock step per guest instruction: the guest is
deterministic and SysTick counts instructions) and semihosting, which carries the guest's
command line (the same flags as pil-fw's), its files (airframe, signing key) and its exit
status. The link is QEMU's stdin and stdout, moved by the guest either with semihosting reads
and writes (channel ``semihosting``, the default: a block per call) or through USART1 (channel
``usart``: QEMU's UART takes one byte per turn of its event loop). QEMU's stderr, where the
guest writes its diagnostics, is the run's firmware.log. Closing the link closes the guest's
stdin: it writes its summary and exits; a guest that does not is stopped.

Per step the guest reports the instructions it spent parsing, in the control law and packing
(DEBUG_FLOAT_ARRAY ``mavhil.contract.BUDGET_ARRAY``, docs/link.md); the bench logs them as
``BUDGET_COLUMNS`` and ``budget_summary`` gives run.json their percentiles and the load they
imply at 168 MHz."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

from mavhil.ports import wait_readable

from ..errors import LinkError
from .base import FirmwareSpec, Link
from .cfirmware import build

CHANNELS = ("semihosting", "usart")
ICOUNT_SHIFT = 3  # 8 ns of virtual time per instruction: SysTick (168 MHz) ticks 1.344 per one
BUDGET_COLUMNS = ("instr_parse", "instr_control", "instr_pack")
CPU_HZ = 168e6  # the STM32F405's (and Pixhawk 1's) clock
STOP_WAIT_S = 3.0


def qemu_argv(image: str, guest_argv: list[str], channel: str) -> list[str]:
    """qemu-system-arm's command line for the image and the guest's own arguments."""
    for arg in guest_argv:
        if " " in arg:  # semihosting joins the arguments with spaces
            raise LinkError(f"the QEMU guest's command line cannot carry a space: {arg!r} "
                            f"(use a run folder whose path has none)")
    semi = ",".join(["enable=on", "target=native"]
                    + [f"arg={a.replace(',', ',,')}" for a in guest_argv])
    cmd = ["qemu-system-arm", "-M", "netduinoplus2", "-display", "none", "-monitor", "none",
           "-icount", f"shift={ICOUNT_SHIFT},align=off", "-semihosting-config", semi,
           "-kernel", image]
    if channel == "usart":
        return cmd + ["-chardev", "stdio,id=link,signal=off", "-serial", "chardev:link"]
    return cmd + ["-serial", "null"]


class QemuLink(Link):
    name = "qemu"
    stream = True  # a byte stream, as a serial line

    def __init__(self, qemu_channel: str = "semihosting", baud: int = 921600,
                 **_options) -> None:
        if qemu_channel not in CHANNELS:
            raise LinkError(f"--qemu-channel must be one of {', '.join(CHANNELS)}, got "
                            f"{qemu_channel!r}")
        self.channel = qemu_channel
        self.baud = baud
        self.proc: subprocess.Popen | None = None
        self.log = None
        self.log_file: Path | None = None
        self.image: dict | None = None
        self.argv: list[str] = []

    def open(self, firmware: FirmwareSpec | None) -> None:
        if firmware is None:
            raise LinkError("--link qemu starts the firmware image itself; --external needs "
                            "--link udp or serial")
        if shutil.which("qemu-system-arm") is None:
            raise LinkError("qemu-system-arm not found on PATH (Debian: apt-get install "
                            "--no-install-recommends qemu-system-arm)")
        self.image = build("target")
        spec = FirmwareSpec(**{**firmware.__dict__, "program": ("pil-fw",)})
        guest = spec.argv("--link", self.channel, "--baud", str(self.baud))
        self.argv = qemu_argv(self.image["path"], guest, self.channel)
        self.log_file = firmware.log_file
        self.log = open(self.log_file, "wb") if self.log_file else subprocess.DEVNULL
        try:  # a session of its own: the terminal's Ctrl-C reaches the bench, which stops it
            self.proc = subprocess.Popen(self.argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=self.log, bufsize=0, start_new_session=True)
        except OSError as err:
            raise LinkError(f"cannot start qemu-system-arm: {err}") from None

    def describe(self) -> str:
        return f"qemu netduinoplus2 over {self.channel}"

    def send(self, data: bytes) -> None:
        try:
            os.write(self.proc.stdin.fileno(), data)
        except OSError as err:
            raise LinkError(f"the QEMU guest's input failed ({self.peer_exit() or err})") \
                from None

    def recv(self, timeout: float) -> bytes:
        fd = self.proc.stdout.fileno()
        if not wait_readable(fd, max(timeout, 0.0)):
            return b""
        data = os.read(fd, 65536)
        if not data:  # QEMU has exited; the session asks peer_alive and says how
            time.sleep(min(timeout, 0.05))
        return data

    def peer_alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def autopilot_pid(self) -> int | None:
        """QEMU's process id: the guest's autopilot runs in it."""
        return self.proc.pid if self.proc is not None else None

    def peer_exit(self) -> str:
        if self.proc is None or self.proc.poll() is None:
            return ""
        code = self.proc.returncode
        how = f"QEMU killed by signal {-code}" if code < 0 else f"QEMU exit status {code}"
        tail = _last_line(self.log_file)
        return f"{how}: {tail}" if tail else how

    def close(self) -> None:
        if self.proc is None:
            return
        try:
            self.proc.stdin.close()  # end of input: the guest writes its summary and exits
        except OSError:
            pass
        try:  # the USART has no end of input: that guest is stopped at once
            self.proc.wait(timeout=STOP_WAIT_S if self.channel == "semihosting" else 0.0)
        except subprocess.TimeoutExpired:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=STOP_WAIT_S)
            except subprocess.TimeoutExpired:  # blocked in a semihosting call: no signal helps
                self.proc.kill()
                self.proc.wait(timeout=STOP_WAIT_S)
        self.proc.stdout.close()
        if hasattr(self.log, "close"):
            self.log.close()

    def firmware_info(self) -> dict:
        """run.json's "firmware": which flew, on what, and the image's size against the chip."""
        return {"impl": "c-qemu", "machine": "netduinoplus2 (STM32F405, Cortex-M4F)",
                "channel": self.channel, "image": self.image["path"] if self.image else None,
                "size": self.image["size"] if self.image else None, "qemu": self.argv}


def budget_summary(cols: dict, rate: float, size: dict | None) -> dict:
    """p50 / p99 / max of the instructions per step, by part and in all, and the load they would
    put on a 168 MHz Cortex-M4 at the control rate if each took one cycle (it does not: the
    figures are instructions, not cycles)."""
    import numpy as np  # here, not at import: naming the transports (pil-run --help) loads none

    parts = {c: np.asarray(cols[c], dtype=float) for c in BUDGET_COLUMNS if c in cols}
    if not parts or not all(len(v) for v in parts.values()):
        return {"unit": "instructions, not cycles", "steps": 0}
    total = sum(parts.values())
    out = {"unit": "instructions, not cycles", "steps": int(np.isfinite(total).sum())}
    for name, v in (*parts.items(), ("instr_total", total)):
        v = v[np.isfinite(v)]
        out[name] = {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)),
                     "max": float(v.max())} if v.size else None
    if out["instr_total"]:
        per_s = out["instr_total"]["max"] * rate
        out["load_at_168mhz"] = {"p50": out["instr_total"]["p50"] * rate / CPU_HZ,
                                 "max": per_s / CPU_HZ, "rate_hz": rate,
                                 "note": "instructions per second over 168e6, as if one "
                                         "instruction took one cycle"}
    if size:
        out["flash_bytes"], out["ram_bytes"] = size["flash_bytes"], size["ram_bytes"]
    return out


def _last_line(path: Path | None) -> str:
    try:
        lines = Path(path).read_text(errors="replace").strip().splitlines() if path else []
    except OSError:
        return ""
    return lines[-1] if lines else ""
