"""The platform's builds (issue 20), beside the core's in firmware/build.py: the MAVLink C
headers (mavgen), newlib's float math routines, pil-fw in C for the host, and the Cortex-M4F
image for QEMU's netduinoplus2, each cached by a hash of its sources and flags.

    python -m firmware.build_platform host|target|headers [--json]
"""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from mavhil.cache import cache_root

from . import gen_params
from .build import (
    C_FLAGS,
    CORE_DIR,
    CORE_SOURCES,
    BuildError,
    ToolchainMissing,
    _key,
    compile_c,
    find_tool,
    generate,
    host_library,
)

# ---- the platform: MAVLink C headers, newlib's float libm, the host pil-fw and the target image

FW_DIR = Path(__file__).resolve().parent
ENDPOINT_DIR = FW_DIR / "endpoint"
HOST_DIR = FW_DIR / "host"
TARGET_DIR = FW_DIR / "target"
ENDPOINT_SOURCES = ("fw_endpoint.c", "fw_mavlink.c", "fw_app.c", "fw_toml.c")
HOST_EXE_NAME = "pil-fw-c"
HOST_EXE_FLAGS = ("-O2",)
# The host's sockets and clocks are double-precision business: its main is not held to float32.
_OS_FLAGS = (*(f for f in C_FLAGS if f not in ("-fsingle-precision-constant",
                                                "-Wdouble-promotion")), *HOST_EXE_FLAGS)
# STM32F405 (QEMU netduinoplus2, the Pixhawk 1's chip family): Cortex-M4F, single-precision FPU.
TARGET_CC = "arm-none-eabi-gcc"
TARGET_ARCH = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")
TARGET_FLAGS = (*TARGET_ARCH, "-O2", "-ffunction-sections", "-fdata-sections",
                "-specs=nano.specs", "-specs=nosys.specs", "-nostartfiles", "-Wl,--gc-sections")
TARGET_IMAGE_NAME = "pil-fw.elf"
FLASH_BYTES = 1024 * 1024  # STM32F405: 1 MB flash
SRAM_BYTES = 128 * 1024  # main SRAM (the 64 KB CCM is not used)
# Debian packages of the tools, named in the error when one is missing
PACKAGES = {"gcc": "gcc", TARGET_CC: "gcc-arm-none-eabi libnewlib-arm-none-eabi",
            "arm-none-eabi-size": "gcc-arm-none-eabi", "arm-none-eabi-nm": "gcc-arm-none-eabi",
            "qemu-system-arm": "qemu-system-arm", "newlib-source": "newlib-source"}

# The float routines the core calls, compiled from one newlib source for the host and the target
# alike, so both round the same way (glibc's and newlib's libm differ in the last bit). These are
# newlib's fdlibm float code (__OBSOLETE_MATH: single precision, no double arithmetic), what its
# Cortex-M4F build links. sqrtf, fabsf and floorf are exact (IEEE 754) on both; they stay the
# compiler's and the C library's.
NEWLIB_TARBALL = Path("/usr/src/newlib/newlib-3.3.0.tar.xz")
NEWLIB_LIBM = ("math/sf_sin.c", "math/sf_cos.c", "math/sf_tan.c", "math/kf_sin.c",
               "math/kf_cos.c", "math/kf_tan.c", "math/ef_rem_pio2.c", "math/kf_rem_pio2.c",
               "math/wf_asin.c", "math/ef_asin.c", "math/wf_atan2.c", "math/ef_atan2.c",
               "math/sf_atan.c", "common/sf_cbrt.c", "math/wf_exp.c", "math/ef_exp.c",
               "math/wf_log.c", "math/ef_log.c",
               "math/wf_pow.c", "math/ef_pow.c", "math/ef_sqrt.c", "common/sf_scalbn.c",
               "common/sf_copysign.c", "common/sf_finite.c", "common/sf_nan.c",
               "math/wf_acos.c", "math/ef_acos.c", "math/wf_sincos.c", "math/wf_hypot.c",
               "math/ef_hypot.c", "common/fdlibm.h")
# What may still come from the host's libm: exact in IEEE 754, the same bits from any library.
EXACT_MATH = frozenset({"sqrtf", "fabsf", "floorf", "ceilf", "truncf", "roundf", "fminf",
                        "fmaxf", "copysignf"})
# Double routines the core must not call (their float twins are what it links).
DOUBLE_MATH = frozenset({"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "cbrt", "exp",
                         "log", "pow", "hypot", "sqrt", "fabs", "floor"})
