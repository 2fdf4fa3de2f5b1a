"""TD3 (Fujimoto et al. 2018) on the single-agent view: JAD3 with one agent and no mixer.

With N = 1 and no mixer, eq. 53 is TD3's clipped double-Q target with target policy smoothing,
and ``actor_min: false`` with ``policy_delay: 2`` is TD3's delayed update of π on Q_1.
"""
from __future__ import annotations

from typing import Any

from ..envs.base import EnvInfo
from ..registry import learners
from .jad3 import JAD3Learner


@learners.register("td3")
class TD3Learner(JAD3Learner):
    def __init__(self, mac: Any, info: EnvInfo, cfg: Any) -> None:
        if info.n_agents != 1:
            raise ValueError(f"single_agent_view: TD3 needs one agent, the env has {info.n_agents} (set single_agent_view=True)")
        if cfg.mixer:
            raise ValueError(f"mixer: TD3 has no mixer, got '{cfg.mixer}'")
        super().__init__(mac, info, cfg)
