"""How both ends of the link pack a frame, pack it again, and refuse one: every byte through
pymavlink (MAVLink 2, common dialect)."""

from __future__ import annotations

from . import mavlink
from .signing import signed_with

STATUSTEXT_LEN = 50  # STATUSTEXT.text is char[50]


def statustext(severity: int, text: str, text_id: int) -> list:
    """``text`` as STATUSTEXT messages, as PX4 sends one (src/modules/mavlink/streams/
    STATUSTEXT.hpp): up to 50 bytes in one message, a longer text in chunks of 50 bytes of one
    ``id`` and rising ``chunk_seq``, the last shorter (MAVLink's STATUSTEXT id and chunk_seq: a
    receiver joins a chunk of 50 with the next of its id)."""
    raw = text.encode()
    return [mavlink.MAVLink_statustext_message(severity, raw[at:at + STATUSTEXT_LEN], text_id, seq)
            for seq, at in enumerate(range(0, max(len(raw), 1), STATUSTEXT_LEN))]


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
        if key is not None and len(data) > 13 and signed_with(key, data):
            return "replayed"
        return "bad_signature"
    return "bad_frames"


def refusal(msg, key: bytes | None = None) -> tuple[str, int] | None:
    """Whether a parsed message must be refused whoever sent it, as (counter, count): a frame
    pymavlink could not take (BAD_DATA, garbage counted in bytes), a message of another dialect
    (pymavlink skips the CRC and signature check of unknown ids), or MAVLink 1 (both sides speak
    MAVLink 2 only). None for a message to look at."""
    if isinstance(msg, tuple):  # a mavhil.codec.StepMessage: a whole MAVLink 2 frame of the
        return None  # contract's, read by the codec's fast path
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
