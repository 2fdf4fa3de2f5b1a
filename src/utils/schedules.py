"""Linear schedules for ε (discrete exploration) and σ (Gaussian noise)."""
from __future__ import annotations

from typing import Any


class LinearSchedule:
    """``start`` until step ``origin`` (0 by default), moving linearly to ``finish`` over the next
    ``steps`` steps, then constant."""

    def __init__(self, start: float, finish: float, steps: int, origin: int = 0) -> None:
        self.start, self.finish, self.steps, self.origin = float(start), float(finish), int(steps), int(origin)

    def __call__(self, t: int) -> float:
        if self.steps <= 0:
            return self.finish
        frac = min(max(t - self.origin, 0) / self.steps, 1.0)
        return self.start + frac * (self.finish - self.start)


def sigma_schedule(start: float, finish: float, cfg: Any) -> LinearSchedule:
    """A σ schedule (exploration or target noise) as ``sigma_schedule`` says, with A =
    ``sigma_anneal_time`` (0: t_max) and S = ``start_steps``: ``zero``: from step 0 over A steps;
    ``zero_plus_start``: from step 0 over A + S steps (the thesis's code); ``after_start``: from
    step S over A steps."""
    anneal, start_steps = int(cfg.sigma_anneal_time) or int(cfg.t_max), int(cfg.start_steps)
    mode = cfg.get("sigma_schedule", "zero")
    if mode == "zero_plus_start":
        return LinearSchedule(start, finish, anneal + start_steps)
    if mode == "after_start":
        return LinearSchedule(start, finish, anneal, origin=start_steps)
    return LinearSchedule(start, finish, anneal)
