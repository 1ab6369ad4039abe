"""What both ends of the link refuse, how they pack a frame, and MAVLink 2 message signing, shared
by the autopilot and the bench: the key file and pymavlink's ``MAVLink.signing`` set up the same
way on both sides.

A key file holds the 32-byte secret as 64 hexadecimal digits (whitespace ignored), e.g. made with
``python -c "import secrets; print(secrets.token_hex(32))" > link.key``. Both sides sign every
message they send and accept only messages signed with the key, with a timestamp newer than the
last one seen from that sender (pymavlink's replay check); unsigned messages are refused.
"""

from __future__ import annotations

import hashlib
import time

KEY_BYTES = 32
EPOCH_2015 = 1420070400  # MAVLink signing timestamps count 10 us units from 2015-01-01 UTC


class SigningKeyError(ValueError):
    """A key file that cannot be used; the message says why."""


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
        if hashlib.sha256(key + bytes(msgbuf[:-6])).digest()[:6] != bytes(msgbuf[-6:]):
            return False
        return check(msgbuf, src_system, src_component)

    mav.check_signature = check_signature


def classify_bad(msg, key: bytes | None = None) -> str:
    """Why pymavlink refused a frame (a BAD_DATA message): the name of a rejection counter.
    With the key, a frame whose signature is right but whose timestamp is not newer than the
    last one seen is told apart ("replayed") from one signed with another key."""
    reason = getattr(msg, "reason", "") or ""
    data = getattr(msg, "data", b"") or b""
    if reason == "Bad prefix":
        return "garbage_bytes"
    if data and data[0] == 0xFE:
        return "mavlink1"
    if reason == "Invalid signature":
        if not (len(data) > 2 and data[2] & 0x01):
            return "unsigned"
        if key is not None and len(data) > 13 and \
                hashlib.sha256(key + bytes(data[:-6])).digest()[:6] == bytes(data[-6:]):
            return "replayed"
        return "bad_signature"
    return "bad_frames"


def refusal(msg, key: bytes | None = None) -> tuple[str, int] | None:
    """Whether a parsed message must be refused whoever sent it, as (counter, count): a frame
    pymavlink could not take (BAD_DATA, garbage counted in bytes), a message of another dialect
    (pymavlink skips the CRC and signature check of unknown ids), or MAVLink 1 (both sides speak
    MAVLink 2 only). None for a message to look at."""
    mtype = msg.get_type()
    if mtype == "BAD_DATA":
        return classify_bad(msg, key), (len(msg.data) if msg.reason == "Bad prefix" else 1)
    if mtype.startswith("UNKNOWN_"):
        return "unknown_message", 1
    if msg.get_msgbuf()[0] == 0xFE:
        return "mavlink1", 1
    return None


def frame(msg, mav) -> bytes:
    """``msg`` packed as pymavlink's MAVLink.send() packs it: with ``mav``'s sequence number, which
    then advances. pack() alone leaves it, so every frame would carry seq 0 and a receiver that
    counts gaps (PX4, QGroundControl, mavutil) would see 255 frames lost before each one."""
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return buf


def repack(data: bytes, mav) -> bytes:
    """The frames in ``data`` packed again by ``mav``: a fresh sequence number and, when it signs,
    a fresh signature. A signed frame sent twice is refused as a replay, so a re-sent step (host)
    or a re-sent answer (autopilot) must go out this way."""
    from pymavlink.dialects.v20 import common as mavlink

    reader = mavlink.MAVLink(None)  # no key: reads our own frames without checking them
    return b"".join(frame(msg, mav) for msg in reader.parse_buffer(data) or ()
                    if msg.get_type() != "BAD_DATA")


def drop_partial(mav) -> int:
    """Forget the bytes of a frame still incomplete in ``mav``'s receive buffer; how many.

    Called when the line has gone quiet with a frame half-read: it is garbage (a write carries
    whole frames), and keeping it could make the parser swallow the next good frames, over and
    over when the same frames are re-sent (a periodic mis-synchronisation found by the tests).
    The signing state (replay timestamps) is kept."""
    n = len(mav.buf) - mav.buf_index
    if n:
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = 8  # pymavlink's initial value: a v1 header and CRC
    return n
