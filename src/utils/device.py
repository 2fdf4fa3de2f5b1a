"""Where a run computes: the ``device`` key, and random draws that do not depend on it.

Learners, replay buffers and the acting forward pass run on the run's device; environments,
their workers and every random generator stay on the CPU. A draw is made on the CPU from the
run's own generator and then moved (``draw``), so one seed gives the same random stream —
exploration, replay indices, target noise — on any device; only the arithmetic differs.
"""
from __future__ import annotations

import re
from typing import Any, Callable

import torch

CHOICES = "cpu, cuda, cuda:<index> or auto"


def resolve_device(name: Any, present: bool = True) -> torch.device:
    """``cpu``, ``cuda`` / ``cuda:<n>`` (an error if this torch sees no such GPU, unless not
    ``present``: only the form is checked) or ``auto`` (the first CUDA GPU if there is one, else the CPU)."""
    text = str(name).strip().lower()
    if text == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if text == "cpu":
        return torch.device("cpu")
    match = re.fullmatch(r"cuda(?::(\d+))?", text)
    if match is None:
        raise ValueError(f"device: must be {CHOICES}, got {name!r}")
    if not present:
        return torch.device("cuda", int(match.group(1) or 0))
    if not torch.cuda.is_available():
        raise ValueError(f"device: {name!r} asked for, but this torch ({torch.__version__}) sees no CUDA GPU; "
                         f"use device=cpu or device=auto")
    index = int(match.group(1) or 0)
    if index >= torch.cuda.device_count():
        raise ValueError(f"device: {name!r} asked for, but this machine has {torch.cuda.device_count()} CUDA GPU(s)")
    return torch.device("cuda", index)


def device_of(cfg: Any) -> torch.device:
    """The run's device from its config (``device``, ``cpu`` when the config has none). ``meta``
    (never a user's value: ``validate`` refuses it) builds networks and buffers without memory,
    to measure them (``memory_preflight``)."""
    name = cfg.get("device") or "cpu"
    return torch.device("meta") if name == "meta" else resolve_device(name)


def draw(sampler: Callable[..., torch.Tensor], *args: Any, generator: torch.Generator | None,
         device: torch.device, **kwargs: Any) -> torch.Tensor:
    """``sampler(*args)`` (``torch.rand``, ``torch.randn``, ``torch.randint``, ...) from ``generator``
    on the generator's own device, moved to ``device``: the same numbers whatever ``device`` is
    (no generator: torch's global one of ``device``)."""
    home = generator.device if generator is not None else device
    return sampler(*args, generator=generator, device=home, **kwargs).to(device)


def host_to_device(x: Any, device: torch.device, dtype: torch.dtype | None = None) -> torch.Tensor:
    """A numpy array (or CPU tensor) as a tensor on ``device``: on a GPU through pinned memory
    with an asynchronous copy; on the CPU the array's own memory, no copy."""
    t = torch.as_tensor(x, dtype=dtype, device="cpu")
    if device.type == "cuda":
        return t.pin_memory().to(device, non_blocking=True)
    return t.to(device)
