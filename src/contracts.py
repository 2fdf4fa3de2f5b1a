"""What each kind of component promises, and what it needs from the others.

Five protocols: an env adapter (``envs``), a runner (``runners``), a replay buffer (``buffers``),
a controller (``controllers``, the "mac": acting networks and exploration) and a learner
(``learners``). Besides its methods, each component class declares, as class attributes, the few
facts the others depend on:

* env adapter: ``action_type_for(env_args)`` -> ``"discrete"`` or ``"continuous"``;
* runner: ``collects`` -- the data one round gives, ``"episode"`` (whole episodes) or
  ``"transition"`` (transitions of ``batch_size_run`` envs in lockstep);
* buffer: ``stores`` -- the data kind it takes (the runner's ``collects``);
* controller: ``action_type`` and ``output`` -- what the learner trains through it: ``"agent_q"``
  (per-agent Q-values over a recurrent agent), ``"agent_logits"`` (per-agent policy logits),
  ``"joint_q"`` (one Q per joint action, one agent) or ``"actions"`` (deterministic actors);
* learner: ``action_type``, ``buffer`` (a buffer name), ``controller_output`` (the controller
  ``output`` it trains), ``needs_mixer`` (``"optional"``, ``"required"`` or ``"none"``) and
  ``single_agent`` (True: it needs ``single_agent_view``, one agent acting for all; None: either).

``check_fit`` compares these declarations for one config, so that a pairing that cannot run is
one line naming the keys before anything is built. A plugin component declares the same facts;
one that leaves a fact out is not checked on it.
"""
from __future__ import annotations

from typing import Any, ClassVar, Literal, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np
import torch

ActionType = Literal["discrete", "continuous"]
DataKind = Literal["episode", "transition"]
ControllerOutput = Literal["agent_q", "agent_logits", "joint_q", "actions"]
MixerNeed = Literal["optional", "required", "none"]


@runtime_checkable
class EnvAdapter(Protocol):
    """A cooperative multi-agent env with a shared reward (``envs.base.MultiAgentEnv``)."""

    @classmethod
    def action_type_for(cls, env_args: Mapping[str, Any]) -> str: ...

    @classmethod
    def from_args(cls, env_args: Mapping[str, Any]) -> "EnvAdapter": ...

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]: ...

    def step(self, actions: Sequence | np.ndarray) -> tuple[float, bool, bool, dict]: ...

    def get_env_info(self) -> Any: ...

    def close(self) -> None: ...


@runtime_checkable
class Runner(Protocol):
    """Collects rounds of experience with the controller it is given."""

    collects: ClassVar[str]

    def setup(self, mac: Any) -> None: ...

    def run(self, test_mode: bool = False) -> tuple[Any, list[float]]: ...

    def run_tests(self) -> dict[str, float]: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, d: dict) -> None: ...

    def close(self) -> None: ...


@runtime_checkable
class Buffer(Protocol):
    """A replay buffer of the runner's rounds, sampled uniformly."""

    stores: ClassVar[str]

    def insert(self, data: Any) -> None: ...

    def can_sample(self, batch_size: int) -> bool: ...

    def sample(self, batch_size: int) -> Any: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, d: dict) -> None: ...


@runtime_checkable
class Controller(Protocol):
    """The acting networks and their exploration (a ``torch.nn.Module``)."""

    action_type: ClassVar[str]
    output: ClassVar[str]

    def init_hidden(self, batch_size: int) -> None: ...

    def select_actions(self, obs: torch.Tensor, avail: torch.Tensor | None, t_env: int,
                       test_mode: bool) -> torch.Tensor: ...

    def exploration(self, t_env: int) -> dict[str, float]: ...


@runtime_checkable
class Learner(Protocol):
    """Updates the controller's networks (and its own critics, mixers, targets) from batches."""

    action_type: ClassVar[str]
    buffer: ClassVar[str]
    controller_output: ClassVar[str]
    needs_mixer: ClassVar[str]
    single_agent: ClassVar[bool | None]
    transferable: ClassVar[dict[str, str]]

    def train(self, batch: Any, t_env: int) -> dict[str, float]: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, d: dict) -> None: ...


def check_fit(cfg: Mapping[str, Any], env_action_type: str, learner: Any, controller: Any, runner: Any,
              buffer: Any, runners: Mapping[str, Any]) -> None:
    """Raise ``ValueError`` (one line naming the key to change) if the declared needs of the
    ``learner`` class are not what the env, ``controller``, ``runner`` and ``buffer`` classes
    declare they provide; ``runners``: every registered runner by name (to name the ones that fit)."""
    name = cfg["learner"]
    needs = getattr(learner, "action_type", None)
    if needs and needs != env_action_type:
        raise ValueError(f"learner '{name}' needs {needs} actions, but env '{cfg['env']}' with these "
                         f"env_args has {env_action_type} actions")
    single = getattr(learner, "single_agent", None)
    if single is not None and bool(cfg.get("single_agent_view")) != single:
        raise ValueError(f"single_agent_view: learner '{name}' needs single_agent_view: {single}")
    mixer = getattr(learner, "needs_mixer", None)
    if mixer == "required" and not cfg.get("mixer"):
        raise ValueError(f"mixer: learner '{name}' needs a mixer")
    if mixer == "none" and cfg.get("mixer"):
        raise ValueError(f"mixer: learner '{name}' takes no mixer (set mixer: '')")
    for fact, have in (("action_type", needs), ("output", getattr(learner, "controller_output", None))):
        gives = getattr(controller, fact, None)
        if have and gives and have != gives:
            what = "actions" if fact == "action_type" else "output"
            raise ValueError(f"mac: controller '{cfg['mac']}' gives {gives} {what}; learner '{name}' trains "
                             f"a controller with {have} {what}")
    collects, stores = getattr(runner, "collects", None), getattr(buffer, "stores", None)
    if collects and stores and collects != stores:
        fits = [n for n, r in runners.items() if getattr(r, "collects", None) == stores]
        raise ValueError(f"runner: '{cfg['runner']}' collects {collects}s; learner '{name}' learns from "
                         f"{stores}s (buffer '{learner.buffer}'): set runner={' or '.join(fits) or '<a runner collecting those>'}")
