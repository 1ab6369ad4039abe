"""The C firmware (firmware/) as the bench launches it: built, or found in the build cache, by
``python -m firmware.build_platform`` in a process of its own (the bench never imports
firmware/), and told apart from the Python loopback autopilot in run.json.

``--firmware python`` (the default) starts pil-fw (firmware_stub); ``c`` the same autopilot as
C for the host, with the same flags, on udp or serial; ``qemu`` the C for the Cortex-M4F under
qemu-system-arm (the ``qemu`` transport)."""

from __future__ import annotations

import json
import subprocess
import sys

from ..errors import LinkError

FIRMWARES = ("python", "c", "qemu")
IMPL = {"python": "python", "c": "c-host", "qemu": "c-qemu"}  # the identity STATUSTEXT's word


def build(product: str) -> dict:
    """{"path", "size"} of the host executable ("host") or the target image ("target"); a
    LinkError with the build's one-line reason (no toolchain, image too big)."""
    proc = subprocess.run([sys.executable, "-m", "firmware.build_platform", product, "--json"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        lines = (proc.stderr or proc.stdout).strip().splitlines()
        raise LinkError(lines[-1] if lines else f"building the C firmware ({product}) failed")
    return json.loads(proc.stdout)


def host_program() -> tuple[str, ...]:
    """The command that starts pil-fw in C (the flags follow, as for pil-fw)."""
    return (build("host")["path"],)
