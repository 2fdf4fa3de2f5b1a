"""Which component reads which config key, for the keys only some components read.

A key given on the command line that the run's chosen components will not read is an error,
not a silent record in config.json (``check_given_keys``, called by ``validate``): ``lr`` with
an actor-critic learner (which reads ``actor_lr`` / ``critic_lr``), ``batch_size_run`` other than
1 with the episode runner (one env). Each entry names the registry kind and the components of it
that read the key; a plugin component that reads one of these keys says so in its class
attribute ``reads_keys``. A value equal to ``NEUTRAL`` is what a non-reader does anyway.
"""
from __future__ import annotations

from typing import Any, Iterable, Mapping

from .loader import ConfigError
from ..registry import learners, runners

ACTOR_CRITIC = frozenset({"facmac", "jad3", "maddpg", "td3", "iql_continuous"})

# key -> (the config key naming the component, the registered names that read the key, hint)
READERS: dict[str, tuple[str, frozenset[str], str]] = {
    "lr": ("learner", frozenset({"q_learner", "dqn", "maddpg_discrete"}),
           "actor-critic learners read actor_lr and critic_lr"),
    "actor_lr": ("learner", ACTOR_CRITIC, "value-based learners read lr"),
    "critic_lr": ("learner", ACTOR_CRITIC | {"maddpg_discrete"}, "value-based learners read lr"),
    "batch_size_run": ("runner", frozenset({"parallel"}), "the episode runner steps one env; runner=parallel "
                                                          "collects from batch_size_run envs"),
}
NEUTRAL: dict[str, Any] = {"batch_size_run": 1}
REGISTRIES = {"learner": learners, "runner": runners}


def reads(kind: str, name: str, key: str) -> bool:
    """Whether the ``kind`` component registered as ``name`` reads ``key``."""
    if name in READERS[key][1]:
        return True
    registry = REGISTRIES[kind]
    return name in registry and key in getattr(registry.get(name), "reads_keys", ())


def check_given_keys(cfg: Mapping[str, Any], given: Iterable[str]) -> None:
    """ConfigError for the first key of ``given`` (set on the command line) that the chosen
    components do not read."""
    for key in given:
        if key not in READERS or cfg.get(key) == NEUTRAL.get(key, object()):
            continue
        kind, names, hint = READERS[key]
        if not reads(kind, str(cfg.get(kind)), key):
            raise ConfigError(f"{key}: {kind} '{cfg.get(kind)}' does not read it ({hint}; read by {kind}s "
                              f"{', '.join(sorted(names))}); leave it unset")
