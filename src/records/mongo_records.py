"""The ``mongo`` observer: Sacred's ``MongoObserver`` under the run's ``RunRecord`` id.

Sacred's MongoObserver keeps the config, status, host, captured output, result and the metrics
(collection ``metrics``). Here the run's document ``_id`` is the record id (the file observer's
run-dir numbers repeat across results folders), ``info.run_dir`` names the run dir, a failed
final save is pickled into the run dir, and ``resume=<run dir>`` continues the same document
(first start time kept, captured output appended, metric points logged after the checkpoint
replaced). ``connect`` pings the server before the run starts: a dead ``mongo_url`` would
otherwise fail the run at its start.
"""
from __future__ import annotations

from typing import Any, Mapping

import gridfs
import pymongo
import pymongo.errors
from pymongo.uri_parser import parse_uri
from sacred.observers import MongoObserver

from ..errors import ConfigError
from .run_record import RECORD_PRIORITY, RunRecord, superseded, with_run_dir

SERVER_TIMEOUT_MS = 5000
DEFAULT_DB = "sacred"


def connect(url: str) -> tuple[Any, str, str]:
    """-> (a client whose server answered a ping, the database named by ``mongo_url`` or 'sacred',
    ``host:port`` of its servers)."""
    try:
        parsed = parse_uri(url)
    except (pymongo.errors.PyMongoError, ValueError) as e:
        raise ConfigError(f"mongo_url: not a MongoDB URL ({_first_line(e)}); "
                          "expected mongodb://host:port/db") from None
    where = ",".join(f"{host}:{port}" for host, port in parsed["nodelist"]) or url
    client = pymongo.MongoClient(url, serverSelectionTimeoutMS=SERVER_TIMEOUT_MS,
                                 connectTimeoutMS=SERVER_TIMEOUT_MS)
    try:
        client.admin.command("ping")
    except pymongo.errors.PyMongoError as e:
        client.close()
        raise ConfigError(f"mongo_url: no MongoDB server answered at {where} within "
                          f"{SERVER_TIMEOUT_MS / 1000:g} s ({_first_line(e)})") from None
    return client, parsed["database"] or DEFAULT_DB, where


def _first_line(e: Exception) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


class RunMongoObserver(MongoObserver):
    """Sacred's Mongo observer writing the run under ``record.id``, with resume."""

    def initialize(self, runs_collection: Any, fs: Any, record: RunRecord | None = None, **kwargs: Any) -> None:
        super().initialize(runs_collection, fs, **kwargs)
        self.record = record
        self.previous_out = ""  # captured output of the run this one continues
        self.continued = False
        self.trimmed: set[str] = set()

    def started_event(self, ex_info: Any, command: str, host_info: Any, start_time: Any, config: Any,
                      meta_info: Any, _id: Any) -> Any:
        self.record.save()
        self.failure_dir = self.record.run_dir
        existing = self.runs.find_one({"_id": self.record.id})
        if existing is not None:  # Sacred's overwrite: update this document instead of inserting one
            self.overwrite, self.continued = existing, True
            self.previous_out = existing.get("captured_out") or ""
            first_start = existing.get("start_time", start_time)
        super().started_event(ex_info, command, host_info, start_time, config, meta_info, self.record.id)
        if existing is not None:
            self.run_entry["start_time"] = first_start
            for key in ("stop_time", "fail_trace", "result"):
                self.run_entry.pop(key, None)
            self.runs.replace_one({"_id": self.record.id}, self.run_entry)
        return _id

    def log_metrics(self, metrics_by_name: Mapping[str, Mapping[str, list]], info: Any) -> None:
        if self.continued:
            for name, step in superseded(metrics_by_name, self.trimmed).items():
                doc = self.metrics.find_one({"run_id": self.record.id, "name": name})
                if doc is not None:
                    keep = [i for i, s in enumerate(doc["steps"]) if s < step]
                    self.metrics.update_one({"_id": doc["_id"]}, {"$set": {
                        k: [doc[k][i] for i in keep] for k in ("steps", "values", "timestamps")}})
        super().log_metrics(metrics_by_name, info)

    def heartbeat_event(self, info: Any, captured_out: str, beat_time: Any, result: Any) -> None:
        super().heartbeat_event(with_run_dir(info, self.record), self.previous_out + captured_out,
                                beat_time, result)


def mongo_observer_on(client: Any, db_name: str, record: RunRecord) -> RunMongoObserver:
    """The ``mongo`` observer on database ``db_name`` of ``client`` (a ``pymongo.MongoClient``, or
    a ``mongomock`` one in tests: built through ``create_from``, which skips the client type check)."""
    db = client[db_name]
    return RunMongoObserver.create_from(db["runs"], gridfs.GridFS(db), record=record,
                                        metrics_collection=db["metrics"], priority=RECORD_PRIORITY)


def mongo_observer(url: str, record: RunRecord) -> RunMongoObserver:
    """The ``mongo`` observer for ``mongo_url`` (its server checked before the run starts)."""
    client, db_name, where = connect(url)
    record.stores["mongo"] = f"mongodb://{where}/{db_name}"
    return mongo_observer_on(client, db_name, record)
