"""The step file: rows streamed to steps.bin, ended as steps.parquet, exported as steps.csv, read
back to the same float64 in every form; figures of merit from chunks equal to scipy/numpy on the
whole arrays; the reference sampled in chunks equal to one sampling of the whole run; a figure
reads only the columns it draws."""

import csv
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import trapezoid

from pil_bench import figures
from pil_bench.bench import ReferenceChunks
from pil_bench.metrics import COLUMNS, percentiles_chunks, run_metrics_chunks
from pil_bench.recorder import Recorder, Steps, export_csv, iter_steps, read_steps
from pil_bench.rng import NormalTriples, stream
from pil_bench.studies.tsmbaadc.report import figure_jobs
from pil_bench.trajectory import check, from_config

NAMES = ["t", "a", "b"]
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)


def _record(folder, rows, columns=NAMES, end=True):
    folder.mkdir(parents=True, exist_ok=True)
    rec = Recorder(folder, columns, {"what": "test"})
    for r in rows:
        rec.row(list(r))
    if end:
        rec.finish("completed", "test")
    else:
        rec.flush()
    return rec


def _same_bits(a, b) -> bool:
    """Equal as float64 bit patterns, except that any NaN equals any NaN."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all((a.view(np.int64) == b.view(np.int64))
                                              | (np.isnan(a) & np.isnan(b))))


def test_a_flight_stopped_between_a_rows_write_and_its_count_records_the_rows_on_disk(
        tmp_path):
    """A signal can stop the flight after a row's bytes are written and before it is counted,
    or inside a write: run.json once said 84 rows of the 85 on disk (a fresh clone's CI).
    settled_rows counts the step file's whole rows (3 x 8 bytes each here) and cuts off a row
    cut short."""
    import os

    rec = _record(tmp_path, [(0.0, 1.0, 2.0), (0.04, 1.0, 2.0)], end=False)
    os.write(rec._fd, np.array([0.08, 1.0, 2.0]).tobytes())  # written, not yet counted
    assert rec.rows == 2 and rec.settled_rows() == 3
    os.write(rec._fd, np.array([0.12, 1.0]).tobytes())  # two of a row's three floats
    assert rec.settled_rows() == 3 and (tmp_path / "steps.bin").stat().st_size == 3 * 24
    rec.finish("interrupted", "test")
    assert rec.info["rows"] == 3 == len(read_steps(tmp_path)["t"])


@settings(max_examples=40, deadline=None)
@given(rows=st.lists(st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT), min_size=0, max_size=40))
def test_rows_read_back_bit_for_bit_from_parquet_bin_and_csv(tmp_path_factory, rows):
    """Every float64 (NaN, +-inf, -0.0, subnormals) survives each form: steps.bin while flying,
    steps.parquet after, steps.csv as pil-export writes it, read back by Python's own csv and
    float() (the reader a spreadsheet user's script would use)."""
    want = np.array(rows, dtype=float).reshape(-1, 3)
    flying = tmp_path_factory.mktemp("flying")
    _record(flying, rows, end=False)
    ended = tmp_path_factory.mktemp("ended")
    _record(ended, rows)
    assert (ended / "steps.parquet").is_file() and not (ended / "steps.bin").exists()
    for folder in (flying, ended):
        got = read_steps(folder)
        assert list(got) == NAMES
        assert all(_same_bits(got[n], want[:, i]) for i, n in enumerate(NAMES))
    path = export_csv(ended)
    with open(path, newline="") as fh:
        lines = list(csv.reader(fh))
    assert lines[0] == NAMES and len(lines) == len(rows) + 1
    text = np.array([[float(v) for v in line] for line in lines[1:]]).reshape(-1, 3)
    assert _same_bits(text, want)
    got = read_steps(ended)  # the parquet, not the csv beside it
    assert _same_bits(got["b"], want[:, 2])


def test_a_csv_of_an_earlier_run_folder_reads_as_pythons_csv_module_reads_it(tmp_path):
    """Run folders from before steps.parquet hold steps.csv written with %.17g: read by Arrow,
    column by column and in chunks, to what csv + float() give."""
    rng = np.random.default_rng(3)
    data = rng.standard_normal((500, 3)) * [1e-8, 1.0, 1e6]
    data[::7, 1] = np.nan
    with open(tmp_path / "steps.csv", "w") as fh:
        fh.write(",".join(NAMES) + "\n")
        for r in data:
            fh.write(",".join(f"{v:.17g}" for v in r) + "\n")
    got = read_steps(tmp_path, ["b", "t"])
    assert list(got) == ["b", "t"]
    assert _same_bits(got["t"], data[:, 0]) and _same_bits(got["b"], data[:, 2])
    chunks = list(iter_steps(tmp_path, ["a"], rows=64))
    assert [len(c["a"]) for c in chunks] == [64] * 7 + [52]
    assert _same_bits(np.concatenate([c["a"] for c in chunks]), data[:, 1])


def test_a_killed_run_exported_in_part_still_reads_whole_from_its_steps_bin(tmp_path):
    """pil-export --columns on a killed run writes a steps.csv of those columns beside steps.bin:
    the readers (pil-report, pil-plot) still get every column, from the flight's own record."""
    _record(tmp_path, [(0.0, 1.0, 2.0), (0.04, 3.0, 4.0)], end=False)
    export_csv(tmp_path, columns=["t", "a"])
    assert (tmp_path / "steps.csv").read_text() == "t,a\n0,1\n0.04,3\n"
    got = read_steps(tmp_path)
    assert list(got) == NAMES and got["b"].tolist() == [2.0, 4.0]


def test_a_killed_runs_last_record_cut_short_is_dropped(tmp_path):
    _record(tmp_path, [(0.0, 1.0, 2.0), (0.04, 3.0, 4.0)], end=False)
    with open(tmp_path / "steps.bin", "ab") as fh:
        fh.write(np.array([0.08, 5.0]).tobytes())  # two of three values: killed mid-record
    got = read_steps(tmp_path)
    assert got["a"].tolist() == [1.0, 3.0]


def test_chunks_of_steps_parquet_are_its_row_groups_joined_in_order(tmp_path):
    rows = [(k * 0.04, float(k), -float(k)) for k in range(1000)]
    _record(tmp_path, rows)
    chunks = list(iter_steps(tmp_path, ["a"], rows=300))
    assert [len(c["a"]) for c in chunks] == [300, 300, 300, 100]
    assert np.concatenate([c["a"] for c in chunks]).tolist() == list(range(1000))


def _run_cols(rng, n, commanded=True):
    t = np.arange(n) * 0.04
    cols = {"t": t}
    for a in "xyz":
        cols[a] = rng.standard_normal(n)
        cols[f"ref_{a}"] = rng.standard_normal(n)
    for u in ("u_z", "u_phi", "u_theta", "u_psi"):
        cols[u] = rng.standard_normal(n)
        cols[f"cmd_{u}"] = rng.standard_normal(n) if commanded else np.zeros(n)
    return cols


def _split(cols, edges):
    return [{k: v[a:b] for k, v in cols.items()} for a, b in zip(edges[:-1], edges[1:])]


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 400), cuts=st.lists(st.integers(0, 400), max_size=8),
       seed=st.integers(0, 2**32 - 1), commanded=st.booleans())
