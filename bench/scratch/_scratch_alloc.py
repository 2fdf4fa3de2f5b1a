"""Scratch: is the slow big mm / elementwise op an allocation (page-fault) cost?"""
import time, torch
torch.set_num_threads(1)
X = torch.randn(37800, 64); W = torch.randn(64, 192); G = torch.randn(37800, 192)
out = torch.empty(37800, 192)
def t(f, n=10):
    f(); s = time.perf_counter()
    for _ in range(n): f()
    return 1e3 * (time.perf_counter() - s) / n
print("X@W fresh out     %.1f ms" % t(lambda: X @ W))
print("X@W out=          %.1f ms" % t(lambda: torch.mm(X, W, out=out)))
print("G@W.T fresh       %.1f ms" % t(lambda: G @ W.t()))
print("X.T@G             %.1f ms" % t(lambda: X.t() @ G))
print("relu fresh 37800x192 %.1f ms" % t(lambda: torch.relu(G)))
print("relu_ inplace        %.1f ms" % t(lambda: G.clone().relu_()))
print("empty+fill 29MB      %.1f ms" % t(lambda: torch.empty(37800, 192).fill_(1)))
out2 = torch.empty(37800, 192)
print("fill_ existing 29MB  %.1f ms" % t(lambda: out2.fill_(1)))
