"""Builds the C firmware with gcc. Today: the core (firmware/core) as a host shared library for
the binding (firmware/binding.py), into a cache directory keyed by a hash of everything that goes
into it, so a changed source, parameter set or compiler rebuilds it and nothing else does. Beside
the firmware's float build, a diagnostic double build of the same source (fw_double.h) lets the
tests tell a porting error from float32's rounding.

The pieces another build reuses: ``CORE_SOURCES`` (the core's C files), ``C_FLAGS`` (the language
and warning flags every build of the core uses), ``generate`` (the parameter header from
firmware_stub's sets), ``find_tool`` and ``compile_c``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from mavhil.cache import cache_root

from . import gen_params

CORE_DIR = Path(__file__).resolve().parent / "core"
CORE_SOURCES = ("fw_core.c", "fw_scalar.c", "fw_differentiators.c", "fw_observers.c",
                "fw_attitude_reference.c", "fw_estimator.c", "fw_mixer.c",
                "fw_fcs1_px4.c", "fw_fcs2_anftsmc.c", "fw_fcs3_ibsmc.c", "fw_fcs4.c")
# C99, float32 throughout: constants are float (the sources write no f suffix), no fused
# multiply-add (so every compiler and the Cortex-M4F round the same operations), and any silent
# promotion to double is an error.
C_FLAGS = ("-std=c99", "-fsingle-precision-constant", "-ffp-contract=off", "-Wall", "-Wextra",
           "-Wdouble-promotion", "-Werror")
# The diagnostic build: every float a double, literals as written (firmware/core/fw_double.h).
DOUBLE_FLAGS = ("-std=c99", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-include",
                "fw_double.h")
PRECISIONS = {"float": C_FLAGS, "double": DOUBLE_FLAGS}
HOST_LIB_FLAGS = ("-O2", "-fPIC", "-shared")
HOST_LIB_NAME = "libfwcore.so"


class ToolchainMissing(RuntimeError):
    """The compiler is not installed: tests skip on it outside CI and fail under CI=true."""


class BuildError(RuntimeError):
    """The compiler ran and failed; the message is its first error line, ``output`` all of it."""

    def __init__(self, message: str, output: str = "") -> None:
        super().__init__(message)
        self.output = output


def find_tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise ToolchainMissing(f"{name} not found on PATH: install it to build the C firmware "
                               f"(Debian: apt-get install {name})")
    return path


def generate(out_dir: Path) -> list[Path]:
    """The parameter header and its source (fw_params.h, fw_params.c) into ``out_dir``."""
    return gen_params.write(out_dir)


def compile_c(cc: str, flags: Sequence[str], sources: Sequence[Path],
              include_dirs: Sequence[Path], out: Path, libs: Sequence[str] = ()) -> None:
    cmd = [cc, *flags, *(f"-I{d}" for d in include_dirs), *map(str, sources), "-o", str(out),
           *libs]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        text = proc.stderr or proc.stdout
        first = next((ln for ln in text.splitlines() if "error" in ln), text.strip()[:200])
        raise BuildError(f"{Path(cc).name} failed building {out.name}: {first}", text)


def _key(cc: str, flags: Sequence[str], files: dict[str, bytes]) -> str:
    h = hashlib.sha256()
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    for part in (cc, version, *flags):
        h.update(part.encode() + b"\0")
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name] + b"\0")
    return h.hexdigest()[:20]


def host_library(precision: str = "float") -> Path:
    """The core as a host shared library (built unless the cache has this exact one): the
    firmware ("float") or its diagnostic double build ("double")."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    cc = find_tool("gcc")
    flags = (*PRECISIONS[precision], *HOST_LIB_FLAGS)
    files = {p.name: p.read_bytes() for p in sorted(CORE_DIR.glob("*.[ch]"))}
    files.update((n, t.encode()) for n, t in gen_params.render().items())
    out_dir = cache_root() / f"core-host-{precision}-{_key(cc, flags, files)}"
    lib = out_dir / HOST_LIB_NAME
    if lib.exists():
        return lib
    out_dir.mkdir(parents=True, exist_ok=True)
    # Built beside its final name and renamed into place: concurrent builds (parallel flights)
    # never load a half-written library.
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        gen = generate(Path(tmp))
        sources = [CORE_DIR / s for s in CORE_SOURCES] + [p for p in gen if p.suffix == ".c"]
        built = Path(tmp) / HOST_LIB_NAME
        compile_c(cc, flags, sources, [CORE_DIR, Path(tmp)], built, ["-lm"])
        os.replace(built, lib)
    return lib
