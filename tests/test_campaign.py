"""pil-campaign: a campaign file refused before any flight with one line naming file, key and
range; the same file gives the same table whatever the number of workers, on a LocalCluster and
on a real `dask scheduler` with two `dask worker` processes on 127.0.0.1; a worker killed
mid-campaign has its flight flown again and counted once; --resume flies only what is missing.
The reference values come from one flight of the same flight by bench.run itself, and from the
distributions' definitions."""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import default_signals
import pytest

from pil_bench.bench import RunOptions, run
from pil_bench.campaign import doc, draws, spec, table
from pil_bench.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
# what a worker and the command need: pil_bench importable (installed, or this tree on the path
# when the tests run from a checkout, whatever the process's working directory)
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT),
                                                                os.environ.get("PYTHONPATH")])))
CLI = "import sys; from pil_bench.campaign.cli import main; sys.exit(main(sys.argv[1:]))"
SMALL = """
name = "small"
seed = 7
samples = {samples}
scenarios = ["scenario2"]
duration = {duration}
study = "tsmbaadc"

[[controllers]]
name = "fcs2"

[[controllers]]
name = "fcs4"
param_set = "25hz"

[dispersions."wind.w20"]
distribution = "uniform"
low = 0.0
high = 25.0

[dispersions."uncertainty.jxx_scale"]
distribution = "normal"
mean = 1.0
sigma = 0.1
low = 0.8
high = 1.2

[dispersions."sensors.position.sigma[0]"]
distribution = "loguniform"
low = 0.005
high = 0.04
"""
TIMING = {"wall_s", "loop_s", "steps_per_s", "rtt_p50_ms", "rtt_p99_ms", "rtt_max_ms", "run",
          "worker_s"}


def _file(tmp_path: Path, samples: int = 2, duration: float = 2.0, extra: str = "",
          name: str = "small.toml") -> Path:
    path = tmp_path / name
    path.write_text(SMALL.format(samples=samples, duration=duration) + extra)
    return path


def _cli(*args, timeout: float = 600, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", CLI, *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=ENV, **kw)


def _rows(folder: Path) -> dict:
    """The table by flight key, without the columns that are wall-clock measurements; a NaN
    cell (e.g. the chattering parts of a flight too short to have them) as None, so that two
    tables of the same flights compare equal."""
    rows = table.read(folder)
    assert len({r["key"] for r in rows}) == len(rows)
    return {r["key"]: {k: v for k, v in _cells(r).items() if k not in TIMING} for r in rows}


def _cells(row: dict) -> dict:
    """A row with its NaN cells as None, so that equal rows compare equal."""
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}


# --------------------------------------------------------------- refused before any flight
@pytest.mark.parametrize("extra, where, why", [
    ('[dispersions."wind.mean_from_deg"]\ndistribution = "uniform"\nlow = 0.0\nhigh = 400.0\n',
     "dispersions.wind.mean_from_deg.high", "400 is outside wind.mean_from_deg's range "
                                            "(at most 360)"),
    ('[dispersions."uncertainty.ct_scale"]\ndistribution = "normal"\nmean = 1.0\nsigma = 0.1\n',
     "dispersions.uncertainty.ct_scale.low", "is required with distribution = 'normal'"),
    ('[dispersions."sensors.gyro.bias"]\ndistribution = "uniform"\nlow = 0.0\nhigh = 0.1\n',
     "dispersions.sensors.gyro.bias", "is a vector of 3: draw one element"),
    ('[dispersions."trajectory.a"]\ndistribution = "uniform"\nlow = 1.0\nhigh = 2.0\n',
     "dispersions.trajectory.a", "is not a number of a scenario"),
    ('[dispersions."sensors.velocity.sigma[0]"]\ndistribution = "uniform"\nlow = 0\nhigh = 1\n',
     "dispersions.sensors.velocity.sigma[0]", "has [sensors.velocity] off"),
    ('[[controllers]]\nname = "fcs9"\n', "controllers[2].name", "unknown controller 'fcs9'"),
    ('[[controllers]]\nname = "fcs2"\n', "controllers", "two entries are labelled 'fcs2'"),
    ('[[controllers]]\nname = "fcs1"\nparams = { NO_SUCH = 1.0 }\n', "controllers[2].params",
     "unknown parameter 'NO_SUCH'"),
    ('wobble = 3\n', "wobble", "unknown key"),
])
def test_a_bad_campaign_is_refused_naming_file_key_and_range(tmp_path, extra, where, why):
    path = tmp_path / "bad.toml"
    body = SMALL.format(samples=2, duration=2.0)
    path.write_text(body + extra if extra.startswith("[") else extra + body)  # a top-level key
    with pytest.raises(ConfigError) as err:
        spec.load(path)
    assert err.value.file == str(path) and err.value.key == where and why in err.value.reason


