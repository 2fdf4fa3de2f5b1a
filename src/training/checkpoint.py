"""Checkpoints: ``<run_dir>/models/<t_env>/checkpoint.pt``, loaded with ``weights_only=True``.

A checkpoint holds everything a run needs to continue bit-exactly: the learner (networks,
targets, optimisers, its noise generator), the controller's exploration generator, the replay
buffer (``save_buffer``), every env's random generator, the global torch / numpy / Python
generators, and the training loop's counters. It is written to ``checkpoint.pt.tmp``, fsync'ed
and renamed, so a crash never leaves a half-written ``checkpoint.pt``; it is never written from
non-finite weights. Loading names the file and what is wrong in one line (``CheckpointError``):
not a checkpoint, truncated, another method / env / agent count, or the first tensor whose shape
does not fit. A truncated newest checkpoint falls back to the previous one with a warning.
"""
from __future__ import annotations

import errno
import os
import pickle
import random
import time
from typing import Any, Callable, Mapping

import numpy as np
import torch

from ..errors import CheckpointError, NonFiniteError

FILE = "checkpoint.pt"
FORMAT = "decomarl-checkpoint"
VERSION = 2
STALE_TMP_S = 300  # a .tmp older than this is left over from a crash (a live save takes seconds)


# ---------------------------------------------------------------------------------- saving
def _fsync_dir(path: str) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def remove_stale_tmp(models_dir: str, older_than_s: float = 0.0) -> list[str]:
    """Delete ``models/<t>/checkpoint.pt.tmp`` files left by an interrupted save; returns them."""
    removed = []
    if not os.path.isdir(models_dir):
        return removed
    now = time.time()
    for d in os.listdir(models_dir):
        tmp = os.path.join(models_dir, d, FILE + ".tmp")
        if os.path.isfile(tmp) and now - os.path.getmtime(tmp) >= older_than_s:
            os.remove(tmp)
            removed.append(tmp)
    return removed


def non_finite_tensors(state: Any, prefix: str = "") -> list[str]:
    """Dotted paths of the floating-point tensors in a nested state that hold NaN or inf."""
    bad = []
    if isinstance(state, torch.Tensor):
        if state.is_floating_point() and not bool(torch.isfinite(state).all()):
            bad.append(prefix or "<tensor>")
    elif isinstance(state, Mapping):
        for k, v in state.items():
            bad += non_finite_tensors(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(state, (list, tuple)):
        for i, v in enumerate(state):
            bad += non_finite_tensors(v, f"{prefix}[{i}]")
    return bad


def save_checkpoint(run_dir: str, t_env: int, state: dict[str, Any]) -> str:
    """Write ``state`` (with ``t_env``) to ``models/<t_env>/checkpoint.pt`` atomically and durably.
    Raises ``NonFiniteError`` (writing nothing) if a network or optimiser tensor is NaN/inf."""
    bad = non_finite_tensors(state.get("learner", {}))
    if bad:
        raise NonFiniteError(f"non-finite weights at t_env {t_env} ({len(bad)} tensors, first {bad[0]}); "
                             f"no checkpoint written")
    models = os.path.join(run_dir, "models")
    remove_stale_tmp(models)
    folder = os.path.join(models, str(t_env))
    made = [d for d in (models, folder) if not os.path.isdir(d)]
    for d in made:  # never makedirs: a removed run dir is not made again
        if os.path.lexists(d):
            raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), d)
        os.mkdir(d)
    path = os.path.join(folder, FILE)
    tmp = path + ".tmp"
    try:
        with open(tmp, "wb") as f:
            _save(f, {"format": FORMAT, "version": VERSION, "t_env": t_env, **state})
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)  # never leave a half-written checkpoint
    except BaseException as e:
        _discard(tmp, made)
        name_the_file(e, tmp, path)
        raise
    _fsync_dir(folder)
    return path


def name_the_file(e: BaseException, tmp: str, path: str) -> None:
    """An ``OSError`` of writing ``tmp`` (or of a write call, which names no file) names ``path``,
    the file the user knows."""
    if isinstance(e, OSError) and e.filename in (None, tmp):
        e.filename = path


