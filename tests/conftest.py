import os
import signal
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("MAVLINK20", "1")


@pytest.fixture
def scenario_path():
    def _path(name: str) -> Path:
        return ROOT / "scenarios" / f"{name}.toml"
    return _path


@pytest.fixture
def write_scenario(tmp_path):
    """Write a variant of a shipped scenario: ``edit`` maps the TOML text to new text."""
    def _write(name: str, edit, filename: str = "variant.toml") -> Path:
        text = (ROOT / "scenarios" / f"{name}.toml").read_text()
        out = tmp_path / filename
        (tmp_path / "vehicles").mkdir(exist_ok=True)
        vehicle = ROOT / "mavhil" / "vehicles" / "paper-quad.toml"
        (tmp_path / "vehicles" / "paper-quad.toml").write_text(vehicle.read_text())
        out.write_text(edit(text))
        return out
    return _write


@pytest.fixture
def ctrl_c_twice(monkeypatch):
    """One Ctrl-C delivered twice (`timeout -s INT` signals the process, then its group):
    ``arm(owner, name, when)`` makes ``owner.name`` send this process a SIGINT once it returns a
    result ``when`` accepts, and the dask engine's ``stop`` send another while the flights are
    being stopped. ``arm`` returns what each SIGINT met as it was sent (the handler, whether the
    sending thread is the main one, and whether SIGINT was then blocked or left pending there),
    for a failing test to say why a Ctrl-C went unheeded. SIGINT is a terminal's Ctrl-C for the
    test's length: pytest started as a background job of a script inherits it ignored, and
    pil-bench rightly keeps ignoring it then (test_stop_paths); these tests failed so, both, on a
    fresh clone run as a background job."""
    from pil_bench.flights import Engine

    before = signal.signal(signal.SIGINT, signal.default_int_handler)

    def arm(owner, name: str, when=lambda got: True) -> list:
        call, stop = getattr(owner, name), Engine.stop
        seen = []

        def ctrl_c() -> None:
            met = {"handler": repr(signal.getsignal(signal.SIGINT)),
                   "main_thread": threading.current_thread() is threading.main_thread(),
                   "blocked": signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, [])}
            try:
                os.kill(os.getpid(), signal.SIGINT)
            finally:
                seen.append(met | {"left_pending": signal.SIGINT in signal.sigpending()})

        def then_ctrl_c(*args):
            got = call(*args)
            if when(got):
                ctrl_c()
            return got

        def stop_and_ctrl_c_again(self, *why):
            ctrl_c()
            stop(self, *why)

        monkeypatch.setattr(owner, name, then_ctrl_c)
        monkeypatch.setattr(Engine, "stop", stop_and_ctrl_c_again)
        return seen
    yield arm
    signal.signal(signal.SIGINT, before)
