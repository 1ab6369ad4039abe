"""pil-keygen: a fresh MAVLink 2 signing key in a file, for ``pil-run --signing-key FILE`` and
``pil-fw --signing-key FILE`` (both sides read the same file, mavhil.signing.load_key).

The file holds the 32-byte secret as 64 hexadecimal digits and a newline, readable and writable
by its owner only (mode 0600); it is never written over unless asked (``--force``), and then
replaced in one step (a new file renamed over the old one), so that no reader ever sees half a
key or a wider mode.

    pil-keygen link.key
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
from pathlib import Path

from .signing import new_key

MODE = 0o600


def write_key(path: Path, force: bool = False) -> Path:
    """A new random key written to ``path``; FileExistsError if it exists and not ``force``,
    IsADirectoryError if it is a folder (nothing written either way)."""
    path = Path(path)
    if path.is_dir():  # checked first: --force would leave its .new file beside it, unrenamed
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
    target = path.with_name(f".{path.name}.new") if force else path
    if force and target.exists():  # left by a write that was cut short
        target.unlink()
    fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL, MODE)
    try:
        os.fchmod(fd, MODE)  # whatever the umask
        os.write(fd, (new_key() + "\n").encode("ascii"))
        os.fsync(fd)
    finally:
        os.close(fd)
    if force:
        os.replace(target, path)
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="pil-keygen", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", type=Path, help="the key file to write, e.g. link.key")
    p.add_argument("--force", action="store_true",
                   help="replace the file if it exists (both sides then need the new key)")
    a = p.parse_args(argv)
    try:
        write_key(a.file, a.force)
    except IsADirectoryError:
        print(f"pil-keygen: {a.file} is a folder; name the key file to write, e.g. "
              f"{a.file / 'link.key'}", file=sys.stderr)
        return 2
    except FileExistsError:
        print(f"pil-keygen: {a.file} exists; give --force to replace it with a new key",
              file=sys.stderr)
        return 2
    except OSError as err:
        print(f"pil-keygen: cannot write {a.file}: {err.strerror}", file=sys.stderr)
        return 2
    print(f"{a.file}: a new signing key (mode 0600); give both sides --signing-key {a.file}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
