"""The true signals under the REDBTD's and the SMBF's estimates (pil_bench/studies/tsmbaadc/
truth.py): the backward differences held to the closed forms of a polynomial's and a sine's
derivatives, and the report's figures of an FCS4 flight drawing them from its logged inputs."""

from __future__ import annotations

import numpy as np
import pytest

from pil_bench import figures
from pil_bench.bench import RunOptions, run
from pil_bench.runs import load_run
from pil_bench.scenario import load_scenario
from pil_bench.studies.tsmbaadc import report, truth
from pil_bench.studies.tsmbaadc.truth import backward_difference


def test_backward_differences_of_a_cubic_are_its_divided_differences():
    """x = a t^3 + b t^2 + c t + d on an uneven grid: the first backward difference is the
    divided difference x[t_k-1, t_k] = a (t_k-1^2 + t_k-1 t_k + t_k^2) + b (t_k-1 + t_k) + c,
    the second twice x[t_k-2, t_k-1, t_k] = 2 (a (t_k-2 + t_k-1 + t_k) + b); on an even grid of
    step h they are x' - (h/2) x'' + (h^2/6) x''' and x'' - h x''' at t_k, exactly (the Taylor
    series of a cubic ends there)."""
    a, b, c, d = 0.7, -1.3, 2.1, 0.4
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.01, 0.05, 200))
    x = a * t**3 + b * t**2 + c * t + d
    t0, t1, t2 = t[:-2], t[1:-1], t[2:]
    d1, d2 = backward_difference(x, t, 1), backward_difference(x, t, 2)
    assert np.isnan(d1[0]) and np.isnan(d2[:2]).all()
    np.testing.assert_allclose(d1[1:], a * (t[:-1]**2 + t[:-1] * t[1:] + t[1:]**2)
                               + b * (t[:-1] + t[1:]) + c, rtol=1e-9)
    np.testing.assert_allclose(d2[2:], 2.0 * (a * (t0 + t1 + t2) + b), rtol=1e-8)
    h = 0.04
    t = np.arange(300) * h
    x = a * t**3 + b * t**2 + c * t + d
    dx, ddx, dddx = 3 * a * t**2 + 2 * b * t + c, 6 * a * t + 2 * b, 6 * a
    np.testing.assert_allclose(backward_difference(x, t, 1)[1:],
                               (dx - h / 2 * ddx + h**2 / 6 * dddx)[1:], rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(backward_difference(x, t, 2)[2:], (ddx - h * dddx)[2:],
                               rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("h", [0.04, 0.02, 0.004])
def test_backward_differences_of_a_sine_lag_its_derivatives_by_their_first_order_term(h):
    """x = A sin(w t) at step h: Taylor's theorem with the Lagrange remainder gives
    D1 = x' - (h/2) x'' + (h^2/6) x'''(eta), so |D1 - x' + (h/2) x''| <= (h^2/6) A w^3, and
    D2 = x'' - h x''' + h^2 (16 x''''(eta2) - 2 x''''(eta1))/24, so
    |D2 - x'' + h x'''| <= (3/4) h^2 A w^4. Without the O(h) term each misses by about it."""
    amp, w = 0.3, 2.0
    t = np.arange(int(20 / h)) * h
    x = amp * np.sin(w * t)
    dx, ddx = amp * w * np.cos(w * t), -amp * w**2 * np.sin(w * t)
    dddx = -amp * w**3 * np.cos(w * t)
    d1, d2 = backward_difference(x, t, 1)[2:], backward_difference(x, t, 2)[2:]
    dx, ddx, dddx = dx[2:], ddx[2:], dddx[2:]
    assert np.max(np.abs(d1 - dx + h / 2 * ddx)) <= h**2 / 6 * amp * w**3
    assert np.max(np.abs(d2 - ddx + h * dddx)) <= 0.75 * h**2 * amp * w**4
    # the first-order lag is there: the error is that term, not smaller
    assert np.max(np.abs(d1 - dx)) == pytest.approx(h / 2 * amp * w**2, rel=0.1)
    assert np.max(np.abs(d2 - ddx)) == pytest.approx(h * amp * w**3, rel=0.1)
    with pytest.raises(ValueError, match="order must be 1 or 2"):
        backward_difference(x, t, 3)


def test_the_filters_truth_is_their_input_and_its_differences_without_an_airframe():
    """z0's true signal is its filter's input column; z1's (and the REDBTD's z2) the input's
    backward differences, from the fcs_ columns alone: no plant state, no airframe needed."""
    t = np.arange(100) * 0.04
    cols = {"t": t, "fcs_td_phi_in": np.sin(t), "fcs_smbf_y_in": t**2}
    c = truth.WithTruth(cols, None)
    assert truth.TRUTH["td_phi_d0"] == "fcs_td_phi_in"
    assert truth.TRUTH["smbf_y_z0"] == "fcs_smbf_y_in"
    for name, (col, order) in (("td_phi_d1", ("fcs_td_phi_in", 1)),
                               ("td_phi_d2", ("fcs_td_phi_in", 2)),
                               ("smbf_y_z1", ("fcs_smbf_y_in", 1))):
        key = truth.TRUTH[name]
        assert key in c and key in list(c)
        np.testing.assert_array_equal(c[key], backward_difference(cols[col], t, order))
    np.testing.assert_allclose(c["true_smbf_y_z1"][1:], t[1:] + t[:-1], rtol=1e-12)  # t^2
    assert "true_td_theta_d1" not in c and "true_v_x_ned" not in c  # not logged, no airframe
    assert set(c) == set(cols) | {"true_td_phi_d1", "true_td_phi_d2", "true_smbf_y_z1"}


@pytest.fixture(scope="module")
def fcs4_flight(tmp_path_factory):
    out = tmp_path_factory.mktemp("fcs4")
    r = run(load_scenario("scenario1"), RunOptions(controller="fcs4", duration=6.0, out=out))
    assert r.status == "completed", r.reason
    return load_run(r.run_dir)


@pytest.mark.parametrize("name, prefix, estimates", [
    ("redbtd.png", "td_", [f"td_{a}_d{k}" for a in ("phi", "theta") for k in range(3)]),
    ("smbf.png", "smbf_", [f"smbf_{a}_z{k}" for a in "xyz" for k in range(2)])])
def test_the_reports_differentiator_figures_draw_each_estimates_input_under_it(
        fcs4_flight, tmp_path, monkeypatch, name, prefix, estimates):
    """An FCS4 flight's redbtd.png and smbf.png jobs carry the truth mapping, and each panel
    draws the estimate over a grey 'true' line: the logged input under z0, its backward
    differences (computed here from the logged columns by numpy) under the derivatives; the
    inputs have no panel of their own; the title says what the grey line is."""
    cols = report._truth_over(fcs4_flight)
    jobs = {args[1].name: (fn, args) for fn, args in report.figure_jobs([("fcs4", cols)],
                                                                         tmp_path)}
    fn, args = jobs[name]
    assert fn is figures.internals and args[3] == prefix and args[5] is truth.TRUTH
    assert args[2].endswith(report.TRUE_SIGNALS[prefix])
    seen = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: seen.append(fig) or path)
    figures.draw((fn, args))
    (fig,) = seen
    t = np.asarray(fcs4_flight.cols["t"], float)
    assert [ax.get_ylabel().split(",")[0] for ax in fig.axes] == estimates
    for ax, est in zip(fig.axes, estimates):
        lines = {line.get_label(): (i, line) for i, line in enumerate(ax.lines)}
        assert set(lines) == {"true", "fcs4"}
        assert lines["true"][0] < lines["fcs4"][0]  # drawn first: under the estimate
        np.testing.assert_array_equal(lines["fcs4"][1].get_ydata(), fcs4_flight.cols["fcs_" + est])
        base = est.rsplit("_", 1)[0]
        x = np.asarray(fcs4_flight.cols[f"fcs_{base}_in"], float)
        order = int(est[-1])
        want = [x, np.diff(x) / np.diff(t), np.diff(x, 2) / np.diff(t)[1:] ** 2][order]
        got = np.asarray(lines["true"][1].get_ydata(), float)
        assert np.isnan(got[:order]).all()
        np.testing.assert_allclose(got[order:], want, rtol=1e-6, atol=1e-9)
        assert np.ptp(want) > 0.0
