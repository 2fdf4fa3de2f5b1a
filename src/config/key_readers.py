"""Which component reads which config key: a key the run's chosen components do not read is an error.

Each component class declares the top-level config keys it reads in its class attribute
``reads_keys`` (a frozenset, next to its contract attributes; a subclass's declaration adds to its
bases'). ``RUN_KEYS`` are read by every run whatever its components: the loop, the checkpoints, the
run record, the results folder. A key set on the command line (or in a user's own YAML file) that
neither ``RUN_KEYS`` nor any chosen component declares is refused by ``check_given_keys`` (called by
``validate``) in one line naming the key and the components that would read it: ``lr`` with an
actor-critic learner (which reads ``actor_lr`` / ``critic_lr``), ``batch_size_run=2`` with the
episode runner (one env), ``mixer_args.mixing_embed_dim=64`` without a mixer. A value equal to
``NEUTRAL`` is what a non-reader does anyway and is accepted. tests/test_key_readers.py records every
read of a real run's config and holds each component to its declaration.
"""
from __future__ import annotations

import os
from typing import Any, Iterable, Mapping

from ..errors import ConfigError
from ..registry import Registry, agents, buffers, controllers, critics, envs, learners, mixers, runners
from .loader import CONFIG_DIR, read_yaml

RUN_KEYS = frozenset({
    # components and the env every run builds (env_args: the env adapter's own keys, checked by it)
    "runner", "mac", "learner", "env", "test_env_args", "single_agent_view", "plugins",
    # the loop: length, updates, tests, logs
    "seed", "t_max", "test_interval", "test_nepisode", "log_interval", "batch_size", "buffer_size", "learning_starts",
    "updates_per_round", "extra_update_on_termination", "update_schedule",
    # checkpoints, loading, resuming
    "save_model", "save_model_interval", "save_buffer", "checkpoint_path", "load_step", "evaluate", "resume",
    "transfer_from", "transfer_targets", "seeds", "seeds_parallel",
    # the run record and the process
    "use_tensorboard", "use_tqdm", "local_results_path", "observers", "sql_url", "mongo_url", "wandb_project",
    "wandb_entity", "wandb_group", "wandb_mode", "device", "torch_threads", "keep_freed_memory",
})
# one env, stepped in this process: what a runner without parallel envs does
NEUTRAL: dict[str, Any] = {"batch_size_run": 1, "env_processes": False}

# the config key naming each kind of component a run chooses (the buffer is the learner's)
CHOICE_KEYS: dict[str, Registry] = {"env": envs, "runner": runners, "mac": controllers, "learner": learners,
                                    "agent": agents, "actor": agents, "mixer": mixers, "critic": critics}
REGISTRIES = (envs, runners, controllers, learners, buffers, agents, mixers, critics)


def declared_keys(component: Any) -> frozenset[str]:
    """The keys a component class declares it reads, its bases' included."""
    out: frozenset[str] = frozenset()
    for cls in getattr(component, "__mro__", (type(component),)):
        out |= frozenset(vars(cls).get("reads_keys", ()))
    return out


def chosen_components(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """``"learner 'q_learner'"`` -> its class, for every component this config chooses."""
    out = {}
    for key, registry in CHOICE_KEYS.items():
        name = cfg.get(key)
        if isinstance(name, str) and name in registry:
            out[f"{registry.kind} '{name}'"] = registry.get(name)
    learner = out.get(f"learner '{cfg.get('learner')}'")
    buffer = getattr(learner, "buffer", None)
    if isinstance(buffer, str) and buffer in buffers:
        out[f"buffer '{buffer}'"] = buffers.get(buffer)
    return out


def is_read(cfg: Mapping[str, Any], key: str) -> bool:
    """Whether the run of ``cfg`` reads the top-level ``key`` (or its value changes nothing)."""
    if key in RUN_KEYS or (key in NEUTRAL and cfg.get(key) == NEUTRAL[key]):
        return True
    return any(key in declared_keys(c) for c in chosen_components(cfg).values())


def readers(key: str) -> str:
    """``learners dqn, q_learner; runners parallel``: the registered components declaring ``key``."""
    parts = []
    for registry in REGISTRIES:
        names = [n for n in registry.names() if key in declared_keys(registry.get(n))]
        if names:
            parts.append(f"{registry.kind}s {', '.join(names)}")
    return "; ".join(parts) or "no registered component"


def check_given_keys(cfg: Mapping[str, Any], given: Iterable[str], files: Iterable[str] = ()) -> None:
    """ConfigError for the first key set by the user that the chosen components do not read:
    ``given``, the dotted keys of the command line; ``files``, the config layers, of which those
    outside the package's config folder (a user's own ``--config`` / ``--env-config`` file and
    what it extends) count as the user's."""
    sources = [("", list(given))]
    for path in files:
        if not os.path.abspath(path).startswith(CONFIG_DIR + os.sep):
            sources.append((f"{path}: ", [k for k in read_yaml(path) if k != "extends"]))
    for where, keys in sources:
        for dotted in keys:
            key = dotted.split(".", 1)[0]
            if not is_read(cfg, key):
                chosen = ", ".join(chosen_components(cfg))
                raise ConfigError(f"{where}{dotted}: not read by this run's components ({chosen}); read by "
                                  f"{readers(key)}; leave it unset")
