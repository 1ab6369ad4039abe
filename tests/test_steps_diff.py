"""tools/steps_diff.py: rows compared by column name, timing columns left out, NaN equal to NaN,
columns of one side only named."""

import importlib.util
from pathlib import Path

import numpy as np

spec = importlib.util.spec_from_file_location(
    "steps_diff", Path(__file__).resolve().parents[1] / "tools" / "steps_diff.py")
steps_diff = importlib.util.module_from_spec(spec)
spec.loader.exec_module(steps_diff)


def test_compare_counts_differing_rows_by_column():
    a = {"t": np.array([0.0, 1.0, 2.0]), "x": np.array([1.0, np.nan, 3.0]),
         "rtt_ms": np.array([0.1, 0.2, 0.3])}
    b = {"t": np.array([0.0, 1.0, 2.0]), "x": np.array([1.0, np.nan, 3.5]),
         "rtt_ms": np.array([9.0, 9.0, 9.0]), "ref_yaw_rate": np.zeros(3)}
    r = steps_diff.compare(a, b)
    assert r["differ"] == {"x": 1} and r["compared"] == 2  # t and x; rtt_ms is timing
    assert r["only_b"] == {"ref_yaw_rate": True} and r["only_a"] == {}
    assert steps_diff.compare(a, a)["differ"] == {}
