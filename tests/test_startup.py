"""Each command imports what it needs when it needs it (issue 19.3): what is loaded, not how long
it takes (benchmarks/speed.py times the start-up)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# the campaigns' engine and search (dask, distributed, optuna) are only pil-campaign's and the
# multi-flight commands'; cffi only the C core's in-process binding (firmware/binding.py), which
# the bench never imports
HEAVY = ("numpy", "scipy", "pymavlink", "pyarrow", "matplotlib", "rich.progress", "dask",
         "distributed", "optuna", "cffi")

FIRST_STEP = """if True:
    import json, sys
    from pil_bench import cli, session
    seen = []
    exchange = session.HostSession.exchange_lockstep

    def first(self, *args):
        if not seen:
            seen.append(sorted(sys.modules))
        return exchange(self, *args)

    session.HostSession.exchange_lockstep = first
    code = cli.main(["scenario2", "--duration", "0.08", "--quiet", "--out", sys.argv[1]])
    print(json.dumps({"code": code, "first_step": seen[0], "end": sorted(sys.modules)}))
"""


def _loaded(modules, names) -> list[str]:
    return [n for n in names if n in modules]


def test_pil_run_help_imports_no_numerics_and_no_mavlink():
    out = subprocess.run([sys.executable, "-c", "import sys; from pil_bench import cli\n"
                          "try:\n    cli.main(['--help'])\nexcept SystemExit:\n    pass\n"
                          "print('MODULES', *sorted(sys.modules))"],
                         capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert "usage: pil-run" in out.stdout
    modules = out.stdout.split("MODULES", 1)[1].split()
    assert _loaded(modules, HEAVY) == []


def test_a_run_reaches_its_first_step_without_what_only_its_end_or_a_study_needs(tmp_path):
    """Scenario 2 (gusts, a closed-form trajectory) loads numpy and pymavlink by its first step:
    no scipy (the gusts' filters are sampled in closed form, its metrics filter nothing), no rich
    (a --quiet run prints nothing before its summary); the step file's pyarrow only after the
    flight, the figures' matplotlib and the multi-flight engine never."""
    out = subprocess.run([sys.executable, "-c", FIRST_STEP, str(tmp_path)], capture_output=True,
                         text=True, cwd=ROOT, timeout=120)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["code"] == 0
    never = ["matplotlib", "scipy", "rich.progress", "dask", "distributed", "optuna", "cffi"]
    assert _loaded(got["first_step"], ["numpy", "pymavlink"]) == ["numpy", "pymavlink"]
    assert _loaded(got["first_step"], never + ["pyarrow", "rich"]) == []
    assert _loaded(got["end"], never) == [] and "pyarrow" in got["end"]


def _scripts() -> dict[str, str]:
    import tomllib

    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]


# What a command's --help may load beyond the standard library and rich: pil-fw is the autopilot
# and its contract's constants are pymavlink's dialect.
HELP_MAY_LOAD = {"pil-fw": {"pymavlink"}}


@pytest.mark.parametrize("script", sorted(_scripts()))
def test_every_commands_help_loads_only_what_its_parser_needs(script):
    module, func = _scripts()[script].split(":")
    out = subprocess.run([sys.executable, "-c", f"import sys, {module} as m\n"
                          f"try:\n    m.{func}(['--help'])\nexcept SystemExit:\n    pass\n"
                          "print('MODULES', *sorted(sys.modules))"],
                         capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert f"usage: {script}" in out.stdout, out.stderr
    modules = out.stdout.split("MODULES", 1)[1].split()
    assert set(_loaded(modules, HEAVY)) <= HELP_MAY_LOAD.get(script, set())
