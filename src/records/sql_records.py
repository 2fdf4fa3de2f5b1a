"""The ``sql`` observer: Sacred's ``SqlObserver`` with what DecoMARL adds to its record.

Sacred's tables hold the config, status, host, times, captured output, fail trace and a float
``result``. On top of that:

* each run is stored under its ``RunRecord`` id (runs started at once would otherwise collide on
  ``run.run_id``), not the file observer's run-dir number;
* the metrics (Sacred's SQL observer drops them) go to a ``metric`` table, one row per point:
  ``run_id, name, step, value, timestamp``;
* ``run.info`` holds the run dir and, when the run completes, the whole result dict; the
  ``result`` column its final ``test_return_mean``;
* ``resume=<run dir>`` (with ``observers`` naming ``sql`` again) continues that run's row: status
  RUNNING again, the new config and host, the first start time kept, captured output appended;
  a metric's stored points from the first step the resumed run logs it at are dropped (points a
  killed run logged after its checkpoint: an exact resume logs them again at the same steps).

``connect`` checks the URL, the driver and the database before the run starts and creates the
tables; runs started at once into one database are serialised there (a PostgreSQL advisory lock;
SQLite waits on its lock for up to ``SQLITE_BUSY_S`` seconds and retries a lost creation race).
"""
from __future__ import annotations

import importlib.util
import json
import numbers
import os
import time
from threading import Lock
from typing import Any, Mapping

import sqlalchemy as sa
from sacred.observers import SqlObserver
from sacred.observers.sql_bases import Base, Host, Run
from sacred.serializer import flatten
from sqlalchemy.orm import sessionmaker

from ..errors import ConfigError
from .run_record import RECORD_PRIORITY, RunRecord, superseded, with_run_dir

SQLITE_BUSY_S = 60.0  # how long an SQLite writer waits for another run's write to finish
CONNECT_TIMEOUT_S = 10  # seconds to wait for a PostgreSQL server
SCHEMA_LOCK = 0x5DEC0  # PostgreSQL advisory lock key held while the tables are created
SCHEMA_TRIES = 5
DEFAULT_DRIVERS = ("psycopg2", "psycopg")  # for postgresql:// URLs, the first installed

NAME_WIDTH = 128  # metric names
METRICS = sa.MetaData()
METRIC = sa.Table(
    "metric", METRICS,
    sa.Column("id", sa.BigInteger().with_variant(sa.Integer, "sqlite"), primary_key=True),  # SQLite: rowid
    sa.Column("run_id", sa.String(24), nullable=False),
    sa.Column("name", sa.String(NAME_WIDTH), nullable=False),
    sa.Column("step", sa.BigInteger, nullable=False),
    sa.Column("value", sa.Float),
    sa.Column("timestamp", sa.DateTime),
    sa.Index("ix_metric_run_name_step", "run_id", "name", "step"),
)

# widths of the Sacred columns that PostgreSQL enforces (SQLite stores longer strings as they are)
HOST_WIDTHS = {"hostname": 64, "cpu": 64, "python_version": 16}
OS_WIDTHS, BASE_DIR_WIDTH, DEPENDENCY_WIDTHS = (16, 64), 64, (32, 16)


def connect(url: str) -> sa.Engine:
    """An engine for ``sql_url`` whose database answers and holds the tables; else ConfigError."""
    try:
        parsed = sa.engine.make_url(url)
    except (sa.exc.ArgumentError, ValueError):
        raise ConfigError(f"sql_url={url!r}: not an SQLAlchemy URL "
                          "(sqlite:///runs.db or postgresql://user@host:port/db)") from None
    shown = parsed.render_as_string(hide_password=True)
    backend = parsed.get_backend_name()
    parsed = with_installed_driver(parsed)
    if backend == "sqlite":
        if parsed.database in (None, "", ":memory:"):
            raise ConfigError(f"sql_url={shown}: an in-memory SQLite database ends with the run; "
                              "name a file (sqlite:///runs.db)")
        parsed = parsed.set(database=os.path.abspath(parsed.database))  # relative to the working dir
    connect_args = {"sqlite": {"timeout": SQLITE_BUSY_S},
                    "postgresql": {"connect_timeout": CONNECT_TIMEOUT_S}}.get(backend, {})
    try:
        engine = sa.create_engine(parsed, connect_args=connect_args, pool_pre_ping=True)
    except sa.exc.NoSuchModuleError:
        raise ConfigError(f"sql_url={shown}: SQLAlchemy has no dialect '{parsed.drivername}'") from None
    except ImportError as e:
        raise ConfigError(f"sql_url={shown}: the driver for '{parsed.drivername}' is not installed "
                          f"(no module {e.name!r}; pip install 'decomarl[sql]' for PostgreSQL)") from None
    try:
        create_schema(engine)
    except sa.exc.SQLAlchemyError as e:
        engine.dispose()
        raise ConfigError(f"sql_url={shown}: cannot use the database: {_first_line(e)}") from None
    return engine


def with_installed_driver(url: sa.URL) -> sa.URL:
    """A ``postgresql://`` URL (no driver named) with the installed driver: SQLAlchemy 2.1 defaults
    to psycopg 3, ``decomarl[sql]`` installs psycopg2."""
    if url.drivername != "postgresql":
        return url
    for driver in DEFAULT_DRIVERS:
        if importlib.util.find_spec(driver) is not None:
            return url.set(drivername=f"postgresql+{driver}")
    return url