NEWLIB_IEEEFP = "libc/include/machine/ieeefp.h"
LIBM_FLAGS = ("-std=gnu99", "-O2", "-ffp-contract=off", "-fno-builtin", "-D__OBSOLETE_MATH=1",
              "-D_IEEE_LIBM", "-w")


def _tool(name: str) -> str:
    try:
        return find_tool(name)
    except ToolchainMissing:
        raise ToolchainMissing(f"{name} not found on PATH: install it to build the C firmware "
                               f"(Debian: apt-get install --no-install-recommends "
                               f"{PACKAGES.get(name, name)})") from None


def _build_once(out_dir: Path, product: str, make) -> Path:
    """``out_dir/product``, made by ``make(tmp_dir) -> Path`` unless the cache holds it; built
    in a temporary folder and renamed into place, so concurrent builds never see half a file."""
    target = out_dir / product
    if target.exists():
        return target
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
        built = make(Path(tmp))
        try:
            os.replace(built, target)
        except OSError as e:
            # a folder cannot replace one: a concurrent build of the same key (the same
            # content) renamed its own into place first, and that one stands
            if e.errno not in (errno.ENOTEMPTY, errno.EEXIST) or not target.is_dir():
                raise
    return target


def mavlink_headers() -> Path:
    """The MAVLink 2 C library of the common dialect, generated by pymavlink's mavgen from the
    XML the installed pymavlink ships; the folder to put on the include path."""
    import pymavlink
    import pymavlink.dialects.v20 as v20

    xml_dir = Path(v20.__file__).resolve().parent
    files = {n: (xml_dir / n).read_bytes() for n in ("common.xml", "standard.xml", "minimal.xml")}
    h = hashlib.sha256(getattr(pymavlink, "__version__", "").encode())
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name])
    out_dir = cache_root() / f"mavlink-c-{h.hexdigest()[:20]}"

    def make(tmp: Path) -> Path:
        import sys

        proc = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavgen", "--lang", "C",
                               "--wire-protocol", "2.0", "-o", str(tmp / "include"),
                               str(xml_dir / "common.xml")], capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError("mavgen failed generating the MAVLink C headers: "
                             + (proc.stderr.strip().splitlines() or ["?"])[-1], proc.stderr)
        return tmp / "include"

    return _build_once(out_dir, "include", make)


def _newlib_files() -> dict[str, bytes]:
    """The newlib sources the math routines are built from, taken out of the tarball once (it is
    17 MB of xz: reading it again for every flight's cache check cost seconds) into the cache,
    keyed by the tarball's size and time and the list of files."""
    import tarfile

    if not NEWLIB_TARBALL.exists():
        raise ToolchainMissing(f"{NEWLIB_TARBALL} not found: the float math routines are built "
                               f"from newlib's source for host and target alike (Debian: "
                               f"apt-get install --no-install-recommends newlib-source)")
    wanted = (*NEWLIB_LIBM, NEWLIB_IEEEFP)
    st = NEWLIB_TARBALL.stat()
    key = hashlib.sha256(f"{st.st_size} {st.st_mtime_ns} {wanted}".encode()).hexdigest()[:20]

    def make(tmp: Path) -> Path:
        found = set()
        with tarfile.open(NEWLIB_TARBALL) as tar:
            for member in tar.getmembers():
                rel = member.name.split("/newlib/", 1)[-1]
                if rel.startswith("libm/"):
                    rel = rel[len("libm/"):]
                if member.isfile() and rel in wanted:
                    path = tmp / "src" / rel
                    path.parent.mkdir(parents=True, exist_ok=True)
                    path.write_bytes(tar.extractfile(member).read())
                    found.add(rel)
        missing = [n for n in wanted if n not in found]
        if missing:
            raise BuildError(f"{NEWLIB_TARBALL} lacks {', '.join(missing)}")
        return tmp / "src"

    src = _build_once(cache_root() / f"newlib-{key}", "src", make)
    return {rel: (src / rel).read_bytes() for rel in wanted}


def _libm_objects(cc: str, arch: Sequence[str], files: dict[str, bytes], tmp: Path) -> list[Path]:
    src = tmp / "newlib"
    for rel, data in files.items():
        path = src / ("include/machine/ieeefp.h" if rel == NEWLIB_IEEEFP else rel)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    objs = []
    for rel in NEWLIB_LIBM:
        if not rel.endswith(".c"):
            continue
        obj = tmp / ("libm_" + Path(rel).stem + ".o")
        compile_c(cc, (*arch, *LIBM_FLAGS, "-c"), [src / rel],
                  [src / "common", src / "include"], obj)
        objs.append(obj)
    return objs


