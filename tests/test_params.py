"""The parameters an autopilot reports (mavhil.params, docs/link.md "Parameters"): the loopback
endpoint answers MAVLink's parameter protocol, checked with messages pymavlink builds here; and
the bench records in run.json what an external autopilot reports, robust to a lost PARAM_VALUE
and to an autopilot that has no parameter protocol."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from fake_autopilot import FakeAutopilot, endpoint
from hypothesis import example, given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from mavhil.params import float32_decimal, param_list
from pil_bench.bench import RunOptions, run
from pil_bench.scenario import load_scenario

SC = load_scenario("scenario2")
FCS4_25HZ = dict(__import__("firmware_stub.fcs.fcs4", fromlist=["_25HZ"])._25HZ)


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


class Host:
    """The simulator's side, by hand with pymavlink: system 250, component 1."""

    def __init__(self, ep):
        self.ep = ep
        self.out = mavlink.MAVLink(None, srcSystem=250, srcComponent=1)
        self.inp = mavlink.MAVLink(None)
        self.send(self.out.heartbeat_encode(mavlink.MAV_TYPE_GENERIC,
                                            mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))

    def send(self, msg) -> list:
        return self.inp.parse_buffer(self.ep.receive(msg.pack(self.out))) or []

    def request_list(self) -> list:
        return self.send(self.out.param_request_list_encode(1, 1))

    def read(self, name: str = "", index: int = -1) -> list:
        return self.send(self.out.param_request_read_encode(1, 1, name.encode(), index))

    def set(self, name: str, value: float) -> list:
        return self.send(self.out.param_set_encode(1, 1, name.encode(), value,
                                                   mavlink.MAV_PARAM_TYPE_REAL32))


def _values(msgs) -> list:
    return [(m.param_id, m.param_value, m.param_index, m.param_count) for m in msgs
            if m.get_type() == "PARAM_VALUE"]


def test_param_request_list_reports_every_parameter_then_fw_fcs_id_and_rate():
    host = Host(endpoint(controller="fcs4"))
    msgs = host.request_list()
    assert msgs[0].get_type() == "STATUSTEXT"
    assert (msgs[0].severity, msgs[0].text) == (mavlink.MAV_SEVERITY_INFO,
                                                "pil-fw fcs4 25hz python")
    names = list(FCS4_25HZ) + ["FW_FCS_ID", "FW_RATE_HZ"]
    want = [_f32(v) for v in FCS4_25HZ.values()] + [3.0, 25.0]  # fcs4 is 4th of fcs1..fcs4
    assert _values(msgs) == [(n, v, i, len(names)) for i, (n, v) in enumerate(zip(names, want))]
    assert all(m.param_type == mavlink.MAV_PARAM_TYPE_REAL32 for m in msgs[1:])


def test_param_request_read_by_index_and_by_name():
    host = Host(endpoint(controller="fcs1", param_set="px4"))
    count = len(_values(host.request_list()))
    first = host.read(index=0)
    assert len(first) == 1 and first[0].param_index == 0 and first[0].param_count == count
    by_name = _values(host.read("FW_RATE_HZ"))
    assert by_name == [("FW_RATE_HZ", 25.0, count - 1, count)]
    assert host.read("NO_SUCH_PARAM") == [] and host.read(index=count) == []
    assert host.ep.rejected["unknown_param"] == 2


def test_param_set_before_the_first_step_only():
    host = Host(endpoint(controller="fcs4"))
    got = _values(host.set("k1_phi", 40.0))
    assert [g[:2] for g in got] == [("k1_phi", 40.0)]
    assert host.ep.fcs.params["k1_phi"] == 40.0 and host.ep.fcs.att.k1[0] == 40.0  # rebuilt
    assert _values(host.set("FW_RATE_HZ", 50.0))[0][1] == 25.0  # read-only
    assert _values(host.set("observer_input", 7.0))[0][1] == 2.0  # refused by the controller
    assert _values(host.set("bogus", 1.0)) == []
    host.send(host.out.hil_sensor_encode(1000, *([0.0] * 12), 0x1FFF, 0))  # the first step
    assert _values(host.set("k1_phi", 10.0))[0][1] == 40.0  # flying: the gain stays
    assert host.ep.fcs.params["k1_phi"] == 40.0
    assert {k: host.ep.rejected[k] for k in ("param_read_only", "param_refused", "unknown_param",
                                              "param_set_in_flight")} == {
        "param_read_only": 1, "param_refused": 1, "unknown_param": 1, "param_set_in_flight": 1}
    other = mavlink.MAVLink(None, srcSystem=250, srcComponent=1)
    host.ep.receive(other.param_request_list_encode(9, 1).pack(other))
    assert host.ep.rejected["foreign_target"] == 1


