"""Run-record observers from ``observers`` / ``sql_url`` / ``mongo_url``.

Real tiny Pistonball runs (``src/main.py`` subprocesses) write their records into a private
PostgreSQL cluster (``pg_server``: 4 runs started at once) and into one SQLite file (2 at once);
each gets its own SQL record (config, status, host, captured output, result, and the metrics,
equal to its run dir's ``metrics.json``) beside its numbered file run dir. A resumed run continues
its SQL record; values longer than Sacred's PostgreSQL columns are cut. The Mongo observer is wired to ``mongomock`` (no MongoDB server can run here),
through ``MongoObserver.create_from``: a run and its resume in this process. Bad observer input
ends with exit code 2, one line naming the key, and no run dir.
"""
from __future__ import annotations

import datetime
import importlib.util
import json
import os
import platform
import sys
from unittest import mock

import mongomock
import mongomock.gridfs
import pymongo
import pytest
import sqlalchemy as sa

import pg_server
from conftest import read_metrics, sacred_run_dirs, start_main
from decomarl.records.sql_records import with_installed_driver

RUN = ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=3", "t_max=200",
       "test_nepisode=1", "use_tqdm=False", "use_tensorboard=False"]
RESUME = ["t_max=500", "test_interval=100"]  # the resumed run tests at new steps, logging new points
N_RUNS = {"postgresql": 4, "sqlite": 2}


def _read_json(path: str) -> dict:
    with open(path) as f:
        return json.load(f)


def record_id(run_dir: str) -> str:
    return _read_json(os.path.join(run_dir, "records.json"))["id"]


def read_sql(url: str) -> dict[str, dict]:
    """run_id -> the run's row (config and info parsed, host name joined) with its ``metrics``:
    {name: {"steps": [...], "values": [...]}} in insertion order."""
    engine = sa.create_engine(with_installed_driver(sa.make_url(url)))
    with engine.connect() as conn:
        rows = conn.execute(sa.text(
            "SELECT r.run_id, r.status, r.config, r.info, r.captured_out, r.result, r.start_time, "
            "r.stop_time, h.hostname FROM run r JOIN host h ON r.host_id = h.host_id")).mappings().all()
        points = conn.execute(sa.text("SELECT run_id, name, step, value FROM metric ORDER BY id")).all()
    engine.dispose()
    runs = {r["run_id"]: {**r, "config": json.loads(r["config"]), "info": json.loads(r["info"]), "metrics": {}}
            for r in rows}
    for run_id, name, step, value in points:
        series = runs[run_id]["metrics"].setdefault(name, {"steps": [], "values": []})
        series["steps"].append(step)
        series["values"].append(value)
    return runs


STALE_STEP = 10**9  # a point "logged after the checkpoint" by a killed run: the resumed run logs it again


def add_stale_point(url: str, run_id: str) -> None:
    engine = sa.create_engine(with_installed_driver(sa.make_url(url)))
    with engine.begin() as conn:
        conn.execute(sa.text("INSERT INTO metric (run_id, name, step, value) VALUES (:r, 'test_return_mean', :s, 1.0)"),
                     {"r": run_id, "s": STALE_STEP})
    engine.dispose()


def assert_same_metrics(stored: dict, file_metrics: dict) -> None:
    """The database's metric points are those of a run dir's metrics.json."""
    assert set(stored) == set(file_metrics) and "test_return_mean" in stored
    for name, series in file_metrics.items():
        assert stored[name]["steps"] == series["steps"], name
        assert stored[name]["values"] == pytest.approx(series["values"]), name


@pytest.fixture(scope="module")
def pg_url():
    """A private PostgreSQL cluster for this module, or None where its binaries are missing."""
    if pg_server.missing_reason():
        yield None
        return
    with pg_server.PostgresCluster() as url:
        yield url


def _communicate(procs: list) -> list[tuple[int, str]]:
    out = []
    for p in procs:
        _, err = p.communicate(timeout=400)
        out.append((p.returncode, err))
    return out


def _sql_run(base, kind: str, url: str, *updates: str):
    return start_main([*RUN, f"local_results_path={base / kind}", "observers=[file,sql]", f"sql_url={url}",
                       *updates], cwd=str(base))


def dead_urls() -> dict[str, tuple[str, str, list[str]]]:
    """key -> (observer, a URL where nothing listens, what the error line says)."""
    return {"sql_url": ("sql", f"postgresql://postgres@127.0.0.1:{pg_server.free_port()}/postgres",
                        ["cannot use the database", "127.0.0.1"]),
            "mongo_url": ("mongo", f"mongodb://127.0.0.1:{pg_server.free_port()}/db",
                          ["no MongoDB server answered at 127.0.0.1"])}