def create_schema(engine: sa.Engine) -> None:
    """Sacred's tables and ``metric``, where missing (runs starting at once race to create them)."""
    for attempt in range(SCHEMA_TRIES):
        try:
            with engine.begin() as conn:
                if conn.dialect.name == "postgresql":
                    conn.execute(sa.text("SELECT pg_advisory_xact_lock(:key)"), {"key": SCHEMA_LOCK})
                Base.metadata.create_all(conn)
                METRICS.create_all(conn)
            return
        except sa.exc.OperationalError as e:  # SQLite: another run created a table after our check
            if attempt == SCHEMA_TRIES - 1 or "already exists" not in str(e):
                raise
            time.sleep(0.1 * (attempt + 1))


def _first_line(e: sa.exc.SQLAlchemyError) -> str:
    text = str(getattr(e, "orig", None) or e).strip()
    return text.splitlines()[0] if text else type(e).__name__


def scalar_result(result: Any) -> float | None:
    """Sacred's float ``result`` column: a number, or the final ``test_return_mean`` of a result dict."""
    if isinstance(result, Mapping):
        result = result.get("test_return_mean")
    return float(result) if isinstance(result, numbers.Real) else None


def fit_columns(ex_info: Mapping[str, Any], host_info: Mapping[str, Any]) -> tuple[dict, dict]:
    """Sacred's experiment and host info cut to its column widths. A ``base_dir`` too long for its
    column is shortened and the source paths made absolute (Sacred reads them relative to it)."""
    ex, host = dict(ex_info), dict(host_info)
    for key, width in HOST_WIDTHS.items():
        host[key] = str(host.get(key, ""))[:width]
    host["os"] = [str(part)[:w] for part, w in zip(host.get("os", ["", ""]), OS_WIDTHS)]
    ex["dependencies"] = [_clip_dependency(d) for d in ex.get("dependencies", [])]
    base = str(ex.get("base_dir", ""))
    if len(base) > BASE_DIR_WIDTH:
        ex["sources"] = [(f"{base}/{name}", md5) for name, md5 in ex.get("sources", [])]
        ex["base_dir"] = base[-BASE_DIR_WIDTH:]
    return ex, host


def _clip_dependency(dependency: str) -> str:
    name, sep, version = dependency.partition("==")
    name_width, version_width = DEPENDENCY_WIDTHS
    return f"{name[:name_width]}{sep}{version[:version_width]}"


class RunSqlObserver(SqlObserver):
    """Sacred's SQL observer writing the run under ``record.id``, with metrics and resume."""

    def __init__(self, engine: sa.Engine, record: RunRecord, priority: int = RECORD_PRIORITY) -> None:
        self.engine = engine
        # one SQLAlchemy handle for every thread (Sacred's own is thread-local: an event from another
        # thread would not see the run); Sacred's SqlObserver methods read it under their own name
        self.db = sessionmaker(bind=engine)()
        self.session = self.db
        self.priority = priority
        self.run = None
        self.lock = Lock()
        self.record = record
        self.info: dict[str, Any] = {}
        self.previous_out = ""  # captured output of the run this one continues
        self.continued = False
        self.trimmed: set[str] = set()

    def started_event(self, ex_info: Any, command: str, host_info: Any, start_time: Any, config: Any,
                      meta_info: Any, _id: Any) -> Any:
        self.record.save()
        ex_info, host_info = fit_columns(ex_info, host_info)
        existing = self.db.query(Run).filter_by(run_id=self.record.id).first()
        if existing is None:
            super().started_event(ex_info, command, host_info, start_time, config, meta_info, self.record.id)
        else:
            self._continue(existing, command, host_info, start_time, config)
        return _id

    def _continue(self, run: Any, command: str, host_info: Any, start_time: Any, config: Any) -> None:
        self.run, self.continued = run, True
        self.previous_out = run.captured_out or ""
        run.host = Host.get_or_create(host_info, self.db)
        run.command, run.config = command, json.dumps(flatten(config))
        run.status, run.heartbeat, run.stop_time, run.fail_trace = "RUNNING", start_time, None, None
        self.save()

    def log_metrics(self, metrics_by_name: Mapping[str, Mapping[str, list]], info: Any) -> None:
        rid = self.record.id
        if self.continued:
            for name, step in superseded(metrics_by_name, self.trimmed).items():
                self.db.execute(METRIC.delete().where(
                    METRIC.c.run_id == rid, METRIC.c.name == name[:NAME_WIDTH], METRIC.c.step >= step))
        rows = [{"run_id": rid, "name": name[:NAME_WIDTH], "step": int(s), "timestamp": t,
                 "value": float(v) if isinstance(v, numbers.Real) else None}
                for name, series in metrics_by_name.items()
                for s, v, t in zip(series["steps"], series["values"], series["timestamps"])]
        if rows:
            self.db.execute(METRIC.insert(), rows)
        self.save()

    def heartbeat_event(self, info: Any, captured_out: str, beat_time: Any, result: Any) -> None:
        self.info = with_run_dir(flatten(info), self.record)
        super().heartbeat_event(self.info, self.previous_out + captured_out, beat_time, scalar_result(result))

    def completed_event(self, stop_time: Any, result: Any) -> None:
        self.run.info = json.dumps(flatten(with_run_dir(self.info, self.record, result=result)))
        super().completed_event(stop_time, scalar_result(result))

    def save(self) -> None:
        """Commit; a failed commit is rolled back so that the final status can still be written."""
        with self.lock:
            try:
                self.db.commit()
            except Exception:
                self.db.rollback()
                raise


def sql_observer(url: str, record: RunRecord) -> RunSqlObserver:
    """The ``sql`` observer for ``sql_url`` (checked and prepared before the run starts)."""
    engine = connect(url)
    record.stores["sql"] = engine.url.render_as_string(hide_password=True)
    return RunSqlObserver(engine, record)
