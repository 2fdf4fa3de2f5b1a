"""Sequences of different lengths as shrinking batches: only the steps each sequence has are computed.

A batch of ``B`` sequences padded to ``T`` steps, sequence ``b`` running steps ``0 .. lengths[b] − 1``,
is *packed*: the sequences are sorted longest first (stably) and their live steps laid out
time-major, step 0 of every sequence, then step 1 of those still running, …, so that step ``t``
is one contiguous block of the ``sizes[t]`` longest sequences (PyTorch's packed-sequence order, in
which ``torch.gru`` takes ``batch_sizes``). A recurrence then runs at step ``t`` on the first
``sizes[t]`` rows of its state only (``scan``), and ``unpack`` puts the results back in the padded
``(B, T, ...)`` layout with zeros at the steps no sequence has (the learners mask them).
"""
from __future__ import annotations

from typing import Callable, Sequence

import torch


class LiveSteps:
    """The live steps of ``B`` padded sequences of ``total`` steps; ``lengths`` ``(B,)`` on the CPU."""

    def __init__(self, lengths: torch.Tensor, total: int, device: torch.device | str) -> None:
        lengths = lengths.to("cpu", torch.long)
        if int(lengths.min()) < 1 or int(lengths.max()) > total:
            raise ValueError(f"sequence lengths must lie in [1, {total}], got {lengths.tolist()}")
        self.B, self.total = lengths.numel(), total
        sorted_lengths, order = torch.sort(lengths, descending=True, stable=True)
        steps = torch.arange(int(sorted_lengths[0]), device=lengths.device)
        self.batch_sizes = (sorted_lengths.unsqueeze(0) > steps.unsqueeze(1)).sum(1)
        self.sizes: list[int] = self.batch_sizes.tolist()  # sequences alive at each step, non-increasing
        rows = torch.cat([order[:n] * total + t for t, n in enumerate(self.sizes)])  # b·T + t, time-major
        self.order, self.rows = order.to(device), rows.to(device)

    @classmethod
    def of(cls, lengths: torch.Tensor | None, total: int, device: torch.device | str) -> "LiveSteps | None":
        """``LiveSteps`` where some sequence is shorter than ``total``; None (compute every step) where
        none is or no lengths are known."""
        if lengths is None or bool((lengths >= total).all()):
            return None
        return cls(lengths, total, device)

    def pack(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, total, ...)`` -> the live steps ``(P, ...)``, time-major in the sorted order."""
        assert x.shape[:2] == (self.B, self.total), (x.shape, self.B, self.total)
        return x.reshape(self.B * self.total, *x.shape[2:]).index_select(0, self.rows)

    def unpack(self, packed: torch.Tensor) -> torch.Tensor:
        """The inverse of ``pack``: ``(P, ...)`` -> ``(B, total, ...)``, zeros at the steps not live."""
        rest = packed.shape[1:]
        out = packed.new_zeros(self.B * self.total, *rest).index_copy(0, self.rows, packed)
        return out.view(self.B, self.total, *rest)

    def sort(self, x: torch.Tensor) -> torch.Tensor:
        """Per-sequence values ``(B, ...)`` (an initial state) in the sorted order."""
        return x.index_select(0, self.order)

    def scan(self, step: Callable[..., tuple[Sequence[torch.Tensor], torch.Tensor]], inputs: Sequence[torch.Tensor],
             state: torch.Tensor, dim: int = 0, rows: int = 1) -> list[torch.Tensor]:
        """Run ``outputs, state = step(*inputs_t, state)`` over the steps, the state cut at each step
        to the sequences still alive. ``inputs`` are packed along ``dim`` with ``rows`` rows per
        sequence and step (the state likewise, sorted); returns each output packed the same way.

        The inputs are split with ``torch.split`` (its backward joins the steps' gradients once;
        indexing would build a full-size gradient for every step)."""
        chunks = [n * rows for n in self.sizes]
        per_step = zip(*(x.split(chunks, dim) for x in inputs))
        outs: list[list[torch.Tensor]] = []
        for n, xs in zip(chunks, per_step):
            if state.shape[dim] != n:
                state = state.narrow(dim, 0, n)
            y, state = step(*xs, state)
            outs.append(list(y))
        return [torch.cat(o, dim) for o in zip(*outs)]


def each_live_step(fn: Callable[..., torch.Tensor], live: LiveSteps | None, *xs: torch.Tensor) -> torch.Tensor:
    """``fn(*xs)`` of a function that treats every step on its own, on ``(B, T, ...)`` inputs: with
    ``live`` on the live steps' rows only (zeros elsewhere), without on every step."""
    if live is None:
        return fn(*xs)
    return live.unpack(fn(*(live.pack(x) for x in xs)))