def test_metrics_in_chunks_are_scipys_and_numpys_on_the_whole_arrays(n, cuts, seed, commanded):
    """ISE (eq. 86) as scipy's trapezoid of the whole error, IADU (eq. 87) as numpy's total
    variation of the whole signal, whatever the chunks (one row each, empty ones, one chunk);
    one chunk gives them to the bit."""
    rng = np.random.default_rng(seed)
    cols = _run_cols(rng, n, commanded)
    edges = [0] + sorted(min(c, n) for c in cuts) + [n]
    got = run_metrics_chunks(_split(cols, edges))
    whole = run_metrics_chunks([cols])
    prefix = "cmd_" if commanded else ""
    assert got["iadu_signal"] == whole["iadu_signal"] == ("commanded" if commanded else "applied")
    for a in "xyz":
        want = float(trapezoid((cols[a] - cols[f"ref_{a}"]) ** 2, cols["t"]))
        assert whole["ise"][a] == want
        assert got["ise"][a] == pytest.approx(want, rel=1e-12, abs=1e-300)
    for u in ("u_z", "u_phi", "u_theta", "u_psi"):
        want = float(np.abs(np.diff(cols[prefix + u])).sum())
        assert whole["iadu"][u] == want
        assert got["iadu"][u] == pytest.approx(want, rel=1e-12, abs=1e-300)
        if n > 1:
            assert got["iadu_per_s"][u] == pytest.approx(want / (cols["t"][-1] - cols["t"][0]),
                                                         rel=1e-12)


