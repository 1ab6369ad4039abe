"""Floods and late links (issue 24.8): a flooded run says so and names who flooded it; in
realtime the failsafe trips on a rate of missed deadlines as well as on consecutive ones, and a
vehicle lost while the link is late ends with the link as its reason, never as a plant
divergence. Short runs of scenario 2 with FCS1 at 25 Hz."""

import json
import os
import socket

import numpy as np
import pytest
from fake_autopilot import FakeAutopilot, free_udp_port

from mavhil.contract import ARMED_MODE, LOCKSTEP
from pil_bench.bench import COLUMNS_TIMING, RunOptions, run
from pil_bench.recorder import read_steps
from pil_bench.report import summary, summary_table
from pil_bench.scenario import load_scenario

SC = load_scenario("scenario2")


def test_a_flooded_run_says_it_was_flooded_and_by_whom(tmp_path):
    """Ten datagrams of random bytes from a stranger to the bench's port for every answer:
    refused, the flight the same as a clean one, and the summary names the stranger."""
    port = free_udp_port()
    flooder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    flooder.bind(("127.0.0.1", 0))
    who = f"127.0.0.1:{flooder.getsockname()[1]}"

    def flood(ep, reply):
        for _ in range(10):
            flooder.sendto(os.urandom(64), ("127.0.0.1", port))
    clean = run(SC, RunOptions(link="inproc", duration=2.0, out=tmp_path / "clean"))
    try:
        with FakeAutopilot("udp", hook=flood) as ap:
            r = run(SC, RunOptions(link="udp", external=True, peer=ap.address,
                                   bind=f"127.0.0.1:{port}", duration=2.0, out=tmp_path))
    finally:
        flooder.close()
    assert r.status == "completed", r.reason
    a, b = read_steps(clean.run_dir), read_steps(r.run_dir)
    assert all(np.array_equal(a[c], b[c], equal_nan=True) for c in a if c not in COLUMNS_TIMING)
    info = json.loads((r.run_dir / "run.json").read_text())
    flood_info = info["timing"]["flood"]
    assert flood_info["flooded"] and flood_info["refused"] > flood_info["heard"]
    assert flood_info["by"][0]["source"] == who
    assert flood_info["by"][0]["reason"] == "foreign_address"
    rows = {row[0]: row[1] for row in _cells(summary_table(summary(info, r.run_dir)))}
    assert rows["  most from"].startswith(who)
    assert "link flooded: units refused / heard" in rows


def _cells(table):
    columns = [list(c.cells) for c in table.columns]
    return list(zip(*columns))


def _full_motors(ep) -> bytes:
    return ep.mav.hil_actuator_controls_encode(ep.last_usec, [1.0] * 4 + [0.0] * 12, ARMED_MODE,
                                               LOCKSTEP).pack(ep.mav)


def _autopilot_hook(every_other: bool, full_motors: bool):
    """An autopilot that lets only every other step's answer through (``every_other``) and,
    with ``full_motors``, answers with the motors at full: a vehicle that climbs away from its
    reference. Its other replies (heartbeat, parameters) go as they are."""
    answered = [0]

    def hook(ep, reply):
        if ep.steps == answered[0]:  # not the answer to a new step
            return None
        answered[0] = ep.steps
        if every_other and ep.steps % 2:
            return b""  # this step's answer never comes: a missed deadline
        return _full_motors(ep) if full_motors else None
    return hook


def test_the_failsafe_trips_on_a_rate_of_misses_that_are_never_consecutive(tmp_path):
    with FakeAutopilot("udp", hook=_autopilot_hook(every_other=True, full_motors=False)) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, pace="realtime",
                               duration=4.0, max_miss_rate=0.4, out=tmp_path))
    assert r.status == "failed"
    assert "failsafe: " in r.reason and "of the last 25 answers missed their deadline" in r.reason
    assert r.timing["failsafe"]["consecutive_misses"] < 25
    info = json.loads((r.run_dir / "run.json").read_text())
    c = read_steps(r.run_dir)
    assert info["rows"] == len(c["t"]) == r.timing["failsafe"]["step"] + 1
    assert [c[m][-1] for m in ("m0", "m1", "m2", "m3", "armed")] == [0.0] * 5


@pytest.mark.parametrize("late", [True, False])
def test_a_vehicle_lost_while_the_link_is_late_ends_with_the_link_as_its_reason(tmp_path, late):
    """Full motors climb the vehicle away from its reference. With every other answer missing
    (a failsafe rate set too high to trip) the run ends "failed", the link named as the cause;
    with every answer on time the same loss is the plant's, "diverged"."""
    with FakeAutopilot("udp", hook=_autopilot_hook(every_other=late, full_motors=True)) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, pace="realtime",
                               duration=8.0, max_miss_rate=0.95, out=tmp_path))
    assert "the vehicle lost its reference" in r.reason, r.reason
    if late:
        assert r.status == "failed" and r.reason.startswith("the link was late: ")
    else:
        assert r.status == "diverged" and "link" not in r.reason
