"""serial: MAVLink over a serial port with pyserial. A real Pixhawk is ``--external --device
/dev/ttyACM0 --baud 921600``; without ``--external`` the bench starts the loopback firmware on one
end of a pseudo-terminal cable (two pty pairs joined by a relay thread) and flies the other end,
so both sides open a real tty with pyserial, as over USB."""

from __future__ import annotations

import errno
import os
import select
import threading
import tty

from mavhil.ports import wait_readable

from ..errors import LinkError
from .base import FirmwareProcess, FirmwareSpec, Link


class PtyCable:
    """Two pseudo-terminals whose masters are joined: bytes written to one end's tty come out of
    the other's. The relay runs in a daemon thread until ``close``."""

    def __init__(self) -> None:
        self.ma, self.sa = os.openpty()
        self.mb, self.sb = os.openpty()
        for fd in (self.sa, self.sb):
            tty.setraw(fd)  # no echo, no line discipline, before either side opens its end
        self.ends = (os.ttyname(self.sa), os.ttyname(self.sb))
        self.rpipe, self.wpipe = os.pipe()
        self.thread = threading.Thread(target=self._relay, name="pty-cable", daemon=True)
        self.thread.start()

    def _relay(self) -> None:
        route = {self.ma: self.mb, self.mb: self.ma}
        while True:
            r, _, _ = select.select([self.ma, self.mb, self.rpipe], [], [])
            if self.rpipe in r:
                return
            for src in r:
                try:
                    data = os.read(src, 65536)
                except OSError:  # the other side closed its end: nothing to carry
                    continue
                if data:
                    try:
                        os.write(route[src], data)
                    except OSError:
                        pass

    def close(self) -> None:
        os.write(self.wpipe, b"x")
        self.thread.join(timeout=2.0)
        for fd in (self.ma, self.sa, self.mb, self.sb, self.rpipe, self.wpipe):
            try:
                os.close(fd)
            except OSError:
                pass


# What to check when a serial port cannot be opened, whatever the cause named first.
CHECK = ("check the device list (ls /dev/ttyACM* /dev/ttyUSB* /dev/serial/by-id/), that you may "
         "read and write it (ls -l {device}; the group dialout on Debian/Ubuntu, uucp on Arch), "
         "and that no other program holds it (QGroundControl, MAVProxy, ModemManager; fuser "
         "{device})")


def open_failure(device: str, err: Exception) -> str:
    """One line: why ``device`` could not be opened (pyserial's or the system's reason, said
    once) and what to check."""
    code = getattr(err, "errno", None)
    if "exclusively lock" in str(err) or code == errno.EBUSY:
        why = "it is held by another program"
    elif code is not None:
        why = os.strerror(code).lower()
    else:
        why = str(err)
    return f"cannot open serial port {device}: {why}; " + CHECK.format(device=device)


class SerialLink(Link):
    name = "serial"
    stream = True

    def __init__(self, device: str | None = None, baud: int = 921600, **_options) -> None:
        self.device = device
        self.baud = baud
        self.serial = None
        self.cable: PtyCable | None = None
        self.firmware: FirmwareProcess | None = None

    def open(self, firmware: FirmwareSpec | None) -> None:
        import serial

        if firmware is not None:
            self.cable = PtyCable()
            host_end, fw_end = self.cable.ends
            self.device = host_end
            self.firmware = FirmwareProcess(
                firmware.argv("--link", "serial", "--device", fw_end, "--baud", str(self.baud)),
                firmware.log_file)
        elif not self.device:
            raise LinkError("--external --link serial needs --device, e.g. /dev/ttyACM0")
        try:
            self.serial = serial.Serial(self.device, self.baud, timeout=0, write_timeout=1.0,
                                        exclusive=True)
        except (serial.SerialException, OSError) as err:
            raise LinkError(open_failure(self.device, err)) from None

    def describe(self) -> str:
        return f"serial {self.device} at {self.baud} baud"

    def source(self) -> str:
        return str(self.device)

    def send(self, data: bytes) -> None:
        import serial

        try:
            self.serial.write(data)
        except (serial.SerialException, OSError) as err:
            raise LinkError(f"serial write to {self.device} failed: {err}") from None

    def recv(self, timeout: float) -> bytes:
        import serial

        try:
            if not wait_readable(self.serial.fileno(), max(timeout, 0.0)):
                return b""
            return self.serial.read(self.serial.in_waiting or 1)
        except (serial.SerialException, OSError, ValueError, TypeError) as err:
            raise LinkError(f"serial port {self.device} failed or went away: {err}") from None

    def peer_alive(self) -> bool:
        return self.firmware is None or self.firmware.alive()

    def close(self) -> None:
        if self.serial is not None:
            self.serial.close()
            self.serial = None
        if self.firmware is not None:
            self.firmware.stop()
        if self.cable is not None:
            self.cable.close()
