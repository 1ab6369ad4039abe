"""The campaign report's statistics on tables of known construction: which dispersion decides an
outcome (Spearman), and how a searched set holds on held-back samples (Wilcoxon), each expected
value from the construction, not from the code."""

import math

import numpy as np

from pil_bench.campaign.report import decides
from pil_bench.campaign.search import robustness


def test_the_dispersion_an_outcome_is_a_monotone_function_of_decides_it():
    rng = np.random.default_rng(3)
    a, b = rng.uniform(0.5, 2.0, 30), rng.uniform(0.0, 1.0, 30)
    rows = [{"d:mass": x, "d:wind": w, "ise_x": x ** 3, "status": "completed"}
            for x, w in zip(a, b)]
    rows[4]["d:wind"] = math.nan  # a draw missing from one flight is left out, not fatal
    got = decides(rows, ["d:wind", "d:mass"], "ise_x")
    # a strictly increasing function of the draw: its ranks are the draw's, rho exactly 1
    assert got["dispersion"] == "mass" and got["rho"] == 1.0 and got["flights"] == 30
    # a draw that does not vary decides nothing
    flat = [r | {"d:mass": 1.0} for r in rows]
    assert decides(flat, ["d:mass"], "ise_x") is None


def test_a_best_set_lower_on_every_held_back_sample_has_the_exact_signed_rank_p_value():
    s = {"objective": ["ise_x", "ise_y"], "lost_cost": 1000.0}
    rows = []
    for k in range(8):  # the given entry higher by k + 1 on sample k: distinct differences
        rows.append({"label": "given", "scenario": "s2", "sample": 100 + k,
                     "status": "completed", "ise_x": 5.0 + k, "ise_y": 1.0})
        rows.append({"label": "best", "scenario": "s2", "sample": 100 + k,
                     "status": "completed", "ise_x": 5.0 - 1.0, "ise_y": 1.0})
    got = robustness(rows, "given", "best", s)
    # all eight differences of one sign: the exact one-sided p is 1 / 2**8
    assert got["pairs"] == 8 and got["best_lower_at"] == 8
    assert got["p_value"] == 1 / 256
    assert got["best"]["mean"] == 5.0 and got["given"]["mean"] == np.mean([6.0 + k
                                                                            for k in range(8)])
    # a lost flight costs lost_cost in the objective
    rows[0]["status"] = "diverged"
    lost = robustness(rows, "given", "best", s)
    assert lost["given"]["lost"] == 1 and lost["given"]["median"] == np.median(
        [1000.0] + [6.0 + k for k in range(1, 8)])
