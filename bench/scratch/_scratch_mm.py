"""Scratch: real-X vs random-X input projection, repeated and alternated; FTZ on/off."""
import os, sys, time
import torch, torch.nn.functional as F
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from _common import full_length_batch, make_experiment
exp = make_experiment(1)
b = full_length_batch(exp)
mac = exp.mac; ag = mac.agent; rnn = ag.rnn
def t(f, n=5):
    f(); s = time.perf_counter()
    for _ in range(n): f()
    return 1e3 * (time.perf_counter() - s) / n
with torch.no_grad():
    prev = torch.cat([torch.zeros_like(b.actions[:, :1]), b.actions], dim=1)
    X = F.relu(ag.fc1(mac.build_inputs(b.obs, prev))).reshape(-1, 64).contiguous()
    W = rnn.ih.weight[0].contiguous()
    Xr = torch.randn_like(X); Xu = torch.relu(torch.randn_like(X))
    print("X stats min-nonzero %.3g max %.3g" % (X[X > 0].min(), X.max()), "W absmin %.3g" % W.abs().min())
    Y = X @ W
    print("Y tiny-nonzero count", int(((Y != 0) & (Y.abs() < 1.2e-38)).sum()), "Y==0", int((Y == 0).sum()))
    for ftz in (False, True, False):
        torch.set_flush_denormal(ftz)
        print(f"ftz={ftz}: realX {t(lambda: X @ W):6.1f}  randX {t(lambda: Xr @ W):6.1f}  relu(randX) {t(lambda: Xu @ W):6.1f}  realX {t(lambda: X @ W):6.1f} ms")