def test_the_cli_refuses_in_one_line_before_any_folder(tmp_path):
    path = _file(tmp_path, extra='[dispersions."faults.loss"]\ndistribution = "uniform"\n'
                                 'low = 0.0\nhigh = 2.0\n')
    out = _cli(path, "--out", tmp_path / "out", timeout=120)
    assert out.returncode == 2 and not (tmp_path / "out").exists()
    assert out.stderr.strip() == (f"pil-campaign: {path}: dispersions.faults.loss.high: 2 is "
                                  f"outside faults.loss's range (at most 1)")


@pytest.mark.parametrize("where, why", [
    (["--scheduler", "tcp://127.0.0.1:1", "--out", "{tmp}/out"],
     "pil-campaign: --scheduler tcp://127.0.0.1:1: cannot reach it (connection refused: "
     "nothing listens on 127.0.0.1:1)"),
    (["--out", "{tmp}/a-file"], "pil-campaign: --out: {tmp}/a-file is a file, not a folder"),
    (["--out", "/proc/pil-campaign-test"], "pil-campaign: --out: cannot make a folder in /proc"),
])
def test_a_refusal_writes_no_folder(tmp_path, where, why):
    path = _file(tmp_path)
    (tmp_path / "a-file").write_text("not a folder\n")
    before = sorted(tmp_path.rglob("*"))
    out = _cli(path, *[w.format(tmp=tmp_path) for w in where], timeout=120)
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert out.stderr.startswith(why.format(tmp=tmp_path)), out.stderr
    assert sorted(tmp_path.rglob("*")) == before  # nothing written: the next attempt is free


@pytest.mark.parametrize("path", sorted((ROOT / "campaigns").glob("*.toml")),
                         ids=lambda p: p.name)
def test_each_campaign_file_of_the_tree_is_accepted(path):
    c = spec.load(path)
    draws.check_first(c)
    if c.data["search"]:
        assert spec.search(c)["gains"]


def test_docs_campaigns_md_is_the_page_the_schema_renders():
    page = (ROOT / "docs" / "campaigns.md").read_text(encoding="utf-8")
    assert page == doc.render(), "stale: python -m pil_bench.campaign.doc > docs/campaigns.md"


# --------------------------------------------------------------- draws and flights
def test_each_sample_draws_within_its_distribution_whatever_else_is_drawn(tmp_path):
    c = spec.load(_file(tmp_path, samples=40))
    flights = draws.flights(c)
    assert [f.key for f in flights[:4]] == ["scenario2/0/fcs2", "scenario2/0/fcs4-25hz",
                                            "scenario2/1/fcs2", "scenario2/1/fcs4-25hz"]
    w20 = [f.draws["wind.w20"] for f in flights[::2]]
    assert all(0.0 <= v <= 25.0 for v in w20) and len(set(w20)) == 40
    pos = [f.draws["sensors.position.sigma[0]"] for f in flights[::2]]
    assert all(0.005 <= v <= 0.04 for v in pos)
    # log-uniform: the log of the draws has the mean of the log-interval's middle (n = 40,
    # its std is (ln 8 / sqrt 12) / sqrt 40 = 0.095: 4 sigma)
    mid = (math.log(0.005) + math.log(0.04)) / 2
    assert abs(sum(map(math.log, pos)) / len(pos) - mid) < 0.38
    # both entries of a sample fly the same draws and seed; the draws are in the scenario flown
    a, b = flights[0], flights[1]
    assert a.draws == b.draws and a.seed == b.seed and a.scenario.data == b.scenario.data
    assert a.scenario.data["wind"]["w20"] == a.draws["wind.w20"]
    assert a.scenario.data["sensors"]["position"]["sigma"][0] == \
        a.draws["sensors.position.sigma[0]"]
    assert a.scenario.data["sensors"]["position"]["sigma"][1:] == [0.02, 0.02]
    # a sample's draws do not depend on which samples are asked for, nor on another dispersion
    again = draws.flights(c, samples=range(7, 9))
    assert [f.draws for f in again] == [f.draws for f in flights[14:18]]
    more = spec.load(_file(tmp_path, samples=40, name="more.toml", extra=(
        '[dispersions."wind.mean_from_deg"]\ndistribution = "choice"\nvalues = [0.0, 90.0]\n')))
    other = draws.flights(more)
    assert all(f.draws["wind.w20"] == g.draws["wind.w20"] for f, g in zip(flights, other))
    assert {f.draws["wind.mean_from_deg"] for f in other} == {0.0, 90.0}


