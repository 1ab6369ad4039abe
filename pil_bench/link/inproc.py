"""inproc: the firmware endpoint in this process, fed the same MAVLink bytes (model-in-the-loop)."""

from __future__ import annotations

import os

from mavhil.signing import SigningKeyError, SigningStamps, load_key

from ..errors import LinkError
from .base import FirmwareSpec, Link


class InprocLink(Link):
    name = "inproc"
    answers_in_send = True

    def __init__(self, **_options) -> None:
        self.endpoint = None
        self.pending: list[bytes] = []

    def open(self, firmware: FirmwareSpec | None) -> None:
        if firmware is None:
            raise LinkError("--link inproc runs the loopback firmware in this process; "
                            "--external needs --link udp or serial")
        from firmware_stub.airframe import Airframe
        from firmware_stub.endpoint import Endpoint
        from mavhil.contract import FW_SYSID  # with pymavlink: when a run starts, not at --help

        key = stamps = None
        try:  # as pil-fw refuses it at start: a value the controller cannot take
            if firmware.signing_key is not None:
                key = load_key(str(firmware.signing_key))
                stamps = SigningStamps(str(firmware.signing_key), key, FW_SYSID)
            self.endpoint = Endpoint(Airframe.from_mapping(firmware.airframe),
                                     firmware.controller, 1.0 / firmware.rate, firmware.param_set,
                                     firmware.overrides, internals=firmware.internals,
                                     signing_key=key, signing_stamps=stamps)
        except (ValueError, SigningKeyError) as err:
            raise LinkError(f"the loopback firmware refused to start: {err}") from None

    def autopilot_pid(self) -> int:
        return os.getpid()  # the endpoint is an object of this process

    def send(self, data: bytes) -> None:
        reply = self.endpoint.receive(data)
        if reply:
            self.pending.append(reply)

    def recv(self, timeout: float) -> bytes:
        if not self.pending:
            return b""
        out = b"".join(self.pending)
        self.pending.clear()
        return out

    def close(self) -> None:
        if self.endpoint is not None:  # kept: run.json reads what it counted
            self.endpoint.save_stamps()