def test_a_commanded_wrench_is_judged_on_the_whole_run_not_a_chunk():
    """Zero in the first chunk and reported later: commanded. NaN in a later chunk only: the
    applied wrench, as for the whole arrays."""
    rng = np.random.default_rng(1)
    cols = _run_cols(rng, 100)
    cols["cmd_u_z"][:50] = 0.0
    assert run_metrics_chunks(_split(cols, [0, 50, 100]))["iadu_signal"] == "commanded"
    cols["cmd_u_z"][80] = np.nan
    assert run_metrics_chunks(_split(cols, [0, 50, 100]))["iadu_signal"] == "applied"
    assert run_metrics_chunks([]) == {}


@pytest.mark.parametrize("trajectory", [
    {"kind": "figure_eight", "a": 2.0, "b": 1.5, "omega": 0.3, "altitude": 1.0},
    {"kind": "bspline", "waypoints": [[0, 0, 0], [1, 2, 1], [1, 2, 1], [3, 0, 2]],
     "cruise_speed": 0.5, "min_leg": 2.0, "hold": 1.0},
    {"kind": "circle", "centre": [1.0, 2.0], "radius": 3.0, "period": 12.0, "altitude": 2.5,
     "yaw_law": "tangent"},
    {"kind": "waypoints", "points": [[0, 0, 0], [0, 0, 2], [3, 1, 2.5], [0, 3, 1]],
     "times": [1.0, 4.0, 8.0, 20.0]}])
def test_the_reference_sampled_in_chunks_is_the_whole_runs_sampling(trajectory, tmp_path,
                                                                     monkeypatch):
    """Sampled chunk by chunk, the first run of a table, and read back as a run before kept
    it (tests/test_reference_cache.py), the next: either is the whole run's one sampling."""
    monkeypatch.setenv("PIL_BENCH_CACHE", str(tmp_path))
    cfg = check(trajectory, Path("."))
    steps, dt = 1000, 1 / 37
    whole = from_config(cfg).sample(np.arange(steps) * dt)
    for _ in ("sampled", "kept"):
        ref = ReferenceChunks(cfg, dt, steps, chunk=61)
        got = [ref(k) for k in range(steps)]
        assert [g[0] for g in got] == whole.pos.tolist()
        assert [g[1] for g in got] == whole.vel.tolist()
        assert [g[2] for g in got] == whole.acc.tolist()
        assert [g[3] for g in got] == whole.yaw.tolist()
        assert [g[4] for g in got] == whole.yaw_rate.tolist()


@pytest.mark.parametrize("block", [1, 7, NormalTriples.BLOCK, 4096])
def test_normal_triples_are_the_streams_normals_in_order_whatever_the_block(monkeypatch, block):
    """Drawn block by block, the triples are the stream's normals as one numpy call over the
    whole run draws them: the block size changes when a step pays for a refill, not a number."""
    monkeypatch.setattr(NormalTriples, "BLOCK", block)
    triples = NormalTriples(stream(11, "sensors.gyro"))
    got = [v for _ in range(3 * 4096 + 5) for v in triples.next()]
    assert got == stream(11, "sensors.gyro").standard_normal(3 * (3 * 4096 + 5)).tolist()


def _flight_folder(tmp_path, n=2000):
    columns = list(dict.fromkeys(COLUMNS + ("phi", "theta", "psi", "fcs_td_x", "fcs_td_y",
                                            "wind_n", "wind_e", "wind_d", "spare")))
    rng = np.random.default_rng(0)
    rows = rng.standard_normal((n, len(columns)))
    rows[:, 0] = np.arange(n) * 0.04
    _record(tmp_path, rows.tolist(), columns)
    return columns


