"""Prototype (not in src): the critic's 64 -> 1 output layer as a hand-written autograd Function.

Forward  q = baddbmm(b, h, w);  backward  dh = g * wᵀ (broadcast),  dw = (gᵀ h)ᵀ,  db = Σ g.
Checks the gradients against autograd, then times JAD3 updates (Pistonball 15, batch 100)
with the stock layer and with the Function, alternating in one process.
"""
import sys
import time

import torch

sys.path.insert(0, "bench")
import decomarl.modules.grouped as G  # noqa: E402
from continuous_training import experiment  # noqa: E402


class OutLayer(torch.autograd.Function):
    @staticmethod
    def forward(ctx, h, w, b):  # h (G, R, H), w (G, H, 1), b (G, 1)
        ctx.save_for_backward(h, w)
        return torch.baddbmm(b.unsqueeze(1), h, w)

    @staticmethod
    def backward(ctx, g):  # g (G, R, 1)
        h, w = ctx.saved_tensors
        dh = g * w.transpose(1, 2) if ctx.needs_input_grad[0] else None
        dw = torch.bmm(g.transpose(1, 2), h).transpose(1, 2) if ctx.needs_input_grad[1] else None
        db = g.sum(1) if ctx.needs_input_grad[2] else None
        return dh, dw, db


h = torch.randn(2, 30, 8, dtype=torch.double, requires_grad=True)
w = torch.randn(2, 8, 1, dtype=torch.double, requires_grad=True)
b = torch.randn(2, 1, dtype=torch.double, requires_grad=True)
assert torch.autograd.gradcheck(OutLayer.apply, (h, w, b))

stock = G.GroupedLinear.forward_laid_out


def patched(self, x):
    if self.out_features == 1 and self.block:
        return OutLayer.apply(x, self.weight, self.bias)
    return stock(self, x)


exp = experiment("jad3", "pistonball_continuous", {"batch_size_run": 1})
L = exp.learner
while exp.buffer.size < 1000:
    chunk, _ = exp.runner.run()
    exp.buffer.insert(chunk)
res = {"stock": [], "function": []}
for _ in range(5):
    for m in res:
        G.GroupedLinear.forward_laid_out = stock if m == "stock" else patched
        for _ in range(20):
            L.train(exp.buffer.sample(100), 0)
        t = time.perf_counter()
        for _ in range(150):
            L.train(exp.buffer.sample(100), 0)
        res[m].append((time.perf_counter() - t) / 150 * 1e3)
for m, v in res.items():
    v = sorted(v)
    print(f"{m}: median {v[len(v) // 2]:.2f} ms/update (min {v[0]:.2f}, max {v[-1]:.2f})")
exp.close()
