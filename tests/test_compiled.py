"""The installed package's compiled kernels (setup.py: firmware_stub's scalar, differentiators and
observers, compiled by mypyc) against this tree's Python source, the same numbers bit for bit:
the scalar laws on edge and random inputs (the value's bits, or the same exception), the
observers and differentiators fed a random walk with a spike, infinity and NaN in it, and whole
in-process flights of every controller and every FCS4 parameter set (every row's values but
the wall-clock columns, and run.json's metrics). Each side runs in a process of its own: the
installed package with ``python -P`` from an empty folder, the source with the tree first on
PYTHONPATH (a source folder holds no extension: they are built into the wheel)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_stub import KERNELS

ROOT = Path(__file__).resolve().parents[1]

WHERE = """if True:
    import json, firmware_stub
    compiled = firmware_stub.compiled() if hasattr(firmware_stub, "compiled") else None
    print(json.dumps({"file": firmware_stub.__file__, "compiled": compiled}))
"""

SCALARS = """if True:
    import json, math, sys
    import numpy as np
    from firmware_stub import scalar
    from firmware_stub.differentiators import solve_levant2

    EDGE = [0.0, -0.0, 5e-324, -5e-324, 1e-300, -1e-300, 0.3, -0.3, 1.0, -1.0, 2.5, -2.5,
            1e300, -1e300, math.inf, -math.inf, math.nan, math.pi, -math.pi, 3 * math.pi]
    EXPONENTS = [0.0, 0.5, 0.74, 1.0, 2.0, -0.5, 1e-3]
    DELTAS = [0.0, 0.01, 1.0]
    rng = np.random.default_rng(19)
    xs = EDGE + (rng.standard_normal(200) * 10.0 ** rng.uniform(-6, 3, 200)).tolist()

    def bits(f, *args):
        try:
            return f(*args).hex()
        except Exception as err:
            return type(err).__name__

    out = {}
    for x in xs:
        out[f"sign {x!r}"] = bits(scalar.sign, x)
        out[f"wrap_pi {x!r}"] = bits(scalar.wrap_pi, x)
        out[f"clamp {x!r}"] = bits(scalar.clamp, x, -1.0, 2.0)
        for a in EXPONENTS:
            out[f"spow {x!r} {a!r}"] = bits(scalar.spow, x, a)
            for d in DELTAS:
                out[f"fal {x!r} {a!r} {d!r}"] = bits(scalar.fal, x, a, d)
                out[f"fal_slope {x!r} {a!r} {d!r}"] = bits(scalar.fal_slope, x, a, d)
    for x in xs:
        for abc in ((1.0, 0.5, 0.1), (0.0, 0.0, 0.0), (50.0, 1e-4, 0.0), (1e-4, 0.04, 1.0)):
            out[f"solve_levant2 {x!r} {abc!r}"] = bits(solve_levant2, x, *abc)
    print(json.dumps(out))
"""

BLOCKS = """if True:
    import json, math
    import numpy as np
    from firmware_stub.differentiators import REDBTD, SMBF
    from firmware_stub.observers import FTO, FXESO

    dt = 0.04
    rng = np.random.default_rng(7)
    walk = np.cumsum(rng.standard_normal(400)) * 0.3
    walk[100:110] += 1e3  # a spike far outside flight
    walk[200] = 1e-300
    signal = walk.tolist() + [math.inf, 0.0, math.nan, 1.0]
    accel = (rng.standard_normal(len(signal)) * 2.0).tolist()

    def fxeso(**kw):
        return FXESO(dt, (3.0, 3.0, 1.0), 2.0, 0.74, 1.2, 0.5, 100.0, **kw)

    # the flags as the controllers pass them: bools (a compiled block takes no int for a bool)
    blocks = {f"FTO implicit={i}": FTO(dt, 20.0, 15.0, 2.0, 3.0, implicit=bool(i))
              for i in (0, 1)}
    blocks.update({f"FXESO current={c} fal_delta={d}": fxeso(current=c, fal_delta=d)
                   for c in (0, 1, 2) for d in (0.0, 0.01)})
    blocks.update({f"REDBTD implicit={i}": REDBTD(dt, 8.0, implicit=bool(i)) for i in (0, 1)})
    blocks.update({f"SMBF implicit={i}": SMBF(dt, 1.5, 1.2, 1.6, 2.5, implicit=bool(i))
                   for i in (0, 1)})
    out = {}
    for name, block in blocks.items():
        seen = []
        try:
            for x, u in zip(signal, accel):
                if isinstance(block, FXESO):
                    block.step(x, u)
                    seen += [block.g1.hex(), block.g2.hex(), block.g3.hex()]
                elif isinstance(block, FTO):
                    seen.append(block.step(x, u).hex())
                else:
                    seen.append(block.update(x).hex())
        except Exception as err:
            seen.append(type(err).__name__)
        out[name] = seen
    print(json.dumps(out))
