"""MAVLink 2 message signing, shared by the autopilot and the bench: the key file and pymavlink's
``MAVLink.signing`` set up the same way on both sides.

A key file holds the 32-byte secret as 64 hexadecimal digits (whitespace ignored), made with
``pil-keygen link.key`` (mavhil.keygen: mode 0600, never written over unasked). Both
sides sign every message they send and accept only messages signed with the key, with a
timestamp newer than the last one seen from that sender (pymavlink's replay check); unsigned
messages are refused.

A fresh receiver accepts a new sender's timestamps up to a minute old (MAVLink signing,
"Timestamp handling"), so frames recorded a moment ago would pass again. Each side therefore
keeps, beside the key file, its own last timestamp and the last timestamp of every stream
(link id, system, component) it accepted (``SigningStamps``), loads them when it starts and
saves them once a minute and when it stops: a recording played back to a later session is
refused as replayed.
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import time
from pathlib import Path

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


SAVE_PERIOD_S = 60.0  # the signing spec: store the timestamp at least once a minute


class SigningStamps:
    """The signing timestamps one side (system ``sysid``) persists beside its key file, in
    ``<key file>.<sysid>.stamps`` (JSON): its own last timestamp and the last one of each
    stream it accepted. Stamps kept for another key are ignored (a new key starts afresh); a
    file that cannot be read is refused (SigningKeyError), never silently replaced, for that
    would reopen the window a replay needs. ``error`` says why the last save failed, if it did
    (a read-only folder): the run goes on, without the protection across sessions."""

    def __init__(self, key_path: str, key: bytes, sysid: int) -> None:
        self.path = Path(f"{key_path}.{sysid}.stamps")
        # names the key without revealing it: the file may be read by others
        self.key_id = hashlib.sha256(b"mavhil signing stamps" + key).hexdigest()[:16]
        self.error: str | None = None
        self.saved_at = 0.0

    def load(self) -> tuple[int, dict[tuple[int, int, int], int]]:
        """(own last timestamp, {stream: last timestamp}); (0, {}) if none were kept."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return 0, {}
        except (OSError, UnicodeDecodeError) as err:
            raise SigningKeyError(f"cannot read signing timestamps {self.path}: {err}") from None
        try:
            data = json.loads(text)
            if data.get("key") != self.key_id:
                return 0, {}
            own = int(data["timestamp"])
            streams = {tuple(int(x) for x in k.split(",")): int(v)
                       for k, v in data["streams"].items()}
            if any(len(k) != 3 for k in streams):
                raise ValueError("a stream is not link,system,component")
        except (ValueError, TypeError, KeyError, AttributeError) as err:
            raise SigningKeyError(f"signing timestamps {self.path} are unreadable ({err}); "
                                  f"delete the file to start afresh (and accept, for a minute, "
                                  f"recordings of an earlier session)") from None
        return own, streams

    def apply(self, tx, rx) -> None:
        """Start ``tx`` (the MAVLink object that signs) after every timestamp it ever sent, and
        make ``rx`` (the one that checks; may be ``tx``) refuse what it accepted before."""
        own, streams = self.load()
        tx.signing.timestamp = max(tx.signing.timestamp, own + 1)
        rx.signing.timestamp = max(rx.signing.timestamp, tx.signing.timestamp)
        for stream, stamp in streams.items():
            rx.signing.stream_timestamps[stream] = max(
                stamp, rx.signing.stream_timestamps.get(stream, 0))

    def save(self, tx, rx) -> bool:
        """Write the timestamps now held (merged with the file's, which another session with
        the same key may have moved on); False, with ``error`` set, if it cannot."""
        self.saved_at = time.monotonic()
        try:
            own, streams = self.load()
        except SigningKeyError as err:
            self.error = str(err)
            return False
        for stream, stamp in rx.signing.stream_timestamps.items():
            streams[stream] = max(stamp, streams.get(stream, 0))
        data = {"key": self.key_id, "timestamp": max(own, tx.signing.timestamp),
                "streams": {",".join(map(str, k)): v for k, v in sorted(streams.items())}}
        tmp = self.path.with_name(self.path.name + f".{os.getpid()}.tmp")
        try:
            tmp.write_text(json.dumps(data) + "\n", encoding="utf-8")
            os.replace(tmp, self.path)  # never a half-written file
        except OSError as err:
            self.error = f"signing timestamps not saved to {self.path}: {err.strerror or err}"
            try:
                tmp.unlink()
            except OSError:
                pass
            return False
        self.error = None
        return True

    def due(self) -> bool:
        return time.monotonic() - self.saved_at >= SAVE_PERIOD_S
