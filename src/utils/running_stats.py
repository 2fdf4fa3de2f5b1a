"""Running mean and variance (Chan et al.'s parallel update), for reward and return standardisation."""
from __future__ import annotations

import torch


class RunningMeanStd:
    def __init__(self, shape: tuple[int, ...] = (), epsilon: float = 1e-4) -> None:
        self.mean = torch.zeros(shape, dtype=torch.float64, device="cpu")  # on the CPU whatever the run's device
        self.var = torch.ones(shape, dtype=torch.float64, device="cpu")
        self.count = epsilon

    def update(self, x: torch.Tensor) -> None:
        x = x.detach().reshape(-1, *self.mean.shape).to(self.mean.device, torch.float64)
        n = x.shape[0]
        if n == 0:
            return
        b_mean, b_var = x.mean(0), x.var(0, unbiased=False)
        delta, total = b_mean - self.mean, self.count + n
        self.mean = self.mean + delta * n / total
        self.var = (self.var * self.count + b_var * n + delta.pow(2) * self.count * n / total) / total
        self.count = total

    def rms(self) -> torch.Tensor:
        """sqrt(E[x²]) = sqrt(var + mean²), the root mean square about 0 (a scale with no shift), float32."""
        return (self.var + self.mean.pow(2)).float().sqrt().clamp(min=1e-6)

    def standardise(self, x: torch.Tensor, shift: bool = False) -> torch.Tensor:
        """x / σ, or (x − μ) / σ with ``shift``, in ``x``'s dtype and device. Dividing every reward
        by one σ > 0 scales every return alike and keeps the optimal policy; subtracting μ adds −μ
        per step, so it moves the returns of episodes of different lengths by different amounts."""
        if shift:
            x = x - self.mean.to(x)
        return x / self.var.to(x).sqrt().clamp(min=1e-6)

    def state_dict(self) -> dict:
        return {"mean": self.mean, "var": self.var, "count": float(self.count)}

    def load_state_dict(self, d: dict) -> None:
        self.mean, self.var, self.count = d["mean"], d["var"], d["count"]