def test_a_figure_reads_only_the_columns_it_draws_and_its_job_carries_no_rows(tmp_path):
    _flight_folder(tmp_path / "run")
    steps = Steps(tmp_path / "run")
    jobs = figure_jobs([("one", steps)], tmp_path / "fig")
    assert max(len(pickle.dumps(job)) for job in jobs) < 2000  # the folder, not 2000 rows
    drawn = {}
    for job in jobs:
        worker = pickle.loads(pickle.dumps(job))  # as a worker process gets it
        path = figures.draw(worker)
        drawn[path.name if path else None] = set(worker[1][0][0][1]._read)
    assert drawn["positions.png"] == {"t", "x", "y", "z", "ref_x", "ref_y", "ref_z"}
    assert drawn["attitudes.png"] == {"t", "phi", "theta", "psi"}
    assert drawn["wind.png"] == {"t", "wind_n", "wind_e", "wind_d"}
    assert drawn["redbtd.png"] == {"t", "fcs_td_x", "fcs_td_y"}
    assert drawn["controls.png"] == {"t", "cmd_u_z", "cmd_u_phi", "cmd_u_theta", "cmd_u_psi"}
    assert not steps._read  # nothing was read in this process


def test_pil_export_writes_the_columns_asked_for_and_refuses_unknown_ones(tmp_path):
    _record(tmp_path / "run", [(0.0, 1.5, 2.0), (0.04, 3.0, 4.0)])
    ok = subprocess.run([sys.executable, "-m", "pil_bench.export", str(tmp_path),
                         "--columns", "a,t"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "run" / "steps.csv").read_text() == "a,t\n1.5,0\n3,0.04\n"
    bad = subprocess.run([sys.executable, "-m", "pil_bench.export", str(tmp_path / "run"),
                          "--columns", "t,nope"], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.strip() == f"pil-export: --columns: {tmp_path / 'run'} has no column nope"
    empty = subprocess.run([sys.executable, "-m", "pil_bench.export", str(tmp_path / "none")],
                           capture_output=True, text=True)
    assert empty.returncode == 2 and len(empty.stderr.strip().splitlines()) == 1


@settings(max_examples=80, deadline=None)
@given(x=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=60),
       cuts=st.lists(st.integers(0, 60), max_size=5),
       qs=st.lists(st.floats(0, 100), min_size=1, max_size=3))
def test_percentiles_in_chunks_are_numpys_of_the_whole_array(x, cuts, qs):
    """np.percentile of the finite values (its default, linear method) and their maximum, from
    chunks read again at each pass; NaN when no value is finite."""
    x = np.array(x, dtype=float)
    edges = [0] + sorted(min(c, x.size) for c in cuts) + [x.size]
    got = percentiles_chunks(lambda: [x[a:b] for a, b in zip(edges[:-1], edges[1:])], qs)
    finite = x[np.isfinite(x)]
    for q in qs:
        want = np.percentile(finite, q) if finite.size else np.nan
        assert got[f"p{q}"] == want or (np.isnan(want) and np.isnan(got[f"p{q}"]))
    assert got["max"] == finite.max() if finite.size else np.isnan(got["max"])


def test_percentiles_of_a_long_signal_with_ties_and_both_signs():
    rng = np.random.default_rng(7)
    x = np.round(rng.standard_normal(100_000), 2) * 1e-3  # many equal values
    x[::97] = np.nan
    got = percentiles_chunks(lambda: np.array_split(x, 13), (0, 1, 50, 99, 99.9, 100))
    finite = x[np.isfinite(x)]
    assert [got[f"p{q}"] for q in (0, 1, 50, 99, 99.9, 100)] == [
        np.percentile(finite, q) for q in (0, 1, 50, 99, 99.9, 100)]


def test_a_step_file_the_disk_refuses_leaves_the_rows_in_steps_bin_and_says_so(tmp_path):
    """steps.parquet cannot be written (its temporary name is taken by a folder): the run still
    ends with its status and metrics, its reason says where the rows are, and they read back."""
    from pil_bench.bench import RunOptions, run
    from pil_bench.scenario import load_scenario

    def block(done, total):
        for folder in tmp_path.iterdir():
            (folder / "steps.parquet.tmp").mkdir(exist_ok=True)

    r = run(load_scenario("scenario2"), RunOptions(duration=2.0, out=tmp_path, progress=block))
    assert r.status == "completed"
    assert r.reason.startswith("all 50 steps flown; steps.parquet not written (")
    assert r.reason.endswith("): the rows stay in steps.bin")
    assert not (r.run_dir / "steps.parquet").exists()
    assert len(read_steps(r.run_dir)["t"]) == 50 and r.metrics["ise"]["x"] > 0
