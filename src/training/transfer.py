"""Transfer: start a run from the agent weights of a run with another number of agents.

A learner declares in ``transferable`` the modules whose weights every agent uses and whose sizes
do not depend on the agent count, as ``{attribute: groups key}``: the attribute is also the
module's entry in the learner's ``state_dict``, the key (``agent_groups``, ``actor_groups``,
``critic_groups``) says which agents share each weight set. QMIX, VDN and IQL declare their agent
network and its target; FACMAC, JAD3 and continuous IQL their actors and per-agent critics and
the targets; MADDPG its actors only (the central critic reads every agent's action); DQN nothing
(its joint-action network is sized by the agent count). Those modules load the source's tensors;
target networks start as copies of the loaded online ones (``transfer_targets: online``, as the
thesis fine-tuned) or from the source's targets (``source``); the rest (mixer, central critic, optimisers, reward statistics, update counters) stays as this
run built it, so training and the ε / σ schedules start afresh at t_env 0.

Groups: a grouped layer stacks one weight set per group along its first axis (copy-major when a
critic keeps several approximations, see ``AgentGroups.repeated``). Equal group counts load one
to one (group g from group g); a checkpoint with one shared group starts every group of this run
from it; any other pair of counts is refused.

Every refusal is one line (``CheckpointError``) naming the key or the tensor: another learner,
env or action type, agent ids in the input (``obs_agent_id`` sizes it by the agent count), group
counts that do not map, and tensors whose shapes differ (another observation size or network).
"""
from __future__ import annotations

from typing import Any, Callable, Mapping

import torch

from ..errors import CheckpointError
from ..modules.grouping import AgentGroups
from .checkpoint import check_weights_finite, load_checkpoint

KEY = "transfer_from"
SAME = ("learner", "env", "action_type", "single_agent_view")  # what the source run must share


def declared(learner_cls: type, name: str) -> dict[str, str]:
    """The learner's ``transferable`` modules; refuses a learner that declares none."""
    parts = dict(getattr(learner_cls, "transferable", None) or {})
    if not parts:
        raise CheckpointError(f"{KEY}: learner '{name}' has no weights that fit another number of agents "
                              f"({learner_cls.__name__}.transferable is empty or missing)")
    return parts


def read_source(source: str, load_step: int = 0,
                warn: Callable[[str], None] | None = None) -> tuple[str, dict[str, Any]]:
    """(file, contents) of the source checkpoint: ``source`` is a run dir, its models/ dir or a
    checkpoint file; ``load_step`` as for ``checkpoint_path``."""
    try:
        path, ckpt = load_checkpoint(source, load_step, warn=warn)
        check_weights_finite(path, ckpt)
        return path, ckpt
    except FileNotFoundError as e:
        raise CheckpointError(str(e).replace("checkpoint_path=", f"{KEY}=")) from None
    except CheckpointError as e:
        raise CheckpointError(f"{KEY}: {e}") from None


def check_source(path: str, ckpt: Mapping[str, Any], cfg: Any, info: Any) -> None:
    """The source was written by this learner on this env (any agent count), and this run's
    network input does not grow with the agent count."""
    saved = ckpt.get("meta") if isinstance(ckpt.get("meta"), Mapping) else {}
    here = {"learner": cfg.learner, "env": cfg.env, "action_type": info.action_type,
            "single_agent_view": bool(cfg.single_agent_view)}
    for key in SAME:
        if key in saved and saved[key] != here[key]:
            raise CheckpointError(f"{KEY}: {path} is a checkpoint of {key} {saved[key]!r}, this run has "
                                  f"{here[key]!r}: weights transfer between runs of one learner on one env")
    n_saved = saved.get("n_agents", info.n_agents)
    if cfg.get("obs_agent_id") and n_saved != info.n_agents:
        raise CheckpointError(f"obs_agent_id: True makes the network input grow with the agent count "
                              f"({n_saved} agents in {path}, {info.n_agents} here): {KEY} needs obs_agent_id=False")


def _saved_groups(saved: torch.Tensor, fresh: torch.Tensor, n_groups: int) -> int:
    """The checkpoint's number of weight groups when ``saved`` differs from ``fresh`` (this run's,
    ``n_groups`` groups) along the group axis alone; 0 when the shapes differ otherwise."""
    if saved.dim() != fresh.dim() or saved.shape[1:] != fresh.shape[1:] or fresh.shape[0] % n_groups:
        return 0
    copies = fresh.shape[0] // n_groups  # approximations of a critic (1 elsewhere)
    return 0 if saved.shape[0] % copies else saved.shape[0] // copies


