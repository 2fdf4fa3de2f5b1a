"""Scratch: per-step agent forward alternatives at batch 1 x 15 agents (µs, process CPU, median)."""
import statistics, time, torch, torch.nn as nn
torch.set_num_threads(1)
from decomarl.modules.agents.rnn_agent import RNNAgent
from decomarl.modules.grouping import AgentGroups
ag = RNNAgent(6, 2, AgentGroups("shared", 15, "agent_groups"), 64)
x = torch.rand(1, 15, 6); h = torch.zeros(1, 15, 64)
def us(f, n=2000, reps=5):
    f(); r = []
    for _ in range(reps):
        t = time.process_time()
        for _ in range(n): f()
        r.append((time.process_time() - t) / n)
    return 1e6 * statistics.median(r)
rnn = ag.rnn
W1, b1 = ag.fc1.weight[0].t().contiguous(), ag.fc1.bias[0]
Wih, Whh = rnn.ih.weight[0].t().contiguous(), rnn.hh.weight[0].t().contiguous()
bih, bhh = rnn.ih.bias[0], rnn.hh.bias[0]
W2, b2 = ag.fc2.weight[0].t().contiguous(), ag.fc2.bias[0]
F = torch.nn.functional
def cached(x, h):
    y = F.relu(F.linear(x.view(-1, 6), W1, b1))
    hn = torch.gru_cell(y, h.view(-1, 64), Wih, Whh, bih, bhh)
    return F.linear(hn, W2, b2).view(1, 15, 2), hn.view(1, 15, 64)
cell = nn.GRUCell(64, 64)
with torch.no_grad():
    print("current agent.forward               %6.1f us" % us(lambda: ag(x, h)))
    print("cached contiguous weights, F.linear  %6.1f us" % us(lambda: cached(x, h)))
    with torch.inference_mode():
        print("current agent.forward, inference_mode %5.1f us" % us(lambda: ag(x, h)))
    y = torch.rand(15, 64); hh = torch.zeros(15, 64)
    print("torch.gru_cell current args (.t() views) %5.1f us" % us(lambda: torch.gru_cell(y, hh, rnn.ih.weight[0].t(), rnn.hh.weight[0].t(), bih, bhh)))
    print("torch.gru_cell contiguous weights    %6.1f us" % us(lambda: torch.gru_cell(y, hh, Wih, Whh, bih, bhh)))
    print("nn.GRUCell module                    %6.1f us" % us(lambda: cell(y, hh)))
