"""Scratch: time the pieces of q_sequence's GRU call on a real batch."""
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
    inp = mac.build_inputs(b.obs, prev)
    x = F.relu(ag.fc1(inp))
    B, T, N, _ = x.shape
    xs = x.transpose(1, 2).reshape(B * N, T, -1)
    h0 = torch.zeros(1, B * N, 64)
    params = [rnn.ih.weight[0].t(), rnn.hh.weight[0].t(), rnn.ih.bias[0], rnn.hh.bias[0]]
    print("q_sequence (no grad)      %.1f ms" % t(lambda: mac.q_sequence(b)))
    print("torch.gru batch_first     %.1f ms" % t(lambda: torch.gru(xs, h0, params, True, 1, 0.0, True, False, True)))
    xt = xs.transpose(0, 1).contiguous()
    print("torch.gru time-major      %.1f ms" % t(lambda: torch.gru(xt, h0, params, True, 1, 0.0, True, False, False)))
    pc = [p.contiguous() for p in params]
    print("torch.gru contiguous W    %.1f ms" % t(lambda: torch.gru(xt, h0, pc, True, 1, 0.0, True, False, False)))
    X = xt.reshape(-1, 64)
    print("input proj mm X@W_ih^T    %.1f ms" % t(lambda: X @ params[0].t()))
    print("  X has denormals:", bool(((X != 0) & (X.abs() < 1.1754944e-38)).any()), " zeros frac %.2f" % (X == 0).float().mean())
    Xr = torch.randn_like(X)
    print("same mm, random X         %.1f ms" % t(lambda: Xr @ params[0].t()))
    torch.set_flush_denormal(True)
    print("flush_denormal: mm        %.1f ms" % t(lambda: X @ params[0].t()))
    print("flush_denormal: gru       %.1f ms" % t(lambda: torch.gru(xt, h0, params, True, 1, 0.0, True, False, False)))
    print("flush_denormal: q_seq     %.1f ms" % t(lambda: mac.q_sequence(b)))
