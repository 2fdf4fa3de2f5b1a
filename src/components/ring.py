"""Saving and restoring a ring buffer's filled slots (what both replay buffers share)."""
from __future__ import annotations

from typing import Any, Mapping, Sequence

from ..errors import CheckpointError


def ring_state(buffer: Any, fields: Sequence[str]) -> dict[str, Any]:
    """The filled slots ``[:size]`` of each field (copies: a saved view would carry the whole
    preallocated tensor) and the ring position."""
    return {"index": buffer.index, "size": buffer.size,
            **{name: getattr(buffer, name)[:buffer.size].clone() for name in fields}}


def load_ring(buffer: Any, saved: Mapping[str, Any], fields: Sequence[str]) -> None:
    """Copy the saved filled slots ``[:size]`` of each field into ``buffer``; the shapes must fit."""
    size = int(saved["size"])
    if size > buffer.capacity:
        raise CheckpointError(f"buffer: the checkpoint holds {size} entries, buffer_size is {buffer.capacity}")
    for name in fields:
        dest, src = getattr(buffer, name), saved[name]
        if tuple(src.shape[1:]) != tuple(dest.shape[1:]) or src.shape[0] != size:
            raise CheckpointError(f"buffer.{name}: shape {tuple(src.shape)} in the checkpoint does not fit "
                                  f"{(size, *dest.shape[1:])}")
        dest[:size] = src
    buffer.index, buffer.size = int(saved["index"]), size