class _WriteErrors:
    """A file for ``torch.save`` that keeps the ``OSError`` of a refused write (torch reports it
    only as a RuntimeError about the zip writer's position)."""

    def __init__(self, f: Any) -> None:
        self.f, self.error = f, None

    def write(self, data: bytes) -> int:
        try:
            return self.f.write(data)
        except OSError as e:
            self.error = self.error or e
            raise

    def flush(self) -> None:
        self.f.flush()


def _save(f: Any, obj: Any) -> None:
    """``torch.save(obj, f)``; a write the disk refused raises its own ``OSError`` (ENOSPC, EIO)."""
    out = _WriteErrors(f)
    try:
        torch.save(obj, out)
    except RuntimeError:
        if out.error is not None:
            raise out.error from None
        raise


def _discard(tmp: str, made: list[str]) -> None:
    """After a failed save: remove its ``.tmp`` and the folders it made, so the newest checkpoint
    folder always holds a complete checkpoint (and a full disk gets its space back)."""
    try:
        os.remove(tmp)
    except OSError:
        pass
    for d in reversed(made):
        try:
            os.rmdir(d)
        except OSError:
            pass


# ---------------------------------------------------------------------------------- finding
def checkpoint_steps(root: str) -> list[int]:
    return sorted(int(d) for d in os.listdir(root) if d.isdigit() and os.path.isfile(os.path.join(root, d, FILE)))


def _models_root(checkpoint_path: str) -> str:
    root = checkpoint_path
    if os.path.isdir(os.path.join(root, "models")):
        root = os.path.join(root, "models")
    if not os.path.isdir(root):
        raise FileNotFoundError(f"checkpoint_path={checkpoint_path}: no such file or directory")
    return root


def candidates(checkpoint_path: str, load_step: int = 0) -> list[str]:
    """Checkpoint files to try, best first: the file itself; the step closest to ``load_step``;
    or (``load_step`` 0) every saved step, newest first."""
    if os.path.isfile(checkpoint_path):
        return [checkpoint_path]
    root = _models_root(checkpoint_path)
    steps = checkpoint_steps(root)
    if not steps:
        raise FileNotFoundError(f"checkpoint_path={checkpoint_path}: no checkpoints (models/<t_env>/{FILE})")
    if load_step:  # the saved step closest to the one asked for, as EPyMARL
        steps = [min(steps, key=lambda s: abs(s - load_step))]
    return [os.path.join(root, str(s), FILE) for s in reversed(steps)]


def find_checkpoint(checkpoint_path: str, load_step: int = 0) -> str:
    """The checkpoint file under a run's ``models/`` (or a models folder) at ``load_step`` (0 = latest)."""
    return candidates(checkpoint_path, load_step)[0]


# ---------------------------------------------------------------------------------- loading
class Unreadable(CheckpointError):
    """The file is not a readable checkpoint at all (random bytes, truncated, refused pickle)."""


def read_checkpoint(path: str) -> dict[str, Any]:
    """``torch.load(weights_only=True)`` with one-line errors naming the file."""
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - random bytes can raise almost anything from the unpickler
        lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()] or [type(e).__name__]
        blocked = [ln for ln in lines if "GLOBAL" in ln]
        if isinstance(e, pickle.UnpicklingError) and blocked:
            raise Unreadable(f"{path}: refused: it holds objects other than tensors and plain data "
                             f"({blocked[0][:160]})") from None
        boilerplate = ("Weights only load failed", "Check the documentation", "Please file an issue")
        cause = next((ln for ln in lines if not ln.startswith(boilerplate)), lines[0])
        raise Unreadable(f"{path}: not a checkpoint or truncated ({type(e).__name__}: {cause[:160]})") from None
    if not isinstance(ckpt, dict) or "learner" not in ckpt or "t_env" not in ckpt:
        raise Unreadable(f"{path}: not a DecoMARL checkpoint (no 'learner' and 't_env' entries)")
    return ckpt


def load_checkpoint(checkpoint_path: str, load_step: int = 0,
                    warn: Callable[[str], None] | None = None) -> tuple[str, dict[str, Any]]:
    """(file, contents) of the checkpoint to resume from. With ``load_step`` 0 an unreadable newest
    checkpoint (e.g. truncated by a full disk) falls back to the previous one, with a warning."""
    files = candidates(checkpoint_path, load_step)
    if not os.path.isfile(checkpoint_path):
        remove_stale_tmp(os.path.dirname(os.path.dirname(files[0])), older_than_s=STALE_TMP_S)
    first_error: Unreadable | None = None
    for path in files:
        try:
            ckpt = read_checkpoint(path)
        except Unreadable as e:
            if len(files) == 1:
                raise
            first_error = first_error or e
            continue
        if first_error is not None and warn is not None:
            warn(f"{first_error}; using the previous checkpoint {path}")
        return path, ckpt
    raise first_error  # type: ignore[misc]  # every candidate was unreadable


