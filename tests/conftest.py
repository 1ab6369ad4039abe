import os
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