def _repeat_groups(saved: torch.Tensor, n_groups: int) -> torch.Tensor:
    """One shared group's weights ``(copies, ...)`` for each of ``n_groups``: ``(copies · n_groups, ...)``,
    copy-major (virtual group k·G + g takes copy k)."""
    copies = saved.shape[0]
    return saved.unsqueeze(1).expand(copies, n_groups, *saved.shape[1:]).reshape(copies * n_groups, *saved.shape[1:])


Mismatch = tuple[str, tuple[int, ...], tuple[int, ...]]  # tensor, shape in the checkpoint, shape here


def fit_module(path: str, module: str, saved: Any, fresh: Mapping[str, torch.Tensor], n_groups: int,
               groups_key: str) -> tuple[dict[str, torch.Tensor], list[Mismatch]]:
    """The state dict ``module`` loads from the checkpoint's ``saved`` one (``fresh``: this run's),
    and the tensors whose shapes do not fit."""
    if not isinstance(saved, Mapping):
        raise CheckpointError(f"{KEY}: {path} has no '{module}' weights (another method?)")
    extra = [k for k in saved if k not in fresh]
    if extra:
        raise CheckpointError(f"{KEY}: {path}: {module}.{extra[0]} is in the checkpoint, but not in this "
                              f"config's network (another network?)")
    out, bad = {}, []
    for name, f in fresh.items():
        s = saved.get(name)
        if not isinstance(s, torch.Tensor):
            raise CheckpointError(f"{KEY}: {path}: {module}.{name} is missing from the checkpoint (another network?)")
        if s.shape == f.shape:
            out[name] = s
            continue
        groups = _saved_groups(s, f, n_groups)
        if groups == 1:
            out[name] = _repeat_groups(s, n_groups)
        elif groups:
            raise CheckpointError(f"{groups_key}: {path} has {groups} weight groups at {module}.{name}, this "
                                  f"run {n_groups}: {KEY} maps one shared group onto any groups, or equal "
                                  f"numbers of groups one to one")
        else:
            bad.append((f"{module}.{name}", tuple(s.shape), tuple(f.shape)))
    return out, bad


def source_module(module: str, cfg: Any) -> str:
    """The checkpoint module that ``module`` loads: a target network loads the source's online
    network with ``transfer_targets: online`` (the thesis's fine-tuning), its own target with ``source``."""
    online = module.removeprefix("target_")
    return online if online != module and cfg.get("transfer_targets", "online") == "online" else module


def transfer_state(path: str, ckpt: Mapping[str, Any], learner: Any, cfg: Any,
                   info: Any) -> dict[str, dict[str, torch.Tensor]]:
    """For each transferable module of ``learner``: the state dict it loads from ``ckpt``.
    Raises a one-line ``CheckpointError`` when they do not fit (nothing is loaded)."""
    parts = declared(type(learner), cfg.learner)
    check_source(path, ckpt, cfg, info)
    saved, plan, bad = ckpt["learner"], {}, []
    for module, groups_key in parts.items():
        n_groups = AgentGroups(cfg.get(groups_key, "shared"), info.n_agents, groups_key).n_groups
        plan[module], misfits = fit_module(path, module, saved.get(source_module(module, cfg)),
                                           getattr(learner, module).state_dict(), n_groups, groups_key)
        bad += misfits
    if bad:
        (name, s_shape, f_shape), others = bad[0], [b[0] for b in bad[1:]]
        also = f"; also {', '.join(others[:5])}" if others else ""
        also += f" and {len(others) - 5} more" if len(others) > 5 else ""
        raise CheckpointError(f"{KEY}: {path}: shape mismatch at {name}: {s_shape} in the checkpoint, {f_shape} "
                              f"here (another observation size or network){also}")
    return plan


def transfer_weights(learner: Any, cfg: Any, info: Any, warn: Callable[[str], None] | None = None) -> str:
    """Load the agent weights of ``cfg.transfer_from`` into ``learner``; returns a line for the log."""
    path, ckpt = read_source(str(cfg.transfer_from), int(cfg.get("load_step", 0)), warn)
    plan = transfer_state(path, ckpt, learner, cfg, info)
    for module, state in plan.items():
        getattr(learner, module).load_state_dict(state)
    n_saved = (ckpt.get("meta") or {}).get("n_agents", "?")
    return (f"transferred {', '.join(plan)} from {path} (t_env {ckpt['t_env']}, {n_saved} agents -> "
            f"{info.n_agents}); the rest starts fresh at t_env 0")