def _platform_files(*dirs: Path) -> dict[str, bytes]:
    """Every input of a platform build, for its cache key: the sources, the generated headers
    and the build's own code (a changed check or list of routines builds afresh)."""
    files = {f"core/{p.name}": p.read_bytes() for p in sorted(CORE_DIR.glob("*.[ch]"))}
    files.update((f"build/{p.name}", p.read_bytes()) for p in (FW_DIR / "build.py",
                                                                Path(__file__).resolve()))
    files.update((f"gen/{n}", t.encode()) for n, t in gen_params.render().items())
    for d in (ENDPOINT_DIR, *dirs):
        files.update((f"{d.name}/{p.name}", p.read_bytes()) for p in sorted(d.iterdir())
                     if p.suffix in (".c", ".h", ".ld", ".s", ".S"))
    return files


def _check_math_source(cc: str, exe: Path) -> None:
    """Refuse a host executable that takes a rounding math routine from glibc's libm (one the
    core started to call, or one gcc made of two, as sincosf of sinf and cosf)."""
    libm = subprocess.run([cc, "-print-file-name=libm.so.6"], capture_output=True,
                          text=True).stdout.strip()
    nm = shutil.which("nm") or "nm"
    exported = {s.split("@")[0] for s in subprocess.run(
        [nm, "-D", "--defined-only", libm], capture_output=True, text=True).stdout.split()}
    undefined = subprocess.run([nm, "-u", str(exe)], capture_output=True, text=True).stdout
    wanted = {s.split("@")[0] for s in undefined.split() if "@" in s}
    from_glibc = sorted(wanted & exported - EXACT_MATH)
    if from_glibc:
        raise BuildError(f"the core calls {', '.join(from_glibc)}, which would come from glibc's "
                         f"libm: add newlib's source of it to NEWLIB_LIBM ({Path(__file__).name})")


def host_executable() -> Path:
    """pil-fw in C for the host (firmware/host): built unless the cache holds this exact one."""
    cc = _tool("gcc")
    inc = mavlink_headers()
    newlib = _newlib_files()
    flags = (*C_FLAGS, *HOST_EXE_FLAGS)
    files = _platform_files(HOST_DIR) | {f"newlib/{k}": v for k, v in newlib.items()}
    out_dir = cache_root() / f"fw-host-{_key(cc, (*flags, *LIBM_FLAGS, str(inc)), files)}"

    def make(tmp: Path) -> Path:
        gen = generate(tmp)
        libm = _libm_objects(cc, (), newlib, tmp)
        objs = []
        for src in [*(CORE_DIR / s for s in CORE_SOURCES), *(p for p in gen if p.suffix == ".c"),
                    *(ENDPOINT_DIR / s for s in ENDPOINT_SOURCES), HOST_DIR / "main.c"]:
            obj = tmp / (src.stem + ".o")
            # mavgen's headers as system headers: their warnings are not ours to fix
            extra = ("-D_DEFAULT_SOURCE", "-isystem", str(inc)) if src.parent != CORE_DIR else ()
            own = flags if src.parent != HOST_DIR else _OS_FLAGS
            compile_c(cc, (*own, *extra, "-c"), [src], [CORE_DIR, ENDPOINT_DIR, tmp], obj)
            objs.append(obj)
        exe = tmp / HOST_EXE_NAME
        # newlib's objects first: they, not glibc's, define the float routines the core calls
        compile_c(cc, (), [*libm, *objs], [], exe, ["-lm"])
        _check_math_source(cc, exe)
        return exe

    return _build_once(out_dir, HOST_EXE_NAME, make)


TARGET_SOURCES = ("startup.c", "semihost.c", "main.c")


class ImageTooBig(BuildError):
    """The target image does not fit the STM32F405."""


def image_size(elf: Path) -> dict:
    """arm-none-eabi-size's Berkeley figures and what they take of the chip: flash = text + data,
    RAM = data + bss (the stack included)."""
    size = _tool("arm-none-eabi-size")
    out = subprocess.run([size, "-B", str(elf)], capture_output=True, text=True, check=True)
    text, data, bss = (int(v) for v in out.stdout.splitlines()[1].split()[:3])
    return {"text": text, "data": data, "bss": bss, "flash_bytes": text + data,
            "ram_bytes": data + bss, "flash_capacity": FLASH_BYTES, "ram_capacity": SRAM_BYTES}