"""

FLIGHTS = """if True:
    import hashlib, json, sys, tempfile
    from pathlib import Path
    import numpy as np
    from pil_bench.bench import COLUMNS_TIMING, RunOptions, run
    from pil_bench.recorder import read_steps
    from pil_bench.scenario import load_scenario

    sc = load_scenario("scenario2")
    out = {}
    for controller, param_set in json.loads(sys.argv[1]):
        with tempfile.TemporaryDirectory() as folder:
            r = run(sc, RunOptions(controller=controller, param_set=param_set, duration=20.0,
                                   out=Path(folder), tlog=False))
            cols = read_steps(r.run_dir)
            rows = hashlib.sha256()
            for name in cols:
                if name not in COLUMNS_TIMING:
                    rows.update(name.encode() + np.asarray(cols[name], dtype=float).tobytes())
            out[f"{controller} {param_set}"] = {
                "status": r.status, "steps": len(cols["t"]), "rows": rows.hexdigest(),
                "metrics": json.loads((r.run_dir / "run.json").read_text())["metrics"]}
    print(json.dumps(out))
"""


def python(code: str, *args: str, cwd: Path, path: tuple = ()) -> subprocess.CompletedProcess:
    """``code`` in this interpreter, with -P (the working folder not first on sys.path) and only
    ``path`` on PYTHONPATH, before the installed packages."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if any(path):
        env["PYTHONPATH"] = os.pathsep.join(filter(None, path))
    return subprocess.run([sys.executable, "-P", "-c", code, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def installed(code: str, *args: str, tmp_path: Path) -> subprocess.CompletedProcess:
    """``code`` in the interpreter's installed package, from an empty folder."""
    return python(code, *args, cwd=tmp_path)


def source(code: str, *args: str) -> subprocess.CompletedProcess:
    """``code`` in this tree's source, the tree first on PYTHONPATH."""
    return python(code, *args, cwd=ROOT, path=(str(ROOT), os.environ.get("PYTHONPATH")))


def result(done: subprocess.CompletedProcess):
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def compiled_install(tmp_path_factory):
    """The installed firmware_stub's folder, if its kernels are compiled and their source is
    this tree's; else the test is skipped, saying why."""
    tmp = tmp_path_factory.mktemp("installed")
    done = installed(WHERE, tmp_path=tmp)
    if "No module named 'firmware_stub'" in done.stderr:
        pytest.skip(f"pil-bench is not installed in {sys.executable}")
    where = result(done)  # an installed package that fails to import fails here
    folder = Path(where["file"]).parent
    if folder.resolve() == (ROOT / "firmware_stub").resolve():
        pytest.skip("the installed package is this source folder (an editable install)")
    if where["compiled"] is None:
        pytest.skip("the installed package is older than this tree: reinstall (pip install .)")
    if not where["compiled"]:
        pytest.skip("the installed kernels are pure Python (built without a C compiler, or "
                    "with PIL_BENCH_PURE=1)")
    for name in KERNELS:
        if (folder / f"{name}.py").read_bytes() != (ROOT / "firmware_stub" / f"{name}.py") \
                .read_bytes():
            pytest.skip(f"the installed firmware_stub/{name}.py is not this tree's: reinstall "
                        f"(pip install .) to test its compiled kernels")
    return tmp


def test_every_kernel_is_compiled_in_the_installed_package(compiled_install):
    assert result(installed(WHERE, tmp_path=compiled_install))["compiled"] == list(KERNELS)
    assert result(source(WHERE))["compiled"] == []  # the oracle is the Python


def test_the_compiled_scalar_laws_give_the_sources_bits(compiled_install):
    want = result(source(SCALARS))
    got = result(installed(SCALARS, tmp_path=compiled_install))
    assert len(want) > 10000
    differ = {k: (got.get(k), v) for k, v in want.items() if got.get(k) != v}
    assert not differ, list(differ.items())[:10]


def test_the_compiled_observers_and_differentiators_give_the_sources_bits(compiled_install):
    want = result(source(BLOCKS))
    got = result(installed(BLOCKS, tmp_path=compiled_install))
    assert len(want) == 12 and all(len(seen) >= 100 for seen in want.values())
    for name, seen in want.items():
        assert got[name] == seen, name


def test_compiled_flights_give_the_sources_rows(compiled_install):
    from firmware_stub.fcs import lookup

    cases = [[name, None] for name in ("fcs1", "fcs2", "fcs3")]
    cases += [["fcs4", s] for s in lookup("fcs4").parameter_sets]
    arg = json.dumps(cases)
    want = result(source(FLIGHTS, arg))
    got = result(installed(FLIGHTS, arg, tmp_path=compiled_install))
    assert set(want) == {f"{c} {s}" for c, s in cases}
    for case, flown in want.items():
        assert flown["status"] == "completed" and flown["steps"] == 500, (case, flown)
        assert got[case] == flown, case
