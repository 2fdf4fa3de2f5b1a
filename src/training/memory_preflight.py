"""Memory preflight: before anything is allocated, the replay buffer's and the networks' bytes,
computed from the config and the env's sizes, against the memory the run can have.

Both are measured by building them on PyTorch's ``meta`` device (shapes, no storage): the
buffer with one slot (its bytes per episode or transition, times ``buffer_size``), the learner
whole (every tensor of its state: online and target networks; plus three copies of the
parameters its optimisers train: the gradient and Adam's two moments). The memory the run can
have is ``MemAvailable`` (``/proc/meminfo``), or what is left under the cgroup's memory limit
when that is lower; on a GPU, its free memory. A run that cannot fit is a one-line ConfigError
naming the key and both sizes.
"""
from __future__ import annotations

import os
from typing import Any, Mapping

import torch

from ..config.loader import ConfigError
from ..config.view import FrozenConfig
from ..envs.base import EnvInfo
from ..registry import buffers, controllers, learners
from ..utils.device import device_of
from ..utils.memory import human_bytes, machine_memory

CGROUP_FILES = (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),  # cgroup v2
                ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes"))


def _read_int(path: str) -> int | None:
    try:
        with open(path) as f:
            text = f.read().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None  # cgroup v2 writes "max" for no limit


def available_memory(device: torch.device) -> tuple[int, str]:
    """(bytes, what they are) the run can allocate on ``device`` now."""
    if device.type == "cuda":
        free, _ = torch.cuda.mem_get_info(device)
        return int(free), f"free on GPU {device}"
    have, where = machine_memory(), "this machine's memory"
    try:
        with open("/proc/meminfo") as f:
            meminfo = dict(line.split(":", 1) for line in f if ":" in line)
        have, where = int(meminfo["MemAvailable"].split()[0]) * 1024, "available (MemAvailable)"
    except (OSError, KeyError, ValueError):
        pass
    for limit_file, usage_file in CGROUP_FILES:
        limit, usage = _read_int(limit_file), _read_int(usage_file)
        if limit is not None and usage is not None and limit - usage < have:
            have, where = max(0, limit - usage), "left under this cgroup's memory limit"
    return have, where


def tensor_bytes(state: Any) -> int:
    """Bytes of every tensor in a nested state (meta tensors count their would-be storage)."""
    if isinstance(state, torch.Tensor):
        return state.numel() * state.element_size()
    if isinstance(state, Mapping):
        return sum(tensor_bytes(v) for v in state.values())
    if isinstance(state, (list, tuple)):
        return sum(tensor_bytes(v) for v in state)
    return 0


def _meta_learner(cfg: FrozenConfig, info: EnvInfo) -> tuple[Any, Any]:
    meta = FrozenConfig({"seed": 0, **cfg.to_dict(), "device": "meta"})
    with torch.device("meta"):
        mac = controllers.get(cfg.mac)(info, meta)
        return mac, learners.get(cfg.learner)(mac, info, meta)


def network_bytes(learner: Any) -> int:
    """The learner's state (networks and targets) plus gradient and Adam moments of what it trains."""
    trained = sum(p.numel() * p.element_size() for opt in vars(learner).values()
                  if isinstance(opt, torch.optim.Optimizer) for g in opt.param_groups for p in g["params"])
    return tensor_bytes(learner.state_dict()) + 3 * trained


def entry_bytes(kind: str, info: EnvInfo, obs_dim: int | None) -> int:
    """Bytes of one slot (an episode or a transition) of the ``kind`` replay buffer."""
    with torch.device("meta"):
        one = buffers.get(kind)(info, 1, seed=0, obs_dim=obs_dim, device="meta")
    return tensor_bytes({k: v for k, v in vars(one).items() if isinstance(v, torch.Tensor)})


def buffer_unit(kind: str) -> str:
    return "episodes" if kind.startswith("episode") else "transitions"


def _largest_dim(cfg: Mapping[str, Any]) -> str:
    """The network size key with the largest value (``hidden_dim 10000000``), for the message."""
    dims = {k: v for k, v in cfg.items() if k.endswith("_dim") and isinstance(v, int) and not isinstance(v, bool)}
    if not dims:
        return "the network sizes"
    key = max(dims, key=dims.get)
    return f"{key} {dims[key]}"


def check_memory(cfg: FrozenConfig, info: EnvInfo) -> None:
    """ConfigError when the replay buffer or the networks cannot fit in the memory available."""
    try:
        mac, learner = _meta_learner(cfg, info)
    except ValueError as e:  # a component's own size check (DQN's joint-action table)
        raise ConfigError(str(e).splitlines()[0]) from None
    kind, size = learner.buffer, int(cfg["buffer_size"])
    per = entry_bytes(kind, info, getattr(mac, "input_dim", None))
    buffer, nets = per * size, network_bytes(learner)
    have, where = available_memory(device_of(cfg))
    if nets > have:
        raise ConfigError(f"{_largest_dim(cfg)}: the networks need {human_bytes(nets)}, {human_bytes(have)} "
                          f"{where}")
    if buffer + nets > have:
        raise ConfigError(f"buffer_size: {size:,} {buffer_unit(kind)} ({kind} buffer, {human_bytes(per)} each) "
                          f"need {human_bytes(buffer)} (and the networks {human_bytes(nets)}), "
                          f"{human_bytes(have)} {where}")
