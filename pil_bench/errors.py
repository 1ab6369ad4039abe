"""Errors the bench reports to a user in one line, without a traceback."""

from __future__ import annotations


class BenchError(Exception):
    """A failure the user can act on; the CLI prints ``str(err)`` and exits non-zero."""


class ConfigError(BenchError):
    """A scenario, vehicle or command-line value that is wrong: names where, which key, and why."""

    def __init__(self, key: str, reason: str, file: str | None = None) -> None:
        self.key = key
        self.reason = reason
        self.file = file
        super().__init__(self._text())

    def _text(self) -> str:
        where = f"{self.file}: " if self.file else ""
        return f"{where}{self.key}: {self.reason}"

    def in_file(self, file: str) -> ConfigError:
        return ConfigError(self.key, self.reason, file)


class LinkError(BenchError):
    """The controller side failed: no answer in time, the cable went away, the port is taken."""


class StorageError(BenchError):
    """The run folder cannot be written (a full disk, a file-size limit, a folder gone): the
    flight stops at the first write that fails; the rows already written stay readable."""
