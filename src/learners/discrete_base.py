"""What the discrete-action learners (Q-learning for IQL/VDN/QMIX, DQN, discrete MADDPG) share:
their declarations (``contracts.Learner``) and their checkpoint, the state of the parts they name."""
from __future__ import annotations

from typing import Any


class DiscreteLearner:
    """Base of the discrete learners: ``checkpointed()`` names the parts (networks, optimisers,
    running statistics; None where absent) whose state, with ``n_updates``, is the learner's."""

    action_type, needs_mixer, single_agent = "discrete", "none", None
    # key_readers: the config keys it reads
    reads_keys = frozenset({"gamma", "lr", "optimizer_epsilon", "grad_norm_clip", "target_update_mode",
        "target_update_interval", "target_tau"})
    n_updates: int

    def checkpointed(self) -> dict[str, Any]:
        raise NotImplementedError

    def state_dict(self) -> dict:
        parts = {k: p.state_dict() for k, p in self.checkpointed().items() if p is not None}
        return {**parts, "n_updates": self.n_updates}

    def load_state_dict(self, d: dict) -> None:
        for k, p in self.checkpointed().items():
            if p is not None:
                p.load_state_dict(d[k])
        self.n_updates = d["n_updates"]
