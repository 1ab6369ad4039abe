"""The C core flying the bench's scenarios in-process beside the Python autopilot (issue 20's
acceptance, point 5b): scenarios 1 and 2 as written (disturbed), 25 Hz, FCS1-FCS4 with their
default sets, and FCS4 with §4.2's gains (`paper`) at 50 Hz. Marked slow (about 90 s; .ci/run
runs them); ``pytest -m slow tests/test_firmware_flights.py -s`` prints the table.

Per flight, each axis's ISE (eq. 86) as a ratio to the Python flight's:
* ``C``: the whole float32 core (estimator, controller, mixer) behind firmware_stub's MAVLink
  endpoint (binding.core_endpoint);
* ``C double``: the controller's diagnostic double build (same C source) in place of the Python
  one: it must fly the Python flight bit for bit, so whatever ``C`` differs by is float32's;
* ``band``: how far the Python flight itself moves when float32's resolution touches it: the
  estimate it is given moved by +-u = 6e-8 relative (three draws), the largest |ratio - 1|.
The sliding-mode loops amplify a difference of u to several per cent of ISE (FCS4 `paper` at
50 Hz: tens of per cent): there one flight's ISE is decided by rounding, and ``C`` is held to
within 1 % or 3 bands, whichever is larger. Block by block, for FCS4: the Python flight with
only one block's state rounded to float32 after every update (REDBTD, FTO, CNTSMC, FXESO,
BSITSMC, SMBF): each alone moves the ISE by about as much as the whole C core does.
"""

from __future__ import annotations

import functools
import random
from contextlib import contextmanager

import pytest
from c_core import U, load, to_float32

import firmware_stub.endpoint as endpoint
from firmware import binding
from firmware_stub.fcs import lookup
from pil_bench.bench import RunOptions, run
from pil_bench.scenario import load_scenario

pytestmark = pytest.mark.slow

CASES = [(sc, ctrl, None, 25.0) for sc in ("scenario1", "scenario2")
         for ctrl in ("fcs1", "fcs2", "fcs3", "fcs4")]
CASES += [(sc, "fcs4", "paper", 50.0) for sc in ("scenario1", "scenario2")]
AXES = ("x", "y", "z")
BAND_SEEDS = (1, 2, 3)


# FCS4's blocks: (object, with its sub-blocks) whose floats a "rounded" flight rounds.
FCS4_BLOCKS = {
    "REDBTD (19)": lambda f: [(f.td_phi, True), (f.td_theta, True)],
    "FTO (22)": lambda f: [(o, True) for o in f.att.fto],
    "CNTSMC (28)-(33)": lambda f: [(f.att, False)],
    "FXESO (48)": lambda f: [(o, True) for o in f.eso],
    "BSITSMC (54)-(77)": lambda f: [(p, False) for p in f.pos],
    "SMBF (68)": lambda f: [(p.smbf, True) for p in f.pos],
}


@contextmanager
def autopilot(kind: str, seed: int = 0):
    """The in-process autopilot for the bench's inproc link: firmware_stub as it is, the C core
    behind its endpoint, the C double build's controller, or Python with a perturbed estimate."""
    saved = endpoint.Endpoint, endpoint.lookup
    if kind == "c":
        endpoint.Endpoint = binding.core_endpoint
    elif kind == "c-double":
        endpoint.lookup = functools.partial(binding.controller_class, precision="double")
    elif kind == "perturbed":
        endpoint.lookup = functools.partial(_perturbed_class, seed=seed)
    elif kind in FCS4_BLOCKS:
        endpoint.lookup = functools.partial(_rounded_class, block=kind)
    try:
        yield
    finally:
        endpoint.Endpoint, endpoint.lookup = saved


def _perturbed_class(name: str, seed: int):
    base = lookup(name)

    class Perturbed(base):
        def update(self, est, sp, out):
            rng = self.__dict__.setdefault("_rng", random.Random(seed))
            for f in est.__slots__:
                setattr(est, f, getattr(est, f) * (1.0 + rng.choice((-1.0, 1.0)) * U))
            return super().update(est, sp, out)
    return Perturbed


def _rounded_class(name: str, block: str):
    base = lookup(name)

    class Rounded(base):
        def update(self, est, sp, out):
            super().update(est, sp, out)
            for obj, nested in FCS4_BLOCKS[block](self):
                to_float32(obj, nested)
            return out
    return Rounded