@pytest.fixture(scope="module")
def cli_runs(pg_url, tmp_path_factory):
    """The ``src/main.py`` processes of this module, all started at once (each is mostly
    interpreter and torch start-up): the runs into PostgreSQL and into one SQLite file, and two
    command lines with dead database URLs. The SQL rows and run-dir files are read right after;
    then one run (the PostgreSQL one where there is a cluster) is resumed in place, in this process."""
    from decomarl.main import main
    base = tmp_path_factory.mktemp("cli")
    urls = {"sqlite": f"sqlite:///{base / 'runs.db'}", **({"postgresql": pg_url} if pg_url else {})}
    wave = {kind: [_sql_run(base, kind, url) for _ in range(N_RUNS[kind])] for kind, url in urls.items()}
    dead_cwd = base / "dead"
    dead_cwd.mkdir()
    dead = {key: (start_main([*RUN, f"local_results_path={dead_cwd / 'res'}", f"observers=[file,{name}]",
                              f"{key}={url}"], cwd=str(dead_cwd)), needles)
            for key, (name, url, needles) in dead_urls().items()}
    batches = {}
    for kind, procs in wave.items():
        results = _communicate(procs)
        dirs = sacred_run_dirs(str(base / kind))
        files = {d: {f: _read_json(os.path.join(d, f"{f}.json")) for f in ("config", "metrics", "run", "records")}
                 for d in dirs}
        batches[kind] = {"results": results, "dirs": dirs, "files": files, "rows": read_sql(urls[kind])}

    resumed = "postgresql" if pg_url else "sqlite"
    first = batches[resumed]["dirs"][0]
    add_stale_point(urls[resumed], batches[resumed]["files"][first]["records"]["id"])
    rc = main(["main.py", *RUN, *RESUME, f"local_results_path={base / resumed}", "observers=[file,sql]",
               f"sql_url={urls[resumed]}", f"resume={first}"])
    batches[resumed]["resumed"] = (rc, read_sql(urls[resumed]))
    return {"batches": batches, "resumed": resumed, "dead": {k: (*_communicate([p])[0], needles) for k, (p, needles) in dead.items()},
            "dead_cwd": str(dead_cwd)}


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["postgresql", "sqlite"])
def test_runs_started_at_once_get_one_sql_record_each(cli_runs, kind):
    if kind not in cli_runs["batches"]:
        pytest.skip(pg_server.missing_reason())
    b = cli_runs["batches"][kind]
    n = N_RUNS[kind]
    for rc, err in b["results"]:
        assert rc == 0, err[-3000:]
    dirs = b["dirs"]
    assert sorted(int(os.path.basename(d)) for d in dirs) == list(range(1, n + 1))  # the file observer names the runs
    rows = b["rows"]
    assert len(rows) == n and {b["files"][d]["records"]["id"] for d in dirs} == set(rows)
    for d in dirs:
        files = b["files"][d]
        row = rows[files["records"]["id"]]
        assert files["run"]["status"] == "COMPLETED" and row["status"] == "COMPLETED"
        assert row["config"] == files["config"]
        assert row["config"]["t_max"] == 200 and row["config"]["env_args"]["n_pistons"] == 3
        assert row["info"]["run_dir"] == os.path.abspath(d)
        assert row["info"]["result"]["t_env"] >= 200
        assert row["result"] == pytest.approx(row["info"]["result"]["test_return_mean"])
        assert row["hostname"] == platform.node()
        assert f"run directory: {d}" in row["captured_out"] and "finished:" in row["captured_out"]
        assert_same_metrics(row["metrics"], files["metrics"])
        assert files["records"]["stores"]["sql"].startswith(kind)


@pytest.mark.slow
def test_resumed_run_continues_its_sql_record(cli_runs):
    b = cli_runs["batches"][cli_runs["resumed"]]
    rc, rows = b["resumed"]
    assert rc == 0
    run_dir = b["dirs"][0]
    rid = record_id(run_dir)
    assert set(rows) == set(b["rows"])  # no second record
    before, after = b["rows"][rid], rows[rid]
    assert after["status"] == "COMPLETED" and after["config"]["t_max"] == 500
    assert after["start_time"] == before["start_time"] and after["stop_time"] > before["stop_time"]
    assert after["captured_out"].startswith(before["captured_out"])
    assert after["captured_out"].count("run directory:") == 2 and "(resumed)" in after["captured_out"]
    assert record_id(run_dir) == b["files"][run_dir]["records"]["id"]
    assert_same_metrics(after["metrics"], read_metrics(run_dir))  # continued, the stale point dropped
    assert max(after["metrics"]["test_return_mean"]["steps"]) >= 500
    for other in b["dirs"][1:]:
        assert rows[record_id(other)] == b["rows"][record_id(other)]


