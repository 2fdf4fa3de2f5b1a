"""Which agents share a network: one config key, ``shared`` / ``individual`` / groups of indices."""
from __future__ import annotations

from typing import Any

import torch


class AgentGroups:
    """Maps each agent to the index of the weight set it uses.

    ``spec`` is ``"shared"`` (one network for all), ``"individual"`` (one each), or a list of
    lists of agent indices that together cover every agent once, e.g. ``[[0, 14], [1, 2, ..., 13]]``.
    """

    def __init__(self, spec: Any, n_agents: int, key: str = "agent_groups") -> None:
        if spec == "shared":
            groups: list[list[int]] = [list(range(n_agents))]
        elif spec == "individual":
            groups = [[a] for a in range(n_agents)]
        elif isinstance(spec, (list, tuple)) and all(isinstance(g, (list, tuple)) for g in spec):
            groups = [[int(a) for a in g] for g in spec]
            flat = sorted(a for g in groups for a in g)
            if flat != list(range(n_agents)) or any(not g for g in groups):
                raise ValueError(f"{key}: groups {spec} must be non-empty and cover agents 0..{n_agents - 1} exactly once")
        else:
            raise ValueError(f"{key}: expected 'shared', 'individual' or a list of agent-index lists, got {spec!r}")
        self.groups = groups
        self.n_groups = len(groups)
        index = torch.empty(n_agents, dtype=torch.long)
        for g, members in enumerate(groups):
            index[members] = g
        self.index = index  # (n_agents,) group of each agent

    def repeated(self, copies: int) -> "AgentGroups":
        """``copies`` independent weight sets for the same agents, as ``copies × n_agents`` virtual agents.

        Copy ``k`` of agent ``a`` is virtual agent ``k·N + a`` in group ``k·G + g(a)``; one batched
        forward then computes every copy (e.g. both TD3 approximations) at once.
        """
        n = self.index.numel()
        return AgentGroups([[a + k * n for a in g] for k in range(copies) for g in self.groups], n * copies)

    @property
    def shared(self) -> bool:
        return self.n_groups == 1

    def __repr__(self) -> str:
        return f"AgentGroups({self.groups})"