@given(st.floats(width=32, allow_nan=False, allow_infinity=False))
@example(3.4028234663852886e+38)  # float32's largest: a shorter decimal rounds past it
def test_values_are_written_as_the_float32_they_travel_as(x):
    """The shortest decimal of a float32, as numpy writes it."""
    assert float32_decimal(x) == float(str(np.float32(x)))


def test_the_typed_values_stay_as_typed():
    assert float32_decimal(0.012) == 0.012 and float32_decimal(_f32(0.012)) == 0.012
    assert float32_decimal(1 / 3) == 0.33333334 and float32_decimal(25.0) == 25.0
    with pytest.raises(ValueError, match="longer than 16"):
        param_list({"a_name_of_17_char": 1.0}, 0, 25.0)


def _reported(result) -> dict:
    info = json.loads((result.run_dir / "run.json").read_text())
    return info["controller"]


def test_run_json_records_what_an_external_autopilot_reports(tmp_path):
    """An autopilot started with its own set and a parameter of its own, given one more
    parameter by the bench (PARAM_SET): run.json says what it flies, not what the bench has."""
    with FakeAutopilot(controller="fcs4", param_set="paper", overrides={"xi2": 2.0}) as fake:
        result = run(SC, RunOptions(link="udp", external=True, peer=fake.address,
                                    controller="fcs4", params={"xi1": 0.9}, duration=1.0,
                                    out=tmp_path))
        held = dict(fake.ep.fcs.params)
    assert result.status == "completed", result.reason
    c = _reported(result)
    assert c["param_set"] == "paper" and c["overrides"] == {"xi1": 0.9}
    r = c["reported"]
    assert r["identity"] == {"controller": "fcs4", "param_set": "paper", "impl": "python"}
    assert (r["fcs_id"], r["rate_hz"], r["missing"]) == (3, 25.0, [])
    assert r["params"] == {k: float32_decimal(v) for k, v in held.items()}
    assert (r["params"]["xi1"], r["params"]["xi2"]) == (0.9, 2.0)


def test_an_external_autopilot_flying_something_else_is_refused_by_name(tmp_path):
    with FakeAutopilot(controller="fcs4", param_set="paper") as fake:
        wrong_set = run(SC, RunOptions(link="udp", external=True, peer=fake.address,
                                       controller="fcs4", param_set="25hz", duration=1.0,
                                       out=tmp_path))
    with FakeAutopilot(controller="fcs2") as fake:
        wrong_fcs = run(SC, RunOptions(link="udp", external=True, peer=fake.address,
                                       controller="fcs4", duration=1.0, out=tmp_path))
    with FakeAutopilot(controller="fcs4") as fake:  # within its range, but the 25hz set's
        # s2dot_exact = 1 needs tsm_fal_delta > 0: only the controller can say so
        refused = run(SC, RunOptions(link="udp", external=True, peer=fake.address,
                                     controller="fcs4", params={"tsm_fal_delta": 0.0},
                                     duration=1.0, out=tmp_path))
    assert wrong_set.status == "failed" and "set 'paper', not '25hz'" in wrong_set.reason
    assert wrong_fcs.status == "failed" and "flies fcs2, not fcs4" in wrong_fcs.reason
    assert refused.status == "failed" and "refused tsm_fal_delta = 0" in refused.reason


def _without(reply: bytes, drop) -> bytes:
    """``reply`` with the frames ``drop(msg)`` picks taken out."""
    msgs = mavlink.MAVLink(None).parse_buffer(reply) or []
    return b"".join(bytes(m.get_msgbuf()) for m in msgs if not drop(m))


def test_a_lost_param_value_is_asked_again_by_index(tmp_path):
    lost = []

    def lose_index_5_once(ep, reply):
        if lost or b"pil-fw" not in reply:
            return None
        lost.append(True)
        return _without(reply, lambda m: m.get_type() == "PARAM_VALUE" and m.param_index == 5)

    with FakeAutopilot(hook=lose_index_5_once) as fake:
        result = run(SC, RunOptions(link="udp", external=True, peer=fake.address,
                                    duration=1.0, out=tmp_path))
    assert lost and result.status == "completed", result.reason
    r = _reported(result)["reported"]
    assert r["missing"] == [] and r["requests"] == 2  # the list, then index 5
    assert len(r["params"]) + 2 == r["param_count"]


def test_an_autopilot_without_the_parameter_protocol_still_flies(tmp_path):
    def no_parameters(ep, reply):
        return _without(reply, lambda m: m.get_type() in ("PARAM_VALUE", "STATUSTEXT"))

    with FakeAutopilot(hook=no_parameters) as fake:
        result = run(SC, RunOptions(link="udp", external=True, peer=fake.address,
                                    duration=1.0, out=tmp_path))
    assert result.status == "completed", result.reason
    c = _reported(result)
    assert c["reported"] == "not reported" and c["param_set"] is None
