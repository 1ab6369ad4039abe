"""The parameters an autopilot reports it flies (docs/link.md, "Parameters"), over MAVLink's
parameter protocol: after the handshake the host sends PARAM_REQUEST_LIST; the autopilot sends
one STATUSTEXT naming itself (``identity_text``) and one PARAM_VALUE per entry of
``param_list``; missing indices are asked again with PARAM_REQUEST_READ; PARAM_SET, before the
first HIL_SENSOR only, is answered with PARAM_VALUE holding the value now in force."""

from __future__ import annotations

import struct

from . import mavlink

FCS_ID = "FW_FCS_ID"  # index of the controller in the sorted registry (fcs1 = 0, fcs2 = 1, ...)
RATE_HZ = "FW_RATE_HZ"  # the control rate the autopilot was started with
PARAM_TYPE = mavlink.MAV_PARAM_TYPE_REAL32  # every value travels as float32
PARAM_ID_LEN = 16  # PARAM_VALUE.param_id is char[16], NUL-padded
IMPLS = ("python", "c-host", "c-qemu")
IDENTITY = "pil-fw"  # first word of the STATUSTEXT


def param_list(params: dict[str, float], fcs_id: int, rate_hz: float) -> list[tuple[str, float]]:
    """What an autopilot reports, index by index: its controller's parameters in the order of
    their parameter set, then FW_FCS_ID and FW_RATE_HZ. param_count is its length."""
    long = [k for k in params if len(k) > PARAM_ID_LEN]
    if long:
        raise ValueError(f"parameter names longer than {PARAM_ID_LEN} characters cannot travel "
                         f"as param_id: {', '.join(long)}")
    return list(params.items()) + [(FCS_ID, float(fcs_id)), (RATE_HZ, float(rate_hz))]


def identity_text(controller: str, param_set: str, impl: str) -> str:
    """The autopilot's STATUSTEXT (severity INFO): "pil-fw <controller> <param_set> <impl>"."""
    if impl not in IMPLS:
        raise ValueError(f"impl must be one of {', '.join(IMPLS)}, got {impl!r}")
    return f"{IDENTITY} {controller} {param_set} {impl}"


def parse_identity(text: str) -> dict | None:
    """{"controller", "param_set", "impl"} of an identity STATUSTEXT; None for any other text."""
    words = text.split()
    if len(words) != 4 or words[0] != IDENTITY:
        return None
    return dict(zip(("controller", "param_set", "impl"), words[1:]))


def char_field(raw: str | bytes) -> str:
    """A char[N] field as text (param_id, STATUSTEXT's text): pymavlink gives str or bytes,
    NUL-padded unless every character is used."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0]


def float32_decimal(value: float) -> float:
    """The shortest decimal that float32 rounds to the same value as ``value``: how a
    PARAM_VALUE is written down (0.012 stays 0.012, not 0.012000000104308128)."""
    if value != value or value in (float("inf"), float("-inf")):
        return value
    want = struct.pack("<f", value)
    held = struct.unpack("<f", want)[0]
    for digits in range(1, 10):  # 9 significant digits always identify a float32
        text = f"{held:.{digits}g}"
        try:
            if struct.pack("<f", float(text)) == want:
                return float(text)
        except OverflowError:  # rounded past float32's largest value: not this one
            continue
    return held
