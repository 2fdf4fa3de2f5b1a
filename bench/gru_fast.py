"""Candidate replacement for the shared-weight GRU sequence: a custom autograd Function.

Forward: one big input-projection matmul for all steps, then a per-step loop that writes the
hidden states and the gate activations into preallocated (T, M, *) buffers. Backward: a per-step
loop only for the recurrence (dh), with every weight gradient and the input gradient done as ONE
big matmul over all T*M rows (autograd through torch.gru does 2 small matmuls per step instead).

    python bench/gru_fast.py --reps 5     # checks gradients vs torch.gru, then times both
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import torch


class SeqGRU(torch.autograd.Function):
    """x (T, M, I), h0 (M, H), w_ih (3H, I), w_hh (3H, H), b_ih, b_hh (3H,) -> hs (T, M, H). PyTorch GRU equations."""

    @staticmethod
    def forward(ctx, x, h0, w_ih, w_hh, b_ih, b_hh):
        T, M, _ = x.shape
        H = h0.shape[-1]
        gi = torch.addmm(b_ih, x.reshape(T * M, -1), w_ih.t()).view(T, M, 3 * H)
        hs = x.new_empty(T, M, H)
        rz = x.new_empty(T, M, 2 * H)  # sigmoid(r), sigmoid(z)
        nn_ = x.new_empty(T, M, H)     # tanh(n)
        ghn = x.new_empty(T, M, H)     # W_hn h + b_hn
        h = h0
        w_hh_t = w_hh.t()
        for t in range(T):
            gh = torch.addmm(b_hh, h, w_hh_t)
            g = gi[t]
            torch.sigmoid(g[:, :2 * H] + gh[:, :2 * H], out=rz[t])
            r, z = rz[t, :, :H], rz[t, :, H:]
            ghn[t] = gh[:, 2 * H:]
            torch.tanh(torch.addcmul(g[:, 2 * H:], r, ghn[t]), out=nn_[t])
            # h' = (1 - z) * n + z * h = n + z * (h - n)
            torch.addcmul(nn_[t], z, h - nn_[t], out=hs[t])
            h = hs[t]
        ctx.save_for_backward(x, h0, w_ih, w_hh, hs, rz, nn_, ghn)
        return hs

    @staticmethod
    def backward(ctx, d_hs):
        x, h0, w_ih, w_hh, hs, rz, nn_, ghn = ctx.saved_tensors
        T, M, H = hs.shape
        h_prev = torch.cat([h0.unsqueeze(0), hs[:-1]], 0)
        r, z = rz[..., :H], rz[..., H:]
        # vectorised over all steps (no dependence on the recursion):
        one_m_z = 1 - z
        dn_coef = one_m_z * (1 - nn_ * nn_)          # dh -> d(pre-tanh n)
        dz_coef = (h_prev - nn_) * z * one_m_z       # dh -> d(pre-sigmoid z)
        dr_coef = ghn * r * (1 - r)                  # d(pre-tanh n) -> d(pre-sigmoid r)
        d_gi = x.new_empty(T, M, 3 * H)
        d_gh = x.new_empty(T, M, 3 * H)
        dh = torch.zeros_like(h0)
        d_hs = d_hs.contiguous()
        for t in range(T - 1, -1, -1):
            dh = dh + d_hs[t]
            dn = dh * dn_coef[t]
            gi_t, gh_t = d_gi[t], d_gh[t]
            torch.mul(dn, dr_coef[t], out=gi_t[:, :H])
            torch.mul(dh, dz_coef[t], out=gi_t[:, H:2 * H])
            gi_t[:, 2 * H:] = dn
            gh_t[:, :2 * H] = gi_t[:, :2 * H]
            torch.mul(dn, r[t], out=gh_t[:, 2 * H:])
            dh = torch.addmm(dh * z[t], gh_t, w_hh)
        d_gi2, d_gh2 = d_gi.view(T * M, 3 * H), d_gh.view(T * M, 3 * H)
        dx = (d_gi2 @ w_ih).view_as(x) if ctx.needs_input_grad[0] else None
        dw_ih = d_gi2.t() @ x.reshape(T * M, -1)
        dw_hh = d_gh2.t() @ h_prev.reshape(T * M, H)
        return dx, dh, dw_ih, dw_hh, d_gi2.sum(0), d_gh2.sum(0)


def seq_gru(rnn, x, h0):
    """Drop-in for GroupedGRUCell.sequence (one group): x (B, T, N, I), h0 (B, N, H) -> (B, T, N, H)."""
    B, T, N, I = x.shape
    xs = x.permute(1, 0, 2, 3).reshape(T, B * N, I)
    hs = SeqGRU.apply(xs, h0.reshape(B * N, -1), rnn.ih.weight[0].t(), rnn.hh.weight[0].t(),
                      rnn.ih.bias[0], rnn.hh.bias[0])
    return hs.view(T, B, N, -1).transpose(0, 1)


def _time(fn, reps):
    for _ in range(2):
        fn()
    w, c = [], []
    for _ in range(reps):
        a, b = time.perf_counter(), time.process_time()
        fn()
        c.append(time.process_time() - b); w.append(time.perf_counter() - a)
    return 1e3 * statistics.median(w), 1e3 * statistics.median(c)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--update", action="store_true", help="also time the full learner update with it patched in")
    args = p.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from decomarl.modules.grouped import GroupedGRUCell
    from decomarl.modules.grouping import AgentGroups
    rnn = GroupedGRUCell(64, 64, AgentGroups("shared", 15, "agent_groups"))
    x0 = torch.relu(torch.randn(20, 126, 15, 64))
    h0 = torch.zeros(20, 15, 64)
    gy = torch.randn(20, 126, 15, 64)

    def grads(f):
        rnn.zero_grad()
        x = x0.clone().requires_grad_(True)
        y = f(x)
        (y * gy).sum().backward()
        return y.detach(), x.grad, [q.grad.clone() for q in rnn.parameters()]

    y1, dx1, g1 = grads(lambda x: rnn.sequence(x, h0))
    y2, dx2, g2 = grads(lambda x: seq_gru(rnn, x, h0))
    rel = lambda a, b: ((a - b).abs().max() / b.abs().max()).item()  # noqa: E731
    print(f"max rel diff: out {rel(y2, y1):.1e}, dx {rel(dx2, dx1):.1e}, "
          f"dparams {max(rel(a, b) for a, b in zip(g2, g1)):.1e}")

    def fb(f):
        def run():
            x = x0.clone().requires_grad_(True)
            f(x).sum().backward()
        return run
    with torch.no_grad():
        a = _time(lambda: rnn.sequence(x0, h0), args.reps)
        b = _time(lambda: seq_gru(rnn, x0, h0), args.reps)
    print(f"fwd no-grad   torch.gru wall {a[0]:6.1f} cpu {a[1]:6.1f} ms | SeqGRU wall {b[0]:6.1f} cpu {b[1]:6.1f} ms")
    a = _time(fb(lambda x: rnn.sequence(x, h0)), args.reps)
    b = _time(fb(lambda x: seq_gru(rnn, x, h0)), args.reps)
    print(f"fwd+bwd       torch.gru wall {a[0]:6.1f} cpu {a[1]:6.1f} ms | SeqGRU wall {b[0]:6.1f} cpu {b[1]:6.1f} ms"
          f"  (cpu x{a[1] / b[1]:.2f})")

    if args.update:
        from _common import full_length_batch, make_experiment
        exp = make_experiment(1)
        batch = full_length_batch(exp)
        base = _time(lambda: exp.learner.train(batch, 0), args.reps)
        orig = GroupedGRUCell.sequence

        def patched(self, x, h0):
            if self.ih.n_groups == 1 and torch.is_grad_enabled():
                return seq_gru(self, x, h0)
            return orig(self, x, h0)  # no-grad (target net / acting): torch.gru's forward is fine
        GroupedGRUCell.sequence = patched
        new = _time(lambda: exp.learner.train(batch, 0), args.reps)
        GroupedGRUCell.sequence = orig
        again = _time(lambda: exp.learner.train(batch, 0), args.reps)
        print(f"learner.train: torch.gru wall {base[0]:6.1f} cpu {base[1]:6.1f} ms | SeqGRU (grad pass) "
              f"wall {new[0]:6.1f} cpu {new[1]:6.1f} ms | torch.gru again wall {again[0]:6.1f} cpu {again[1]:6.1f} ms")


if __name__ == "__main__":
    main()