def check_fits(size: dict, elf: Path) -> None:
    over = [f"{what} {size[key]} of {size[cap]} bytes" for what, key, cap in
            (("flash", "flash_bytes", "flash_capacity"), ("RAM", "ram_bytes", "ram_capacity"))
            if size[key] > size[cap]]
    if over:
        raise ImageTooBig(f"{elf.name} does not fit the STM32F405: {', '.join(over)}")


def check_single_precision(core_objects: Sequence[Path]) -> None:
    """Refuse a core that computes in double on the Cortex-M4F: its FPU is single precision, so a
    double operation or routine (a literal without -fsingle-precision-constant's reach, a call to
    atan2 for atan2f) becomes newlib's software double, __aeabi_d* and friends."""
    nm = _tool("arm-none-eabi-nm")
    for obj in core_objects:
        undefined = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True,
                                   check=True).stdout.split()
        double = [s for s in undefined if s.startswith("__aeabi_d") or s in DOUBLE_MATH]
        if double:
            raise BuildError(f"{obj.stem}.c computes in double on the Cortex-M4F (software "
                             f"double): it calls {', '.join(sorted(double))}")


def target_image() -> Path:
    """pil-fw for the Cortex-M4F (firmware/target), an ELF for QEMU's netduinoplus2: built unless
    the cache holds this exact one; refused if it does not fit the chip's flash and SRAM."""
    cc = _tool(TARGET_CC)
    inc = mavlink_headers()
    newlib = _newlib_files()
    flags = (*C_FLAGS, *TARGET_FLAGS)
    files = _platform_files(TARGET_DIR) | {f"newlib/{k}": v for k, v in newlib.items()}
    out_dir = cache_root() / f"fw-target-{_key(cc, (*flags, *LIBM_FLAGS, str(inc)), files)}"

    def make(tmp: Path) -> Path:
        gen = generate(tmp)
        libm = _libm_objects(cc, TARGET_ARCH, newlib, tmp)
        objs = []
        for src in [*(CORE_DIR / s for s in CORE_SOURCES), *(p for p in gen if p.suffix == ".c"),
                    *(ENDPOINT_DIR / s for s in ENDPOINT_SOURCES),
                    *(TARGET_DIR / s for s in TARGET_SOURCES)]:
            obj = tmp / (src.stem + ".o")
            extra = ("-isystem", str(inc)) if src.parent != CORE_DIR else ()
            compile_c(cc, (*flags, *extra, "-c"), [src], [CORE_DIR, ENDPOINT_DIR, TARGET_DIR, tmp],
                      obj)
            objs.append(obj)
        check_single_precision(objs[:len(CORE_SOURCES)])
        elf = tmp / TARGET_IMAGE_NAME
        link = (*TARGET_FLAGS, f"-T{TARGET_DIR / 'stm32f405.ld'}", "-u", "_printf_float",
                f"-Wl,-Map={tmp / 'pil-fw.map'}")
        # newlib's objects first: they, not the prebuilt libm.a, define the float routines
        compile_c(cc, link, [*libm, *objs], [], elf, ["-lm"])
        check_fits(image_size(elf), elf)
        return elf

    return _build_once(out_dir, TARGET_IMAGE_NAME, make)


def main(argv: list[str] | None = None) -> int:
    """python -m firmware.build_platform host|target|headers|library [--json]: build (or find in the
    cache) and print the path (with --json, {"path", "size"}: the target's arm-none-eabi-size
    figures); a one-line error and exit status 2 when it cannot."""
    import json
    import sys

    args = sys.argv[1:] if argv is None else list(argv)
    as_json = "--json" in args
    args = [a for a in args if a != "--json"]
    products = {"host": host_executable, "target": target_image, "headers": mavlink_headers,
                "library": host_library}
    if len(args) != 1 or args[0] not in products:
        print(f"usage: python -m firmware.build_platform {{{','.join(products)}}}", file=sys.stderr)
        return 2
    try:
        path = products[args[0]]()
    except (ToolchainMissing, BuildError) as err:
        print(f"firmware.build_platform: {err}", file=sys.stderr)
        return 2
    if as_json:
        size = image_size(path) if args[0] == "target" else None
        print(json.dumps({"path": str(path), "size": size}))
    else:
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
