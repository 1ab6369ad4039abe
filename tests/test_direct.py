"""The direct link (values without bytes) flies the same flights as inproc, where every value
crosses as MAVLink bytes (pymavlink's, through mavhil.codec): every logged column, internals
included, equal bit for bit (the timing columns aside: they are wall-clock stamps)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pymavlink import mavutil

from pil_bench.bench import RunOptions, run
from pil_bench.errors import ConfigError
from pil_bench.link.loopback import controllers
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario
from pil_bench.vehicle import TLOG_STREAMS

WALL_CLOCK = {"t_send", "t_recv", "rtt_ms", "late_ms"}


def _same_rows_over_inproc_and_direct(tmp_path, controller: str, duration: float) -> dict:
    """One flight of scenario 2 (wind, disturbances, uncertainty, sensor errors all on) over
    each link, compared column by column and by what the autopilot reported; the report."""
    sc = load_scenario("scenario2")
    got = {}
    for link in ("inproc", "direct"):
        r = run(sc, RunOptions(link=link, controller=controller, duration=duration,
                               out=tmp_path))
        assert r.status == "completed", r.reason
        got[link] = (read_steps(r.run_dir), json.loads((r.run_dir / "run.json").read_text()))
    (a, info_a), (b, info_b) = got["inproc"], got["direct"]
    assert list(a) == list(b) and any(k.startswith("fcs_") for k in a)
    for name in a:
        if name not in WALL_CLOCK:  # the same float64 bits, NaN included
            assert np.array_equal(a[name].view(np.uint64), b[name].view(np.uint64)), name
    reported = [i["controller"]["reported"] for i in (info_a, info_b)]
    for key in ("identity", "params", "fcs_id", "rate_hz", "param_count"):
        assert reported[0][key] == reported[1][key], key
    # no bytes cross: the tlog holds the vehicle's stream alone (vehicle.TlogStream), no frame
    # of the link
    log = mavutil.mavlink_connection(str(r.run_dir / "mavlink.tlog"))
    logged = set()
    while (msg := log.recv_match()) is not None:
        logged.add(msg.get_type())
    assert logged == set(TLOG_STREAMS)
    return reported[1]


@pytest.mark.parametrize("controller", controllers())
def test_direct_rows_equal_the_mavlink_rows_bit_for_bit(tmp_path, controller):
    _same_rows_over_inproc_and_direct(tmp_path, controller, 4)


def test_the_c_core_behind_the_endpoint_flies_direct_as_inproc(tmp_path, monkeypatch):
    """The C core in process (firmware.binding.CoreEndpoint, firmware_stub's endpoint with the
    core's estimator, controller and mixer, as tools/c_equivalence.py's c_core flies it) is
    reached through the endpoint's control and pack_answer as firmware_stub's own is: over
    direct it flies inproc's rows bit for bit and reports itself as the C core."""
    from c_core import load

    import firmware_stub.endpoint
    from firmware import binding

    load("float")  # skipped without gcc (failed under CI=true)
    monkeypatch.setattr(firmware_stub.endpoint, "Endpoint", binding.CoreEndpoint)
    reported = _same_rows_over_inproc_and_direct(tmp_path, "fcs4", 2)
    assert reported["identity"]["impl"] == binding.CoreEndpoint.impl == "c-host"


def test_direct_refuses_link_faults_and_signing(tmp_path):
    sc = load_scenario("scenario2")
    with pytest.raises(ConfigError, match="--link: direct carries no bytes"):
        run(sc, RunOptions(link="direct", faults={"loss": 0.1}, duration=1, out=tmp_path))
    assert not list(tmp_path.iterdir())  # refused before a run folder


def test_a_lean_flight_leaves_no_tlog_and_the_same_metrics(tmp_path):
    """A campaign's lean flight: no tlog, the rows left in steps.bin, and run.json's metrics and
    round-trip percentiles those of the same flight recorded whole (computed by numpy on the
    step file's columns)."""
    from pil_bench.metrics import run_metrics

    sc = load_scenario("scenario2")
    full = run(sc, RunOptions(link="direct", controller="fcs2", duration=4, out=tmp_path))
    lean = run(sc, RunOptions(link="direct", controller="fcs2", duration=4, out=tmp_path,
                              lean=True))
    assert not (lean.run_dir / "mavlink.tlog").exists()
    assert (lean.run_dir / "steps.bin").is_file() and not (lean.run_dir / "steps.parquet").exists()
    assert lean.metrics == full.metrics == run_metrics(read_steps(full.run_dir))
    rtt = read_steps(lean.run_dir, ["rtt_ms"])["rtt_ms"]
    assert lean.timing["rtt_ms"]["p99"] == float(np.percentile(rtt, 99))
