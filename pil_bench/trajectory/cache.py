"""A flight's reference samples, kept from one run to the next in the bench's cache folder
(mavhil.cache). The interpolating kinds fit scipy's splines, and importing scipy.interpolate (with
the subpackages it pulls in) costs a run's start-up more CPU than the rest of it together; a
flight whose reference was sampled before reads the very arrays its kind's ``sample`` gave then,
bit for bit, and never imports scipy.

The key is everything the samples depend on: the validated ``[trajectory]`` table, the bytes of
the files it names, the source of this package and the versions of numpy and scipy; the file's
name adds the step and the chunk they are sampled by, not the flight's length: the file holds
the steps of the longest flight kept, from step 0, and a shorter flight reads the first of them
(a step's sample does not depend on how many are sampled with it: tests/test_steps.py), a
longer one samples on from the last whole chunk. A folder for a key exists only once its
trajectory was built and sampled without a refusal, so ``known`` also says that the table
needs no building to be checked. A flight longer than ``MAX_STEPS`` is sampled as it flies, not
kept (its start-up is a small part of it). A file that cannot be read is sampled again; a cache
that cannot be written costs the next run its start-up, nothing else.

The kept samples together stay under ``MAX_BYTES``: a save that takes them past it deletes the
files least recently used (a load marks its file used), and a folder left empty, so that a
campaign over many trajectories does not fill the disk. A flight whose file was deleted, even
while it starts, samples its reference again.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from mavhil.cache import cache_root

from ..versions import scipy_version_file

MAX_STEPS = 1 << 17  # 11.5 MB of samples: 87 min at 25 Hz, 5.5 min at 400 Hz
COLUMNS = 11  # position, velocity, acceleration (NED), yaw, yaw rate
MAX_BYTES = 256 << 20  # all kept samples: ~1100 flights of scenario 1, 23 of MAX_STEPS

def key(cfg: dict) -> str:
    from . import KINDS  # the kind's file keys

    h = hashlib.sha256(json.dumps(cfg, sort_keys=True).encode())
    for name in getattr(KINDS[cfg["kind"]], "paths", ()):
        h.update(Path(cfg[name]).read_bytes())
    h.update(_code())
    return h.hexdigest()[:24]


@functools.cache
def _code() -> bytes:
    """What every key holds beside its table, the same for a whole process: this package's
    source, numpy's version and scipy's version file (found, not imported, nor read through
    importlib.metadata, whose import costs a start-up ~20 ms: its version and git revision)."""
    h = hashlib.sha256()
    for src in sorted(Path(__file__).parent.glob("*.py")):
        h.update(src.read_bytes())
    h.update(f"numpy {np.__version__} scipy {scipy_version_file()}".encode())
    return h.digest()


def folder(cfg: dict) -> Path:
    return cache_root() / f"reference-{key(cfg)}"


def known(cfg: dict) -> bool:
    """Whether this table's trajectory was built and sampled before (a folder for its key); a
    file it names that cannot be read is for the kind to refuse."""
    try:
        return folder(cfg).is_dir()
    except OSError:
        return False


def file(cfg: dict, dt: float, chunk: int) -> Path | None:
    """Where this reference's samples at this step are kept (None if a file the table names
    cannot be read)."""
    try:
        return folder(cfg) / f"{float(dt).hex()}-{chunk}.npy"
    except OSError:
        return None


def load(path: Path | None, steps: int) -> np.ndarray | None:
    """The first ``steps`` (at most) of the (n, COLUMNS) samples kept at ``path``, read into
    memory, or None."""
    if path is None:
        return None
    try:
        kept = np.load(path, mmap_mode="r", allow_pickle=False)
        if kept.ndim != 2 or kept.shape[1] != COLUMNS or kept.dtype != np.float64:
            return None
        got = np.array(kept[:steps])
    except (OSError, ValueError, EOFError):
        return None
    try:
        os.utime(path)  # used now: the last of the files to be pruned
    except OSError:
        pass
    return got


def save(path: Path | None, samples: np.ndarray) -> None:
    """Keep ``samples`` at ``path``, written whole under a temporary name and renamed into place
    (a concurrent flight of the same reference writes the same bytes)."""
    if path is None:
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    except OSError:
        return
    try:
        with os.fdopen(fd, "wb") as f:
            np.save(f, samples, allow_pickle=False)
        os.replace(tmp, path)
    except OSError:
        Path(tmp).unlink(missing_ok=True)
        return
    prune(path.parent.parent, MAX_BYTES)


def prune(root: Path, max_bytes: int) -> None:
    """Delete the least recently used samples under ``root`` (and the folders they leave
    empty) until those left take at most ``max_bytes``. A file another flight deleted first
    counts as gone, one that cannot be deleted is left: pruning never fails a flight."""
    kept = []
    for path in root.glob("reference-*/*.npy"):
        try:
            st = path.stat()
        except OSError:
            continue
        kept.append((st.st_mtime_ns, st.st_size, path))
    total = sum(size for _, size, _ in kept)
    for _, size, path in sorted(kept, key=lambda f: f[0]):
        if total <= max_bytes:
            break
        try:
            path.unlink()
        except FileNotFoundError:  # another flight's pruning was first
            pass
        except OSError:
            continue
        total -= size
        try:
            path.parent.rmdir()  # refused while it still holds samples
        except OSError:
            pass