def fly(case, kind, tmp, seed=0):
    sc, ctrl, pset, rate = case
    with autopilot(kind, seed):
        r = run(load_scenario(sc), RunOptions(controller=ctrl, param_set=pset, rate=rate,
                                              out=tmp, internals=False))
    return r


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    load("float")
    load("double")
    tmp = tmp_path_factory.mktemp("flights")
    rows = []
    for case in CASES:
        py = fly(case, "python", tmp)
        c = fly(case, "c", tmp)
        cd = fly(case, "c-double", tmp)
        band = {a: 0.0 for a in AXES}
        for seed in BAND_SEEDS:
            p = fly(case, "perturbed", tmp, seed)
            for a in AXES:
                band[a] = max(band[a], abs(p.metrics["ise"][a] / py.metrics["ise"][a] - 1.0))
        rows.append({"case": case, "status": (py.status, c.status, cd.status),
                     "ise": py.metrics["ise"],
                     "c": {a: c.metrics["ise"][a] / py.metrics["ise"][a] for a in AXES},
                     "c_double": {a: cd.metrics["ise"][a] / py.metrics["ise"][a] for a in AXES},
                     "band": band})
    print("\n| scenario | FCS | set | Hz | ISE x, y, z (Python) | C/Python x, y, z "
          "| C double/Python | band (Python, +-u) |\n|---|---|---|---|---|---|---|---|")
    for r in rows:
        sc, ctrl, pset, rate = r["case"]
        print(f"| {sc} | {ctrl} | {pset or lookup(ctrl).default_set} | {rate:g} | "
              + ", ".join(f"{r['ise'][a]:.4g}" for a in AXES) + " | "
              + ", ".join(f"{r['c'][a]:.4f}" for a in AXES) + " | "
              + ", ".join(f"{r['c_double'][a]:.9f}" for a in AXES) + " | "
              + ", ".join(f"{100 * r['band'][a]:.2g} %" for a in AXES) + " |")
    return rows


def test_every_flight_completes_in_python_and_in_c(table):
    assert all(r["status"] == ("completed",) * 3 for r in table), [r["status"] for r in table]


def test_the_double_build_flies_the_python_flight_exactly(table):
    """The port, operation for operation: the same C in double precision, the same ISE."""
    assert all(r["c_double"][a] == 1.0 for r in table for a in AXES), \
        [(r["case"], r["c_double"]) for r in table]


def test_the_float_core_within_1_percent_or_three_rounding_bands(table):
    bad = [(r["case"], a, r["c"][a], r["band"][a]) for r in table for a in AXES
           if abs(r["c"][a] - 1.0) > max(0.01, 3.0 * r["band"][a])]
    assert not bad, bad


def test_fcs1_is_within_1_percent(table):
    """The PID cascade has no switching law: rounding does not decide its flight."""
    assert all(abs(r["c"][a] - 1.0) <= 0.01 for r in table if r["case"][1] == "fcs1"
               for a in AXES)


@pytest.fixture(scope="module")
def blocks(table, tmp_path_factory):
    """FCS4's flights with one block rounded to float32: ISE ratio to the Python flight."""
    tmp = tmp_path_factory.mktemp("blocks")
    out = {}
    for r in table:
        if r["case"][1] != "fcs4":
            continue
        py = r["ise"]
        out[r["case"]] = {b: {a: fly(r["case"], b, tmp).metrics["ise"][a] / py[a] for a in AXES}
                          for b in FCS4_BLOCKS}
    print("\n| scenario | set | Hz | " + " | ".join(FCS4_BLOCKS) + " |\n|---|---|---|"
          + "---|" * len(FCS4_BLOCKS))
    for (sc, _, pset, rate), row in out.items():
        print(f"| {sc} | {pset or lookup('fcs4').default_set} | {rate:g} | "
              + " | ".join(", ".join(f"{row[b][a]:.3f}" for a in ("x", "y"))
                           for b in FCS4_BLOCKS) + " |")
    return out


def test_rounding_a_block_the_set_does_not_use_changes_nothing(blocks):
    """The 25hz set takes phi_1' in closed form (dphi1_source = 1): its SMBF is only logged,
    so rounding it must leave the flight as it was (the rounding touches that block alone)."""
    for (_, _, pset, _), row in blocks.items():
        if pset is None:
            assert row["SMBF (68)"] == {a: 1.0 for a in AXES}


def test_where_c_differs_by_more_than_1_percent_one_fcs4_block_alone_does_too(table, blocks):
    """float32 decides: wherever the C core's FCS4 flight is more than 1 % off the Python one,
    rounding a single block of the Python controller to float32 moves it more than 1 % too."""
    for r in table:
        if r["case"] not in blocks:
            continue
        for a in AXES:
            if abs(r["c"][a] - 1.0) > 0.01:
                assert max(abs(b[a] - 1.0) for b in blocks[r["case"]].values()) > 0.01, \
                    (r["case"], a)
