"""Checkpoints: ``<run_dir>/models/<t_env>/checkpoint.pt``, loaded with ``weights_only=True``."""
from __future__ import annotations

import os
from typing import Any

import torch

FILE = "checkpoint.pt"


def save_checkpoint(run_dir: str, t_env: int, learner: Any, extra: dict[str, Any]) -> str:
    folder = os.path.join(run_dir, "models", str(t_env))
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, FILE)
    tmp = path + ".tmp"
    torch.save({"t_env": t_env, "learner": learner.state_dict(), **extra}, tmp)
    os.replace(tmp, path)  # never leave a half-written checkpoint
    return path


def find_checkpoint(checkpoint_path: str, load_step: int = 0) -> str:
    """The checkpoint file under a run's ``models/`` (or a models folder) at ``load_step`` (0 = latest)."""
    if os.path.isfile(checkpoint_path):
        return checkpoint_path
    root = checkpoint_path
    if os.path.isdir(os.path.join(root, "models")):
        root = os.path.join(root, "models")
    if not os.path.isdir(root):
        raise FileNotFoundError(f"checkpoint_path={checkpoint_path}: no such directory")
    steps = sorted(int(d) for d in os.listdir(root) if d.isdigit() and os.path.isfile(os.path.join(root, d, FILE)))
    if not steps:
        raise FileNotFoundError(f"checkpoint_path={checkpoint_path}: no checkpoints (models/<t_env>/{FILE})")
    if load_step == 0:
        step = steps[-1]
    else:  # the saved step closest to the one asked for, as EPyMARL
        step = min(steps, key=lambda s: abs(s - load_step))
    return os.path.join(root, str(step), FILE)


def load_checkpoint(path: str) -> dict[str, Any]:
    return torch.load(path, map_location="cpu", weights_only=True)
