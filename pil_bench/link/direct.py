"""direct: the loopback autopilot in this process, handed the values of the HIL messages without
their bytes: the fast flights of a campaign.

Every value crosses as the wire would carry it: each message's fields go through that message's
own payload layout (pymavlink's ``unpacker``, the struct every frame is packed with and parsed
from), so an int stays the int, a float32 field is rounded to float32, an array is flattened and
regrouped as a frame's decoding regroups it. The autopilot's answer (the 16 controls of
HIL_ACTUATOR_CONTROLS, the internals of DEBUG_FLOAT_ARRAY) is rounded to float32 the same way.
What is skipped is what carries no value: framing, CRC, sequence numbers, the parser's byte loop
and the link's frames in the tlog (there are no bytes to log: it holds the vehicle's stream
alone, pil_bench.vehicle.TlogStream). tests/test_direct.py flies the same flights over
``inproc`` (every byte as pymavlink's, through mavhil.codec) and here and compares every row bit
for bit.

No faults and no signing here (both act on bytes); the bench refuses them with this link.
"""

from __future__ import annotations

from ..errors import LinkError
from .inproc import InprocLink


class DirectLink(InprocLink):
    """The in-process autopilot (InprocLink's), spoken to by a ``DirectSession``, never in
    bytes."""

    name = "direct"
    carries_bytes = False

    def send(self, data: bytes) -> None:
        raise LinkError("--link direct carries no bytes")

    def session(self, recorder, answer_timeout: float, retries: int,
                signing_key: bytes | None = None, rate: float = 25.0, signing_stamps=None):
        if signing_key is not None:
            raise LinkError("--link direct carries no bytes to sign: use --link inproc")
        from .direct_session import DirectSession  # the bench's codec and session: at first use

        return DirectSession(self, recorder, rate)
