"""The ``wandb`` observer: the run's config and every scalar it logs, sent to Weights & Biases.

Keys: ``wandb_project``, ``wandb_entity`` ('' = the account's default), ``wandb_group`` ('' =
none), ``wandb_mode`` (``offline``: the run is written to ``<run dir>/wandb/`` and uploaded
later with ``wandb sync <run dir>/wandb/offline-run-*``; ``online``; ``disabled``).

* The config is Sacred's config of the run; the W&B run is named after the run dir
  (``<env-config>/<config>/<id>``).
* Every scalar ``Logger.log_stat`` logs (Sacred's ``log_scalar``) reaches ``log_metrics``; the
  points of one heartbeat go out one env step at a time, in order, as one history row
  ``{name: value, ..., "t_env": step}``, with ``t_env`` declared as every metric's x axis
  (W&B's own ``_step`` counts the rows).
* ``<run dir>/wandb.json`` keeps the W&B run id and, per metric, the last env step sent.
  ``resume=<run dir>`` continues the same W&B run (``resume="allow"``) and skips the points at or
  before a metric's last step sent: an exact resume logs them again with the same values, and a
  W&B history cannot be rewritten.
"""
from __future__ import annotations

import json
import os
from typing import Any, Mapping

import wandb
from wandb.sdk.lib import runid
from sacred.observers import RunObserver

from .run_record import RECORD_PRIORITY

STATE_FILE = "wandb.json"
MODES = ("offline", "online", "disabled")


def read_state(run_dir: str | None) -> dict[str, Any]:
    """``<run dir>/wandb.json`` ({"id", "last_step"}), or {} where the run had no W&B run."""
    path = os.path.join(run_dir, STATE_FILE) if run_dir else ""
    if not path or not os.path.exists(path):
        return {}
    with open(path) as f:
        return json.load(f)


class WandbObserver(RunObserver):
    """Sacred observer writing the run's config and scalars to one W&B run (see the module doc)."""

    priority = RECORD_PRIORITY

    def __init__(self, file_observer: Any, project: str, entity: str, group: str, mode: str,
                 resume_dir: str | None = None) -> None:
        self.file_observer = file_observer
        self.settings = {"project": project, "entity": entity or None, "group": group or None, "mode": mode}
        state = read_state(resume_dir)
        self.id: str = state.get("id") or runid.generate_id()
        self.last_step: dict[str, int] = dict(state.get("last_step", {}))
        self.resumed = bool(state)
        self.run: Any = None

    @property
    def run_dir(self) -> str:
        return os.path.abspath(self.file_observer.dir)

    def started_event(self, ex_info: Any, command: str, host_info: Any, start_time: Any, config: Any,
                      meta_info: Any, _id: Any) -> Any:
        name = os.path.relpath(self.run_dir, os.path.dirname(os.path.dirname(os.path.dirname(self.run_dir))))
        self.run = wandb.init(id=self.id, resume="allow", reinit="create_new", dir=self.run_dir, name=name, config=dict(config),
                              settings=wandb.Settings(console="off", x_disable_stats=True, silent=True),
                              **self.settings)
        self.run.define_metric("t_env")
        self.run.define_metric("*", step_metric="t_env")
        self.save()
        return _id

    def log_metrics(self, metrics_by_name: Mapping[str, Mapping[str, list]], info: Any) -> None:
        rows: dict[int, dict[str, float]] = {}
        for name, series in metrics_by_name.items():
            for step, value in zip(series["steps"], series["values"]):
                if int(step) > self.last_step.get(name, -1):
                    rows.setdefault(int(step), {})[name] = float(value)
        for step in sorted(rows):
            self.run.log({**rows[step], "t_env": step})
            self.last_step.update(dict.fromkeys(rows[step], step))
        if rows:
            self.save()

    def save(self) -> None:
        path = os.path.join(self.run_dir, STATE_FILE)
        with open(f"{path}.tmp", "w") as f:
            json.dump({"id": self.id, "last_step": self.last_step, **self.settings}, f, indent=2, sort_keys=True)
        os.replace(f"{path}.tmp", path)

    def _finish(self, exit_code: int) -> None:
        if self.run is not None:
            self.run.finish(exit_code=exit_code)
            self.run = None

    def completed_event(self, stop_time: Any, result: Any) -> None:
        self._finish(0)

    def interrupted_event(self, interrupt_time: Any, status: Any) -> None:
        self._finish(1)

    def failed_event(self, fail_time: Any, fail_trace: Any) -> None:
        self._finish(1)


def wandb_observer(cfg: Mapping[str, Any], file_observer: Any, resume_dir: str | None = None) -> WandbObserver:
    return WandbObserver(file_observer, str(cfg.get("wandb_project") or "decomarl"), str(cfg.get("wandb_entity") or ""),
                         str(cfg.get("wandb_group") or ""), str(cfg.get("wandb_mode") or "offline"), resume_dir)
