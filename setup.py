"""The build's one step that pyproject.toml cannot say: firmware_stub's numerical kernels, the
implicit solvers FCS4's update spends most of its time in, compiled from their own source by
mypyc (mypy's compiler of typed Python to C extensions). The same source, the same float64
operations in the same order, so the same numbers bit for bit (tests/test_compiled.py flies the
installed package against this source); the .py files are installed beside them, and import
falls back to them where no extension was built. The extensions are optional: without a C
compiler, with PIL_BENCH_PURE=1 in the environment, or installed editable (pip install -e), the
package installs as pure Python.
docs/architecture.md, "The Python reference, compiled"."""

import os
import sys

from setuptools import setup

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from firmware_stub import KERNELS  # noqa: E402  (the standard library only: no dependency)


def kernels() -> list:
    # an editable install runs the source tree itself: an extension built into it would be
    # imported instead of the .py being edited
    if os.environ.get("PIL_BENCH_PURE") or {"editable_wheel", "develop"} & set(sys.argv):
        return []
    from mypyc.build import mypycify

    extensions = mypycify([f"firmware_stub/{name}.py" for name in KERNELS], opt_level="3")
    for ext in extensions:
        ext.optional = True  # a failed compile leaves the pure Python, not a failed install
    return extensions


setup(ext_modules=kernels())
