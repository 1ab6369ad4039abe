"""The folder where the bench's tools keep what they make once and reuse: the C firmware's
builds (firmware/build.py, firmware/build_platform.py) and the samples of a flight's reference
(pil_bench/trajectory/cache.py). Anything in it may be deleted at any time: it is made again."""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """$PIL_BENCH_CACHE, else $XDG_CACHE_HOME/pil-bench, else ~/.cache/pil-bench."""
    env = os.environ.get("PIL_BENCH_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "pil-bench"