def new_database(url: str, name: str) -> str:
    """A new database in the cluster of ``url`` (the module's runs stay alone in theirs)."""
    engine = sa.create_engine(with_installed_driver(sa.make_url(url)), isolation_level="AUTOCOMMIT")
    with engine.connect() as conn:
        conn.execute(sa.text(f"CREATE DATABASE {name}"))
    engine.dispose()
    return sa.make_url(url).set(database=name).render_as_string(hide_password=False)


@pytest.mark.slow
def test_long_host_and_source_paths_fit_postgresql_columns(pg_url, tmp_path):
    """PostgreSQL enforces Sacred's column widths (host names, CPU, OS, base_dir: 16-64 characters):
    the sql observer cuts longer values instead of failing the run at its start."""
    if not pg_url:
        pytest.skip(pg_server.missing_reason())
    url = new_database(pg_url, "widths")
    from decomarl.records.run_record import RunRecord
    from decomarl.records.sacred_files import DurableFileStorageObserver
    from decomarl.records.sql_records import RunSqlObserver, connect
    from sacred.dependencies import get_digest
    source_dir = tmp_path / ("a_long_folder_name_" * 4)
    source_dir.mkdir()
    (source_dir / "main.py").write_text("print('main')\n")
    ex_info = {"name": "decomarl", "base_dir": str(source_dir), "mainfile": "main.py", "repositories": [],
               "sources": [("main.py", get_digest(str(source_dir / "main.py")))],
               "dependencies": [f"{'p' * 40}=={'1' * 20}"]}
    host = {"hostname": "h" * 100, "cpu": "c" * 100, "os": ["L" * 30, "k" * 100], "python_version": "3" * 20}
    file_observer = DurableFileStorageObserver(str(tmp_path / "res"))
    record = RunRecord(file_observer)
    sql = RunSqlObserver(connect(url), record)
    start = datetime.datetime(2025, 1, 1, 12, 0)
    run_id = file_observer.started_event(ex_info, "main", host, start, {"seed": 1}, {}, None)
    sql.started_event(ex_info, "main", host, start, {"seed": 1}, {}, run_id)
    sql.completed_event(start + datetime.timedelta(minutes=1), {"test_return_mean": 2.5})
    row = read_sql(url)[record.id]
    assert row["status"] == "COMPLETED" and row["result"] == 2.5 and row["hostname"] == "h" * 64
    assert row["info"]["run_dir"] == os.path.join(str(tmp_path / "res"), str(run_id))
    engine = sa.create_engine(with_installed_driver(sa.make_url(url)))
    with engine.connect() as conn:
        sources = conn.execute(sa.text("SELECT filename, content FROM source")).all()
    engine.dispose()
    assert (str(source_dir / "main.py"), "print('main')\n") in [tuple(r) for r in sources]


MONGO = "mongodb://mongo.test:27017/decomarl_runs"


@pytest.fixture
def mongomock_server():
    """``pymongo.MongoClient`` answering for mongo.test:27017 from mongomock (GridFS included)."""
    mongomock.gridfs.enable_gridfs_integration()
    with mongomock.patch(servers=(("mongo.test", 27017),)):
        yield pymongo.MongoClient(MONGO)["decomarl_runs"]
    mock.patch.stopall()  # the GridFS integration patches


def test_mongo_observer_records_a_run_and_its_resume(mongomock_server, tmp_path, monkeypatch, capsys):
    from decomarl.main import main
    db = mongomock_server
    monkeypatch.chdir(tmp_path)
    results = tmp_path / "res"
    args = ["main.py", *RUN, f"local_results_path={results}", "observers=[file,mongo]", f"mongo_url={MONGO}"]
    assert main(args) == 0, capsys.readouterr().err[-3000:]
    (run_dir,) = sacred_run_dirs(str(results))
    doc = db.runs.find_one({"_id": record_id(run_dir)})
    assert db.runs.count_documents({}) == 1 and doc["status"] == "COMPLETED"
    assert doc["config"] == _read_json(os.path.join(run_dir, "config.json"))
    assert doc["info"]["run_dir"] == run_dir and doc["result"]["t_env"] >= 200
    assert f"run directory: {run_dir}" in doc["captured_out"]
    assert doc["host"]["hostname"] == platform.node()
    assert [s for s, _ in doc["experiment"]["sources"]] == ["main.py"]

    def stored_metrics() -> dict:
        return {m["name"]: m for m in db.metrics.find({"run_id": doc["_id"]})}
    assert_same_metrics(stored_metrics(), read_metrics(run_dir))

    db.metrics.update_one({"run_id": doc["_id"], "name": "test_return_mean"},
                          {"$push": {"steps": STALE_STEP, "values": 1.0, "timestamps": doc["start_time"]}})
    assert main([*args, *RESUME, f"resume={run_dir}"]) == 0, capsys.readouterr().err[-3000:]
    again = db.runs.find_one({"_id": doc["_id"]})
    assert db.runs.count_documents({}) == 1 and again["status"] == "COMPLETED"
    assert again["config"]["t_max"] == 500 and again["start_time"] == doc["start_time"]
    assert again["captured_out"].startswith(doc["captured_out"]) and "(resumed)" in again["captured_out"]
    assert_same_metrics(stored_metrics(), read_metrics(run_dir))
    assert sacred_run_dirs(str(results)) == [run_dir]


