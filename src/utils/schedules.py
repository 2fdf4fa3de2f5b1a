"""Linear schedules for ε (discrete exploration) and σ (Gaussian noise)."""
from __future__ import annotations


class LinearSchedule:
    """``start`` at step 0, moving linearly to ``finish`` at ``steps``, then constant."""

    def __init__(self, start: float, finish: float, steps: int) -> None:
        self.start, self.finish, self.steps = float(start), float(finish), int(steps)

    def __call__(self, t: int) -> float:
        if self.steps <= 0:
            return self.finish
        frac = min(max(t, 0) / self.steps, 1.0)
        return self.start + frac * (self.finish - self.start)
