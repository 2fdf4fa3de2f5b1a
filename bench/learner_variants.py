"""Alternatives for the QMIX learner update (batch 20 x 125 steps x 15 agents, hidden 64).

Each variant is timed as median wall ms and median *process CPU* ms over --reps calls (CPU time is
far less disturbed by other jobs on a loaded machine when torch uses 1 thread; with 2 threads CPU
time counts both threads, so compare wall there).

    python bench/learner_variants.py --reps 7 [--only update,parts,gru,bf16,compile,threads]
"""
from __future__ import annotations

import argparse
import copy
import os
import statistics
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import full_length_batch, make_experiment  # noqa: E402

REPS = 7


def timeit(fn, reps=None, warm=2):
    reps = reps or REPS
    for _ in range(warm):
        fn()
    walls, cpus = [], []
    for _ in range(reps):
        w, c = time.perf_counter(), time.process_time()
        fn()
        cpus.append(time.process_time() - c)
        walls.append(time.perf_counter() - w)
    return 1e3 * statistics.median(walls), 1e3 * statistics.median(cpus)


def show(name, wc, base=None):
    s = f"  {name:58s} wall {wc[0]:7.1f} ms   cpu {wc[1]:7.1f} ms"
    if base:
        s += f"   (cpu x{base[1] / wc[1]:.2f})"
    print(s, flush=True)


# ---- GRU sequence implementations: x (B, T, N, H_in) -> hs (B, T, N, H) ----------------------
def gru_functional(rnn, x, h0):  # what src/modules/grouped.py does now
    return rnn.sequence(x, h0)


def gru_time_major(rnn, x, h0):
    """torch.gru on (T, B*N, F): one copy in, one view out (batch_first=False)."""
    B, T, N, F_ = x.shape
    xs = x.permute(1, 0, 2, 3).reshape(T, B * N, F_)
    params = [rnn.ih.weight[0].t(), rnn.hh.weight[0].t(), rnn.ih.bias[0], rnn.hh.bias[0]]
    out, _ = torch.gru(xs, h0.reshape(1, B * N, -1), params, True, 1, 0.0, rnn.training, False, False)
    return out.view(T, B, N, -1).transpose(0, 1)


def make_module_gru(rnn):
    m = nn.GRU(rnn.ih.in_features, rnn.hidden_size, batch_first=True)
    with torch.no_grad():
        m.weight_ih_l0.copy_(rnn.ih.weight[0].t()); m.weight_hh_l0.copy_(rnn.hh.weight[0].t())
        m.bias_ih_l0.copy_(rnn.ih.bias[0]); m.bias_hh_l0.copy_(rnn.hh.bias[0])
    return m


def gru_module(m, x, h0):
    B, T, N, F_ = x.shape
    out, _ = m(x.transpose(1, 2).reshape(B * N, T, F_), h0.reshape(1, B * N, -1))
    return out.reshape(B, N, T, -1).transpose(1, 2)


def gru_python_loop(rnn, x, h0):
    """Input projection once, then torch.gru_cell-free manual loop (as the grouped path)."""
    B, T, N, _ = x.shape
    gi = F.linear(x, rnn.ih.weight[0].t(), rnn.ih.bias[0])
    Whh, bhh = rnn.hh.weight[0], rnn.hh.bias[0]
    h, outs = h0, []
    for t in range(T):
        gh = torch.addmm(bhh, h.reshape(-1, h.shape[-1]), Whh).view(B, N, -1)
        gi_r, gi_z, gi_n = gi[:, t].chunk(3, -1)
        gh_r, gh_z, gh_n = gh.chunk(3, -1)
        r = torch.sigmoid(gi_r + gh_r); z = torch.sigmoid(gi_z + gh_z)
        h = torch.lerp(torch.tanh(gi_n + r * gh_n), h, z)
        outs.append(h)
    return torch.stack(outs, 1)


