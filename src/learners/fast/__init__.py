"""Speed machinery of the actor-critic learners; nothing here changes what they compute.

A reader of the maths can skip this package. The learners' ``train()`` methods call two things
from it:

* ``FlatParameters`` (``flat_params.py``): every parameter of a group of networks (the actors;
  the critics and mixers; their targets) in one buffer, its gradient in another, so that Adam
  (PyTorch's fused kernel), the gradient-norm clip and the Polyak update are one op each
  instead of one per parameter tensor. Small networks on a CPU are bound by per-op overhead.
* ``compiled`` (``compiled.py``): a loss as one ``torch.compile`` graph, forward and backward
  (``compile: true``), with a one-line error where compiling fails.
"""
from .compiled import compiled
from .flat_params import FlatParameters

__all__ = ["FlatParameters", "compiled"]