def _missing_driver() -> str:
    for driver, module in [("postgresql+pg8000", "pg8000"), ("mysql+pymysql", "pymysql"),
                           ("mssql+pymssql", "pymssql"), ("oracle+oracledb", "oracledb")]:
        if importlib.util.find_spec(module) is None:
            return driver
    pytest.skip("every candidate SQL driver is installed")


SQL = "observers=[file,sql]"
BAD_INPUT = {  # id -> (with-updates (callables filled in at test time), substrings of the one line)
    "unknown_observer": (["observers=[file,tinydb]"], ["observers", "tinydb", "file, sql, mongo"]),
    "listed_twice": (["observers=[file,sql,sql]", "sql_url=sqlite:///runs.db"], ["observers", "'sql'", "twice"]),
    "no_file": (["observers=[sql]", "sql_url=sqlite:///runs.db"], ["observers", "'file'"]),
    "sql_without_url": ([SQL], ["sql_url", "must be set"]),
    "mongo_without_url": (["observers=[file,mongo]"], ["mongo_url", "must be set"]),
    "unparsable_sql_url": ([SQL, "sql_url=not-a-url"], ["sql_url", "not-a-url", "not an SQLAlchemy URL"]),
    "unknown_dialect": ([SQL, "sql_url=nosuchdb://host/db"], ["sql_url", "no dialect", "nosuchdb"]),
    "missing_driver": ([SQL, lambda: f"sql_url={_missing_driver()}://user@127.0.0.1/db"],
                       ["sql_url", "driver", "not installed"]),
    "in_memory_sqlite": ([SQL, "sql_url=sqlite://"], ["sql_url", "in-memory"]),
    "unreachable_sqlite": ([SQL, "sql_url=sqlite:////nonexistent/dir/runs.db"],
                           ["sql_url", "cannot use the database", "unable to open"]),
    "unreachable_postgresql": ([SQL, lambda: f"sql_url={dead_urls()['sql_url'][1]}"],
                               ["sql_url", "cannot use the database", "127.0.0.1"]),
    "unparsable_mongo_url": (["observers=[file,mongo]", "mongo_url=http://host/db"],
                             ["mongo_url", "not a MongoDB URL"]),
}  # a dead mongo_url: test_dead_database_urls_end_the_cli_with_one_line (its server check takes 5 s)


def _assert_one_line_error(rc: int, err: str, needles: list[str]) -> None:
    assert rc == 2, err[-3000:]
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("decomarl: error: "), err
    for needle in needles:
        assert needle in lines[0], f"{needle!r} not in {lines[0]!r}"


@pytest.mark.parametrize("case", list(BAD_INPUT))
def test_bad_observer_input_is_one_line_and_exit_2(case, tmp_path, monkeypatch, capsys):
    from decomarl.main import main
    updates, needles = BAD_INPUT[case]
    monkeypatch.chdir(tmp_path)
    rc = main(["main.py", *RUN, f"local_results_path={tmp_path / 'res'}",
               *(u() if callable(u) else u for u in updates)])
    _assert_one_line_error(rc, capsys.readouterr().err, needles)
    assert os.listdir(tmp_path) == []  # no run dir, no database file


def test_missing_database_package_names_the_extra(tmp_path, monkeypatch, capsys):
    """Without pymongo installed, ``mongo`` asks for the ``mongo`` extra."""
    from decomarl.main import main
    monkeypatch.setitem(sys.modules, "pymongo", None)  # import pymongo fails as if not installed
    monkeypatch.delitem(sys.modules, "decomarl.records.mongo_records", raising=False)
    monkeypatch.chdir(tmp_path)
    rc = main(["main.py", *RUN, f"local_results_path={tmp_path / 'res'}", "observers=[file,mongo]",
               "mongo_url=mongodb://127.0.0.1/db"])
    _assert_one_line_error(rc, capsys.readouterr().err, ["observers", "pymongo", "decomarl[mongo]"])
    assert os.listdir(tmp_path) == []


@pytest.mark.slow
def test_dead_database_urls_end_the_cli_with_one_line(cli_runs):
    """The same contract from ``src/main.py`` itself (no warning lines beside the error)."""
    for key, (rc, err, needles) in cli_runs["dead"].items():
        _assert_one_line_error(rc, err, [key, *needles])
    assert os.listdir(cli_runs["dead_cwd"]) == []