def check_weights_finite(path: str, ckpt: Mapping[str, Any]) -> None:
    """A checkpoint to evaluate, render or transfer from holds finite weights (CheckpointError)."""
    bad = non_finite_tensors(ckpt.get("learner", {}))
    if bad:
        raise CheckpointError(f"{path}: {len(bad)} tensor(s) hold NaN or inf (first {bad[0]}): the weights of a "
                              f"diverged run, refused")


def run_meta(cfg: Any, info: Any) -> dict[str, Any]:
    """What a checkpoint records of the run that wrote it (``check_meta`` compares it on load)."""
    return {"learner": cfg.learner, "env": cfg.env, "n_agents": info.n_agents, "action_type": info.action_type,
            "single_agent_view": bool(cfg.single_agent_view)}


def check_meta(path: str, ckpt: Mapping[str, Any], meta: Mapping[str, Any]) -> None:
    """The checkpoint was written by this method on this env with this many agents."""
    saved = ckpt.get("meta")
    if not isinstance(saved, Mapping):
        return  # written before checkpoints carried their run's identity: the shapes are checked
    for key in ("learner", "env", "n_agents", "action_type", "single_agent_view"):
        if key in saved and key in meta and saved[key] != meta[key]:
            raise CheckpointError(f"{path}: checkpoint of {key} {saved[key]!r}, this run has {meta[key]!r}")


def check_fits(path: str, saved: Any, fresh: Any, prefix: str = "learner") -> None:
    """Every tensor of ``fresh`` (a freshly built learner's state) exists in ``saved`` with the same
    shape; raises ``CheckpointError`` naming the first that does not."""
    if isinstance(fresh, torch.Tensor):
        if not isinstance(saved, torch.Tensor):
            raise CheckpointError(f"{path}: {prefix}: missing or not a tensor in the checkpoint")
        if tuple(saved.shape) != tuple(fresh.shape):
            raise CheckpointError(f"{path}: shape mismatch at {prefix}: {tuple(saved.shape)} in the checkpoint, "
                                  f"{tuple(fresh.shape)} for this config")
    elif isinstance(fresh, Mapping):
        if not isinstance(saved, Mapping):
            raise CheckpointError(f"{path}: {prefix}: expected a mapping in the checkpoint")
        optimiser = prefix.endswith("optimiser")
        for k, v in fresh.items():
            if k == "state" and optimiser:
                continue  # an optimiser's state is empty before its first step; its shapes follow the params
            if k not in saved:
                raise CheckpointError(f"{path}: {prefix}.{k}: missing from the checkpoint (another method?)")
            check_fits(path, saved[k], v, f"{prefix}.{k}")
        extra = [k for k in saved if k not in fresh]
        if extra and not optimiser:
            raise CheckpointError(f"{path}: {prefix}.{extra[0]}: in the checkpoint, but this config builds no such "
                                  f"part (another method?)")


# ------------------------------------------------------------------------- global generators
def global_rng_state() -> dict[str, Any]:
    """torch's, numpy's legacy and Python's global generators, as checkpoint-safe data."""
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    return {"torch": torch.get_rng_state(), "numpy": [kind, keys.tolist(), int(pos), int(has_gauss), float(gauss)],
            "python": random.getstate()}


def set_global_rng_state(state: Mapping[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    kind, keys, pos, has_gauss, gauss = state["numpy"]
    np.random.set_state((kind, np.asarray(keys, dtype=np.uint32), pos, has_gauss, gauss))
    version, internal, gauss_next = state["python"]
    random.setstate((version, tuple(internal), gauss_next))


def generators(*components: Any) -> dict[str, torch.Generator]:
    """Every ``torch.Generator`` attribute of the components, by ``<index>.<attribute>``."""
    return {f"{i}.{name}": g for i, c in enumerate(components)
            for name, g in sorted(vars(c).items()) if isinstance(g, torch.Generator)}