def main() -> None:
    global REPS
    p = argparse.ArgumentParser()
    p.add_argument("--reps", type=int, default=7)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--only", default="", help="comma list of sections: gru,update,threads,parts,bf16,compile")
    args = p.parse_args()
    REPS = args.reps
    only = set(filter(None, args.only.split(",")))
    want = lambda s: not only or s in only  # noqa: E731
    exp = make_experiment(args.threads)
    L, mac = exp.learner, exp.mac
    batch = full_length_batch(exp)
    B, T1, N, _ = batch.obs.shape
    print(f"batch {B} x T+1={T1} x {N} agents, hidden {mac.agent.hidden_dim}, threads {torch.get_num_threads()}, "
          f"reps {REPS}; load avg {os.getloadavg()[0]:.2f}")
    snapshot = copy.deepcopy(L.state_dict())

    def update():
        L.train(batch, 0)

    base = None
    if want("update"):
        print("full learner update (learner.train):")
        base = timeit(update); show("baseline learner.train", base)

    if want("parts"):
        print("parts (no grad unless noted):")
        ag, rnn = mac.agent, mac.agent.rnn
        with torch.no_grad():
            prev = torch.cat([torch.zeros_like(batch.actions[:, :1]), batch.actions], dim=1)
            show("build_inputs (+ in-place zero of t=0 last action)", timeit(lambda: mac.build_inputs(batch.obs, prev)))
            inp = mac.build_inputs(batch.obs, prev)
            show("fc1 + relu", timeit(lambda: F.relu(ag.fc1(inp))))
            x = F.relu(ag.fc1(inp))
            h0 = ag.init_hidden(B)
            show("GRU sequence (torch.gru)", timeit(lambda: rnn.sequence(x, h0)))
            hs = rnn.sequence(x, h0)
            show("fc2", timeit(lambda: ag.fc2(hs)))
            show("whole q_sequence, no grad (= target pass)", timeit(lambda: mac.q_sequence(batch)))
            with torch.inference_mode():
                show("whole target q_sequence, inference_mode + eval()",
                     timeit(lambda: (L.target_mac.eval(), L.target_mac.q_sequence(batch))))
            L.target_mac.train()
            q = mac.q_sequence(batch)
            cq = q[:, :-1].gather(-1, batch.actions.unsqueeze(-1)).squeeze(-1)
            show("mixer forward", timeit(lambda: L.mixer(cq, batch.state[:, :-1])))

        def fb():
            q = mac.q_sequence(batch)
            q.sum().backward()
        show("online q_sequence forward+backward (grad)", timeit(fb))

    if want("gru"):
        print("GRU sequence forward+backward alternatives (x (20,126,15,64) requires grad):")
        rnn = mac.agent.rnn
        x0 = torch.relu(torch.randn(B, T1, N, rnn.ih.in_features))
        h0 = torch.zeros(B, N, rnn.hidden_size)
        mod = make_module_gru(rnn)
        ref = gru_functional(rnn, x0, h0)
        variants = [("torch.gru functional, batch_first (current)", lambda x: gru_functional(rnn, x, h0)),
                    ("torch.gru functional, time-major", lambda x: gru_time_major(rnn, x, h0)),
                    ("nn.GRU module, batch_first", lambda x: gru_module(mod, x, h0)),
                    ("python loop, addmm + fused gates", lambda x: gru_python_loop(rnn, x, h0))]
        for name, f in variants:
            with torch.no_grad():
                err = (f(x0) - ref).abs().max().item()

            def fwd_bwd(f=f):
                x = x0.clone().requires_grad_(True)
                f(x).sum().backward()
            with torch.no_grad():
                fw = timeit(lambda f=f: f(x0))
            show(f"{name} [fwd nograd]", fw)
            show(f"{name} [fwd+bwd]  (max|diff| {err:.1e})", timeit(fwd_bwd))

    if want("bf16"):
        print("bf16 autocast (CPU has AMX-bf16):")

        def upd_bf16():
            with torch.autocast("cpu", dtype=torch.bfloat16):
                L.train(batch, 0)
        show("learner.train under autocast(cpu, bfloat16)", timeit(upd_bf16), base)

    if want("compile"):
        print("torch.compile on the mixer (first call compiles):")
        t0 = time.perf_counter()
        cm = torch.compile(L.mixer)
        q = mac.q_sequence(batch)
        cq = q[:, :-1].gather(-1, batch.actions.unsqueeze(-1)).squeeze(-1).detach().requires_grad_(True)
        cm(cq, batch.state[:, :-1]).sum().backward()
        print(f"  compile time {time.perf_counter() - t0:.1f} s")

        def eager():
            L.mixer(cq, batch.state[:, :-1]).sum().backward()

        def comp():
            cm(cq, batch.state[:, :-1]).sum().backward()
        e = timeit(eager); show("mixer fwd+bwd eager", e)
        show("mixer fwd+bwd torch.compile", timeit(comp), e)

    L.load_state_dict(snapshot)
    if want("threads"):
        print("threads (compare wall: CPU time counts both threads):")
        for n in (1, 2):
            torch.set_num_threads(n)
            show(f"learner.train, torch.set_num_threads({n})", timeit(update))
        torch.set_num_threads(args.threads)
    exp.close()


if __name__ == "__main__":
    main()
