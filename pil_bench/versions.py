"""scipy's version, found without importing scipy (which a run may not need: the spline kinds
alone, and only when their samples are not kept) nor importlib.metadata (its import and the
email package's it parses metadata with took 20 ms of a run's start-up here, python -X
importtime, before its scan of the installed distributions)."""

from __future__ import annotations

import functools
import importlib.util
import re
from pathlib import Path

_VERSION = re.compile(r"""^version\s*=\s*['"]([^'"]+)['"]""", re.M)


@functools.cache
def scipy_version_file() -> str:
    """The text of the version.py scipy's build writes beside its __init__ ("" if there is
    none), read once a process: run.json's version and the reference cache's key both ask."""
    spec = importlib.util.find_spec("scipy")
    if spec is None or spec.origin is None:
        return ""
    try:
        return Path(spec.origin).with_name("version.py").read_text(encoding="utf-8")
    except OSError:
        return ""


def scipy_version() -> str:
    """scipy's version as its version.py says it, else as its distribution's metadata does."""
    found = _VERSION.search(scipy_version_file())
    if found:
        return found.group(1)
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("scipy")
    except PackageNotFoundError:
        return "not installed"