# --------------------------------------------------------------- one table, any engine
def test_a_part_of_the_table_keeps_every_rows_cells(tmp_path):
    """Rows of one part with different columns (a refused flight has no metrics; a searched
    set's flight has its gains): each read back with its own cells, None where it had none."""
    import pyarrow.parquet as pq

    rows = [{"key": "s/0/a", "status": "refused", "reason": "no"},
            {"key": "s/0/b", "status": "completed", "ise_x": 0.25, "d:gain:k1_x": 0.125},
            {"key": "s/1/a", "status": "completed", "ise_x": 0.5}]
    tab = table.Table(tmp_path)
    for r in rows:
        assert tab.append(r)
    assert not tab.append(rows[0])  # a key once
    tab.flush()
    assert len(list((tmp_path / "table").glob("part-*.parquet"))) == 1
    names = ["key", "status", "reason", "ise_x", "d:gain:k1_x"]
    want = [{n: r.get(n) for n in names} for r in rows]
    assert pq.read_table(tmp_path / "table").to_pylist() == want
    assert table.read(tmp_path) == want


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A small campaign flown with --jobs 1: its folder."""
    tmp = tmp_path_factory.mktemp("reference")
    path = _file(tmp)
    out = _cli(path, "--jobs", 1, "--out", tmp / "out", "--quiet")
    assert out.returncode == 0, out.stderr
    return path, tmp / "out" / "campaign-small"


def test_a_campaign_row_is_the_flight_bench_run_flies(reference, tmp_path):
    path, folder = reference
    rows = _rows(folder)
    assert len(rows) == 4 and {r["status"] for r in rows.values()} == {"completed"}
    f = next(f for f in draws.flights(spec.load(path)) if f.key == "scenario2/1/fcs4-25hz")
    r = run(f.scenario, RunOptions(link="inproc", controller="fcs4", param_set="25hz",
                                   seed=f.seed, duration=2.0, out=tmp_path))
    row = rows["scenario2/1/fcs4-25hz"]
    assert [row[f"ise_{a}"] for a in "xyz"] == [r.metrics["ise"][a] for a in "xyz"]
    assert row["iadu_u_phi"] == r.metrics["iadu"]["u_phi"] and row["steps"] == 50
    assert row["d:wind.w20"] == f.draws["wind.w20"] and row["seed"] == f.seed
    report = (folder / "report.md").read_text()
    assert "FCS4 has the smallest ISE on x (Tables 3, 5) | " in report
    assert (folder / "ise-ecdf-scenario2.png").is_file()
    assert not (folder / "runs").exists()  # every flight completed: no folder kept


def test_two_workers_fill_the_same_table(reference, tmp_path):
    path, folder = reference
    out = _cli(path, "--jobs", 2, "--out", tmp_path, "--quiet", "--keep-runs")
    assert out.returncode == 0, out.stderr
    two = tmp_path / "campaign-small"
    assert _rows(two) == _rows(folder)
    kept = sorted(p.name for p in (two / "runs").iterdir())
    assert len(kept) == 4 and all((two / "runs" / k / "steps.parquet").is_file() for k in kept)


JUDGED = """
name = "judged"
seed = 3
samples = 2
scenarios = ["scenario2"]
duration = 12.0
study = "tsmbaadc"

[[controllers]]
name = "fcs2"

[[controllers]]
name = "fcs3"

