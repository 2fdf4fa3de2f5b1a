"""The adapter interface every environment exposes (EPyMARL's MultiAgentEnv shape)."""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np


@dataclass(frozen=True)
class EnvInfo:
    """Facts about an environment, derived once and never rewritten."""

    n_agents: int
    obs_shape: int
    state_shape: int
    episode_limit: int
    action_type: str  # "discrete" or "continuous"
    n_actions: int  # discrete: choices per agent; continuous: action dims per agent
    action_low: tuple[float, ...] = ()  # continuous only: per-dimension bounds (same for every agent)
    action_high: tuple[float, ...] = ()
    # entity layout for entity-based networks (TransfQMIX, thesis §5.4, eqs. 48, 51); 0: not declared
    obs_entity_dim: int = 0  # features per observed entity: obs_shape = k_obs · obs_entity_dim
    state_entity_dim: int = 0  # features per state entity: state_shape = k_state · state_entity_dim

    @property
    def discrete(self) -> bool:
        return self.action_type == "discrete"


class MultiAgentEnv:
    """Cooperative multi-agent env with a shared reward.

    ``step`` returns ``(reward, terminated, truncated, info)``: ``terminated`` is a true
    terminal state, ``truncated`` a time-limit cut; the two are never merged.
    Observations are ``(n_agents, obs_shape)`` float32 arrays, the state ``(state_shape,)``.
    """

    #: "discrete", "continuous", or "either" when an env_args key chooses
    action_types: tuple[str, ...] = ("discrete",)
    # key_readers: the config keys it reads (env_args' own keys: from_args checks them)
    reads_keys = frozenset({"env_args"})

    @classmethod
    def action_type_for(cls, env_args: Mapping[str, Any]) -> str:
        """The action type these ``env_args`` give, known before the env is built."""
        return cls.action_types[0]

    @classmethod
    def from_args(cls, env_args: Mapping[str, Any]) -> "MultiAgentEnv":
        """Build from the config's ``env_args``; an unknown key is a one-line error."""
        params = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
        check_env_args(cls.__name__, env_args, params)
        return cls(**env_args)

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def step(self, actions: Sequence | np.ndarray) -> tuple[float, bool, bool, dict]:
        raise NotImplementedError

    def get_obs(self) -> np.ndarray:
        raise NotImplementedError

    def get_state(self) -> np.ndarray:
        raise NotImplementedError

    def get_avail_actions(self) -> np.ndarray:
        """(n_agents, n_actions) 0/1 array; all ones for continuous envs."""
        ones = getattr(self, "_all_actions", None)
        if ones is None:
            info = self.get_env_info()
            ones = self._all_actions = np.ones((info.n_agents, info.n_actions), dtype=np.float32)
        return ones.copy()

    def get_env_info(self) -> EnvInfo:
        raise NotImplementedError

    def render(self) -> np.ndarray:
        """An RGB frame (H, W, 3) uint8."""
        raise NotImplementedError

    def rng_state(self) -> Any:
        """The state of the env's random generators between episodes (plain dicts, lists and ints),
        saved in checkpoints so that a resumed run draws the same episodes as an uninterrupted
        one. ``None``: this env cannot save it (a resumed run is then not bit-exact; the run says so)."""
        return None

    def set_rng_state(self, state: Any) -> None:
        """Restore what ``rng_state`` returned."""
        raise NotImplementedError(f"{type(self).__name__} does not restore random-generator states")

    def close(self) -> None:
        pass

    def get_stats(self) -> dict[str, float]:
        return {}


def generator_state(g: np.random.Generator) -> dict:
    """A numpy ``Generator``'s bit-generator state with arrays as lists (checkpoint-safe)."""
    return _plain(g.bit_generator.state)


def set_generator_state(g: np.random.Generator, state: Mapping[str, Any]) -> None:
    g.bit_generator.state = _arrays(dict(state), g.bit_generator.state)


def _plain(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    return x


def _arrays(saved: Any, like: Any) -> Any:
    """``saved`` with lists turned back into arrays where ``like`` (a live state) has arrays."""
    if isinstance(like, np.ndarray):
        return np.asarray(saved, dtype=like.dtype)
    if isinstance(like, dict):
        return {k: _arrays(saved[k], like[k]) for k in saved}
    return saved


def check_env_args(name: str, given: Mapping[str, Any], allowed: Sequence[str]) -> None:
    """Raise a one-line error for an env_args key the adapter does not know."""
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise ValueError(f"env_args.{unknown[0]}: unknown key for env '{name}'; known: {', '.join(sorted(allowed))}")
