"""Transports, one file each, one registry line each."""

from __future__ import annotations

from ..errors import ConfigError
from .base import FirmwareSpec, Link
from .direct import DirectLink
from .inproc import InprocLink
from .qemu import QemuLink
from .serial import SerialLink
from .tcp import TcpLink
from .udp import UdpLink

REGISTRY: dict[str, type[Link]] = {
    "inproc": InprocLink,
    "direct": DirectLink,
    "udp": UdpLink,
    "serial": SerialLink,
    "tcp": TcpLink,  # PX4 SITL's simulator link: the bench listens, PX4 connects
    "qemu": QemuLink,
}


def make_link(name: str, **options) -> Link:
    try:
        cls = REGISTRY[name]
    except KeyError:
        raise ConfigError("--link", f"unknown transport {name!r}; known: "
                          f"{', '.join(REGISTRY)}") from None
    return cls(**options)


__all__ = ["FirmwareSpec", "Link", "REGISTRY", "make_link"]
