"""A loss as one ``torch.compile`` graph, forward and backward (``compile: true``)."""
from __future__ import annotations

import functools
from typing import Any, Callable

import torch

from ...errors import RunError


def compiled(loss: Callable) -> Callable:
    """``loss`` as one graph, forward and backward: no graph breaks allowed (``fullgraph``) and
    the batch size fixed (``dynamic=False``). A failure to compile (no C++ compiler, a graph
    break in a plugin's loss) is one line naming the loss and the key that turns compiling off.
    Random draws and numbers that change between calls must come in as tensors, or the graph
    is compiled again."""
    graph = torch.compile(loss, fullgraph=True, dynamic=False)

    @functools.wraps(loss)
    def run(*args: Any) -> Any:
        try:
            return graph(*args)
        except torch._dynamo.exc.TorchDynamoException as e:
            inner = getattr(e, "inner_exception", e)  # a backend failure wraps the compiler's error
            first = (str(inner).strip().splitlines() or [type(inner).__name__])[0]
            raise RunError(f"compile: torch.compile of {loss.__qualname__} failed ({first}); "
                           f"run with compile=False to train with eager losses") from e

    run.graph = graph
    return run
