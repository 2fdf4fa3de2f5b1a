"""Continuous IQL (thesis §7.2.3): FACMAC without the mixer.

Each critic learns the shared return from its own agent's observation and action,
    y_a = r + γ (1 − terminated) Q_a(o'_a, π_a(o'_a; θ_targ); φ_targ),
and each actor maximises its own critic, J(θ_a) = E[Q_a(o_a, π_a(o_a))].
"""
from __future__ import annotations

from typing import Any

from ..envs.base import EnvInfo
from ..registry import learners
from .facmac import FACMACLearner


@learners.register("iql_continuous")
class ContinuousIQLLearner(FACMACLearner):
    def __init__(self, mac: Any, info: EnvInfo, cfg: Any) -> None:
        if cfg.mixer:
            raise ValueError(f"mixer: continuous IQL has no mixer, got '{cfg.mixer}'")
        super().__init__(mac, info, cfg)  # without a mixer, FACMAC's losses are per agent