[[controllers]]
name = "fcs4"
param_set = "25hz"

[dispersions."wind.w20"]
distribution = "uniform"
low = 0.0
high = 25.0
"""
INPUTS = ("u_z", "u_phi", "u_theta", "u_psi")  # the table's columns as docs/campaigns.md names them


def test_the_studys_claims_are_judged_on_the_table_the_flights_fill(tmp_path):
    """Every controller each claim of the paper names, flown long enough for the chatter parts
    (12 s: 300 steps): each claim's count in report.json is the one judged here by hand, sample
    by sample, from the table's columns as docs/campaigns.md names them. (The campaign above
    flies no FCS3, and there FCS4's chatter verdict held of no column at all.)"""
    path = tmp_path / "judged.toml"
    path.write_text(JUDGED)
    out = _cli(path, "--jobs", 2, "--out", tmp_path, "--quiet")
    assert out.returncode == 0, out.stderr
    folder = tmp_path / "campaign-judged"
    rows = table.read(folder)
    assert all(m in rows[0] for m in spec.METRICS)  # what a search's objective may sum
    cells = {s: {r["controller"]: r for r in rows if r["sample"] == s} for s in (0, 1)}
    assert all(r["status"] == "completed" for r in rows)
    # the seeded flights chatter on some inputs and not others: the verdicts are not vacuous
    assert {r[f"chattering_{u}"] for r in rows for u in INPUTS} == {True, False}
    want = {}
    for a in "xyz":
        want[f"smallest_ise_{a}"] = sum(c["fcs4"][f"ise_{a}"] < min(c["fcs2"][f"ise_{a}"],
                                                                     c["fcs3"][f"ise_{a}"])
                                        for c in cells.values())
    for u in INPUTS:
        want[f"iadu_order_{u}"] = sum(c["fcs4"][f"iadu_{u}"] < c["fcs2"][f"iadu_{u}"]
                                      < c["fcs3"][f"iadu_{u}"] for c in cells.values())
    want["chattering_free"] = sum(not any(c["fcs4"][f"chattering_{u}"] for u in INPUTS)
                                  for c in cells.values())
    want["fcs3_chatters"] = sum(any(c["fcs3"][f"chattering_{u}"] for u in INPUTS)
                                for c in cells.values())
    import json

    judged = json.loads((folder / "report.json").read_text())["scenarios"]["scenario2"]["claims"]
    assert {c["claim"]: (c["held"], c["judged"]) for c in judged} == {
        k: (n, 2) for k, n in want.items()}
    report = (folder / "report.md").read_text()
    assert f"| FCS3 (IBSMC) chatters (section 4.2.1) | {want['fcs3_chatters']} of 2 |" in report


@pytest.mark.slow
def test_resume_flies_only_what_the_table_lacks(reference, tmp_path):
    import shutil

    import pyarrow as pa
    import pyarrow.parquet as pq

    path, folder = reference
    copy = tmp_path / "campaign-small"
    shutil.copytree(folder, copy)
    rows = table.read(copy)
    for part in (copy / "table").glob("part-*"):
        part.unlink()
    pq.write_table(pa.Table.from_pylist(rows[:1]), copy / "table" / "part-000000.parquet")
    out = _cli(path, "--out", tmp_path, "--quiet", timeout=120)  # without --resume: refused
    assert out.returncode == 2 and "--resume" in out.stderr
    out = _cli(path, "--out", tmp_path, "--quiet", "--resume")
    assert out.returncode == 0, out.stderr
    again = table.read(copy)
    # the row held was not flown again (its wall time is the same)
    assert _cells(again[0]) == _cells(rows[0])
    assert _rows(copy) == _rows(folder)
    (copy / "campaign.toml").write_text(path.read_text().replace("samples = 2", "samples = 3"))
    out = _cli(path, "--out", tmp_path, "--quiet", "--resume", timeout=120)
    assert out.returncode == 2 and "is not the file" in out.stderr  # a changed file: refused


