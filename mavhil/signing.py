"""MAVLink 2 message signing, shared by the autopilot and the bench: the key file and pymavlink's
``MAVLink.signing`` set up the same way on both sides.

A key file holds the 32-byte secret as 64 hexadecimal digits (whitespace ignored), e.g. made
with ``python -c "from mavhil.signing import new_key; print(new_key())" > link.key``. Both
sides sign every message they send and accept only messages signed with the key, with a
timestamp newer than the last one seen from that sender (pymavlink's replay check); unsigned
messages are refused.
"""

from __future__ import annotations

import hashlib
import secrets
import time

KEY_BYTES = 32
EPOCH_2015 = 1420070400  # MAVLink signing timestamps count 10 us units from 2015-01-01 UTC


class SigningKeyError(ValueError):
    """A key file that cannot be used; the message says why."""


def new_key() -> str:
    """A fresh random key, as the 64 hexadecimal digits a key file holds."""
    return secrets.token_hex(KEY_BYTES)


def load_key(path: str) -> bytes:
    try:
        with open(path, "rb") as fh:
            raw = fh.read(4096)
    except OSError as err:
        raise SigningKeyError(f"cannot read signing key file {path}: {err.strerror}") from None
    text = b"".join(raw.split())
    try:
        key = bytes.fromhex(text.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        key = b""
    if len(key) != KEY_BYTES:
        raise SigningKeyError(f"signing key file {path} must hold {KEY_BYTES} bytes as "
                        f"{2 * KEY_BYTES} hexadecimal digits")
    return key


def _refuse_unsigned(_mav, _msg_id) -> bool:
    return False


def enable(mav, key: bytes, link_id: int = 0) -> None:
    """Sign what ``mav`` packs and refuse what it parses unless signed with ``key``."""
    s = mav.signing
    s.secret_key = key
    s.link_id = link_id
    s.sign_outgoing = True
    s.allow_unsigned_callback = _refuse_unsigned
    s.timestamp = int((time.time() - EPOCH_2015) * 100_000)
    # pymavlink's check_signature records a frame's timestamp as the sender's latest *before*
    # it checks the signature, so one forged frame with a far-future timestamp would make every
    # later genuine frame of that sender look like a replay. Check the signature first.
    check = mav.check_signature

    def check_signature(msgbuf, src_system, src_component):
        if not signed_with(key, msgbuf):
            return False
        return check(msgbuf, src_system, src_component)

    mav.check_signature = check_signature


def signed_with(key: bytes, frame: bytes) -> bool:
    """Whether a signed MAVLink 2 frame's signature (its last 6 bytes) is ``key``'s, whatever its
    timestamp."""
    return hashlib.sha256(key + bytes(frame[:-6])).digest()[:6] == bytes(frame[-6:])