# --------------------------------------------------------------- a real dask cluster
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def _cluster(tmp_path: Path, n: int = 2, name: str = "cluster"):
    """`dask scheduler` and ``n`` `dask worker` processes (one thread each) on 127.0.0.1: its
    address, the scheduler's process and the workers'."""
    port = _free_port()
    dask = str(Path(sys.executable).parent / "dask")  # dask's command, installed with it
    log = open(tmp_path / f"{name}.log", "w")
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--dashboard-address", ":0"],
                                 stdout=log, stderr=log, cwd=tmp_path, env=ENV)
    address = f"tcp://127.0.0.1:{port}"
    workers = []
    try:
        for _ in range(n):
            workers.append(subprocess.Popen(
                [dask, "worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                 "--dashboard-address", ":0", "--local-directory", str(tmp_path / name)],
                stdout=log, stderr=log, cwd=tmp_path, env=ENV))
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(n, timeout=120)
        yield address, scheduler, workers
    finally:
        for p in workers + [scheduler]:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in workers + [scheduler]:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


@pytest.fixture
def cluster(tmp_path):
    """`dask scheduler` and two `dask worker` processes (one thread each) on 127.0.0.1."""
    with _cluster(tmp_path) as (address, _, workers):
        yield address, workers


def test_a_campaign_on_a_running_scheduler_and_two_workers(reference, cluster, tmp_path):
    path, folder = reference
    address, _ = cluster
    out = _cli(path, "--scheduler", address, "--out", tmp_path / "out", "--quiet",
               "--keep-runs", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    there = tmp_path / "out" / "campaign-small"
    assert _rows(there) == _rows(folder)
    kept = list((there / "runs").iterdir())  # sent back from the workers as bytes
    assert len(kept) == 4 and all((k / "run.json").is_file() for k in kept)


@pytest.mark.slow
def test_a_worker_killed_mid_campaign_has_its_flight_flown_again(reference, cluster, tmp_path):
    """SIGKILL to one worker's process while flights fly (its nanny starts another): the
    scheduler gives its flight to a worker again; the table holds every flight, once, with the
    numbers of the reference campaign."""
    import psutil

    path, folder = reference
    address, workers = cluster
    longer = _file(tmp_path, samples=4, duration=40.0, name="longer.toml")
    proc = subprocess.Popen([sys.executable, "-c", CLI, str(longer), "--scheduler", address,
                             "--out", str(tmp_path / "out"), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    victim = psutil.Process(workers[0].pid)
    deadline = time.monotonic() + 240
    killed = None
    while time.monotonic() < deadline and killed is None:
        for child in victim.children(recursive=True):  # the worker under its nanny
            try:
                if any(f.path.endswith("steps.bin") for f in child.open_files()):  # flying
                    child.kill()
                    killed = child.pid
                    break
            except psutil.Error:
                pass
        time.sleep(0.05)
    out, err = proc.communicate(timeout=600)
    assert killed is not None, "no worker was seen flying"
    assert proc.returncode == 0, err
    rows = _rows(tmp_path / "out" / "campaign-small")
    assert sorted(rows) == sorted(f.key for f in draws.flights(spec.load(longer)))
    # the same flights as a campaign of the same file flown without any kill
    ref = _cli(longer, "--jobs", 2, "--out", tmp_path / "ref", "--quiet")
    assert ref.returncode == 0, ref.stderr
    assert rows == _rows(tmp_path / "ref" / "campaign-small")


@pytest.mark.slow
def test_ctrl_c_keeps_what_ended_and_resume_flies_the_rest(reference, tmp_path):
    """SIGINT to the whole process group (as a terminal's Ctrl-C) while a flight is in the air:
    exit 130, every row in the table is of a flight that ended, none interrupted; --resume then
    fills the table as the reference campaign's. A flight is in the air while its folder is in
    the worker's temporary directory (campaign/fly.py), here the command's own TMPDIR: polled,
    it is seen within milliseconds of its start (its 2 s fly in a few tens of them; watching the
    processes' open files with psutil missed all four on a fresh clone, and the SIGINT, sent at
    the deadline, met a command that had finished)."""
    path, folder = reference
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.Popen(default_signals.argv([sys.executable, "-c", CLI, str(path), "--jobs",
                                                  "1", "--out", str(tmp_path), "--quiet"]),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ENV | {"TMPDIR": str(tmp)}, start_new_session=True)
    deadline = time.monotonic() + 240
    while not any(tmp.glob("pil-campaign-*/*/steps.bin")):
        ended = proc.poll() is not None
        assert not ended and time.monotonic() < deadline, (
            "no flight was seen in the air" + (f": {proc.communicate()[1]}" if ended else ""))
        time.sleep(0.002)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "--resume flies the rest" in err
    rows = _rows(tmp_path / "campaign-small")
    assert len(rows) < 4 and all(r["status"] == "completed" for r in rows.values())
    again = _cli(path, "--jobs", 1, "--out", tmp_path, "--quiet", "--resume")
    assert again.returncode == 0, again.stderr
    assert _rows(tmp_path / "campaign-small") == _rows(folder)


def test_a_second_ctrl_c_while_the_flights_stop_still_ends_with_the_table_and_report(
        tmp_path, ctrl_c_twice, capsys):
    """One Ctrl-C can reach the command twice (`timeout -s INT` signals the process, then its
    group): a SIGINT once the first row is taken, and another while the flights are being
    stopped, to this very process. It ends as after one: exit 130 naming what the table holds,
    and report.md counts those rows."""
    from pil_bench.campaign import cli, run

    seen = ctrl_c_twice(run, "_take", when=bool)  # once a row is added to the table
    path = _file(tmp_path, samples=3, duration=2.0)
    code = cli.main([str(path), "--jobs", "1", "--out", str(tmp_path), "--quiet"])
    folder = tmp_path / "campaign-small"
    rows = table.read(folder)
    assert code == 130 and 1 <= len(rows) < 6, seen
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        f"pil-campaign: interrupted; the table holds {len(rows)} of 6: --resume flies the rest. "
        f"Report: {folder / 'report.md'}")
    assert f"{len(rows)} flights in the table of the 6" in (folder / "report.md").read_text()


def test_a_second_command_at_once_starts_its_cluster_without_a_word_about_dask_s_port():
    """Two --jobs commands at once (or a user's own dask dashboard): dask's scheduler serves its
    HTTP routes on port 8787 when nothing says otherwise, and the second one printed a
    three-line UserWarning that the port was taken. With 8787 held here, an engine starts
    without a warning, its scheduler's HTTP server on loopback."""
    import warnings

    from pil_bench.flights import Engine

    held = socket.socket()
    with contextlib.closing(held):
        try:
            held.bind(("127.0.0.1", 8787))
            held.listen()
        except OSError:
            pass  # taken already: by something else, which is the case this test is about
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            with Engine(1) as engine:
                http = engine.cluster.scheduler.http_server
                port = http.port
    assert [str(w.message) for w in seen if issubclass(w.category, UserWarning)] == []
    assert port != 8787 and http.address == "127.0.0.1"


def test_a_lost_scheduler_is_the_reason_whatever_a_future_raised_as_it_went():
    """The scheduler killed while a flight's result was being gathered: that future raised
    dask's CommClosedError, and pil-campaign gave its text as the reason in place of the lost
    scheduler (a fresh clone's slow suite, the test below). Once the client has lost its
    scheduler, that is the reason; with the scheduler up, what a future raised (KilledWorker
    after dask's retries); with nothing raised, the futures were cancelled with the workers."""
    from types import SimpleNamespace

    from pil_bench.campaign.run import _lost

    def engine(status):
        return SimpleNamespace(client=SimpleNamespace(
            status=status, scheduler=SimpleNamespace(address="tcp://10.0.0.1:8786")))

    gathered = "CommClosedError: in <TCP (closed) ConnectionPool.gather local=... remote=...>"
    for status in ("connecting", "closed"):
        assert _lost(engine(status), gathered) == "the scheduler tcp://10.0.0.1:8786 was lost"
    assert _lost(engine("running"), "KilledWorker: ('fly-1', ...)") == (
        "KilledWorker: ('fly-1', ...)")
    assert _lost(engine("running"), "") == "the scheduler's workers were lost"


@pytest.mark.slow
def test_a_lost_scheduler_ends_in_one_line_and_resume_on_another_completes_it(tmp_path):
    """The scheduler SIGKILLed once the client holds a finished flight: the command ends with a
    one-line error and a non-zero status, the table holds the flights that finished (each
    landed run folder's flight is a row); --resume against a new scheduler flies the rest, each
    flight's key once in the table, the rows held before not flown again."""
    path = _file(tmp_path, samples=3, duration=10.0, name="lost.toml")
    folder = tmp_path / "out" / "campaign-small"
    with _cluster(tmp_path, 1, "first") as (address, scheduler, _):
        proc = subprocess.Popen([sys.executable, "-c", CLI, str(path), "--scheduler", address,
                                 "--out", str(tmp_path / "out"), "--quiet", "--keep-runs"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=ENV)
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None and not any(
                (folder / "runs").glob("scenario2-*")):  # a flight landed on the client's disk
            time.sleep(0.05)
        scheduler.kill()
        out, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err
    held = table.read(folder)
    planned = len(draws.flights(spec.load(path)))
    assert err.strip().count("\n") == 0 and re.fullmatch(
        rf"pil-campaign: {planned - len(held)} flights not flown \(the scheduler {address} "
        rf"was lost\); the table holds {len(held)} of {planned}: --resume flies the rest\. "
        rf"Report: .*report\.md", err.strip()), err
    landed = {p.name for p in (folder / "runs").iterdir()}
    assert 1 <= len(held) < planned and all(r["status"] == "completed" for r in held)
    assert {r["key"].replace("/", "-") for r in held} == landed
    with _cluster(tmp_path, 1, "second") as (address, _, _):
        again = _cli(path, "--scheduler", address, "--out", tmp_path / "out", "--quiet",
                     "--resume")
    assert again.returncode == 0, again.stderr
    import pyarrow.parquet as pq

    rows = pq.read_table(folder / "table").to_pylist()  # every part's rows, none merged
    assert sorted(r["key"] for r in rows) == sorted(f.key for f in draws.flights(spec.load(path)))
    by_key = {r["key"]: r for r in rows}
    assert all(_cells(by_key[r["key"]]) == _cells(r) for r in held)


@pytest.mark.slow
def test_progress_with_an_eta_is_on_stderr_unless_quiet(tmp_path):
    path = _file(tmp_path, samples=1, duration=1.0)
    shown = _cli(path, "--jobs", 1, "--out", tmp_path / "shown")
    assert shown.returncode == 0, shown.stderr
    bars = re.findall(r"^small .*? (\d+)/(\d+) .*ETA", shown.stderr, re.M)
    assert bars and bars[-1] == ("2", "2"), shown.stderr
    assert shown.stdout == ""
    quiet = _cli(path, "--jobs", 1, "--out", tmp_path / "quiet", "--quiet")
    assert quiet.returncode == 0, quiet.stderr
    assert not re.search(r"\d+/\d+|ETA", quiet.stderr), quiet.stderr


def test_a_search_may_follow_its_campaign_and_each_mode_resumes_its_own_table(tmp_path):
    """The README's order, the campaign then --search, needs no --resume: the two fill tables
    of their own. Without --resume a mode whose table has rows is refused with the command that
    flies what it is missing; a changed file is refused either way."""
    from pil_bench.campaign.cli import _folder

    path = tmp_path / "c.toml"
    path.write_text("# a campaign\n")
    folder = tmp_path / "campaign-c"
    (folder / "table").mkdir(parents=True)
    (folder / "campaign.toml").write_text("# a campaign\n")
    (folder / "table" / "part-000000.parquet").write_bytes(b"")
    assert _folder(folder, path, resume=False, search=True) == b"# a campaign\n"
    with pytest.raises(ConfigError) as refused:
        _folder(folder, path, resume=False, search=False)
    assert refused.value.reason == (f"{folder} holds this campaign already: pil-campaign {path} "
                                    f"--resume flies what it is missing, or remove the folder")
    (folder / "held-back" / "table").mkdir(parents=True)
    (folder / "held-back" / "table" / "part-000000.parquet").write_bytes(b"")
    with pytest.raises(ConfigError) as refused:
        _folder(folder, path, resume=False, search=True)
    assert f"pil-campaign {path} --search --resume" in refused.value.reason
    assert _folder(folder, path, resume=True, search=True) == b"# a campaign\n"
    path.write_text("# another\n")
    for resume in (False, True):
        with pytest.raises(ConfigError, match="is not the file"):
            _folder(folder, path, resume=resume, search=False)
