"""A run killed with SIGKILL right after a checkpoint and resumed from it is bit-identical to the
uninterrupted run: every logged metric (but the wall-clock rates) and every saved tensor.

Per method: an uninterrupted run U and a run K started together; K is killed as soon as its
first checkpoint exists; R resumes from that checkpoint. K's metrics up to the checkpoint plus R's
after it must equal U's. JAD3 runs two env worker processes, so the workers' env generators are
restored too.
"""
from __future__ import annotations

import json
import os
import shutil
import time

import pytest
import torch

from conftest import read_metrics, read_run, run_main, sacred_run_dirs, start_main

RATES = {"env_steps_per_s", "updates_per_s"}  # wall-clock numbers, never equal
CASES = {
    "qmix": ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=4", "batch_size=4",
             "t_max=1600", "test_nepisode=3", "test_interval=300", "log_interval=200", "save_model_interval=500",
             "epsilon_anneal_time=1000", "target_update_interval=10"],
    "jad3": ["--config=jad3", "--env-config=pistonball_continuous", "with", "env_args.n_pistons=3", "batch_size=16",
             "t_max=1600", "test_nepisode=3", "test_interval=300", "log_interval=200", "save_model_interval=500",
             "batch_size_run=2", "policy_delay=2", "start_steps=100", "compile=False"],
}
COMMON = ["use_tqdm=False", "use_tensorboard=False", "seed=3"]


def _tensors(d, prefix=""):
    out = {}
    for k, v in (d.items() if isinstance(d, dict) else enumerate(d)):
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, torch.Tensor):
            out[key] = v
        elif isinstance(v, (dict, list, tuple)):
            out.update(_tensors(v, key))
    return out


def _final_checkpoint(run_dir: str) -> dict:
    models = os.path.join(run_dir, "models")
    t = max(int(d) for d in os.listdir(models))
    return torch.load(os.path.join(models, str(t), "checkpoint.pt"), weights_only=True)


@pytest.fixture(scope="module", params=list(CASES))
def killed_and_resumed(request, tmp_path_factory):
    name, args = request.param, CASES[request.param]
    root = tmp_path_factory.mktemp(name)
    u = start_main([*args, *COMMON, f"local_results_path={root / 'u'}"], cwd=str(root))
    k = start_main([*args, *COMMON, f"local_results_path={root / 'k'}"], cwd=str(root))
    t0 = time.time()
    ckpt = None
    while ckpt is None:
        assert k.poll() is None, k.communicate()[1][-3000:]
        assert time.time() - t0 < 300, "no checkpoint within 300 s"
        for run in sacred_run_dirs(str(root / "k")):
            models = os.path.join(run, "models")
            if os.path.isdir(models) and any(os.path.isfile(os.path.join(models, d, "checkpoint.pt"))
                                             for d in os.listdir(models)):
                ckpt = (run, min(int(d) for d in os.listdir(models)))
        time.sleep(0.02)
    k.kill()  # SIGKILL: no handler runs
    k.communicate()
    _, u_err = u.communicate(timeout=600)
    assert u.returncode == 0, u_err[-3000:]
    k_run, step = ckpt
    r = run_main([*args, *COMMON, f"local_results_path={root / 'r'}", f"checkpoint_path={k_run}",
                  f"load_step={step}"], cwd=str(root))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "not bit-exactly" not in r.stderr
    (u_run,), (r_run,) = sacred_run_dirs(str(root / "u")), sacred_run_dirs(str(root / "r"))
    # the same kill, resumed in place: a copy of K's run dir continued with resume=<dir> alone
    # (no seed, no settings: the run's own config.json supplies them)
    i_run = str(root / "i" / os.path.relpath(k_run, str(root / "k")))
    shutil.copytree(k_run, i_run)
    i = run_main([*args[:3], "use_tqdm=False", f"local_results_path={root / 'i'}", f"resume={i_run}"],
                 cwd=str(root))
    assert i.returncode == 0, i.stderr[-3000:]
    assert sacred_run_dirs(str(root / "i")) == [i_run]  # no second run record
    return {"u": u_run, "k": k_run, "r": r_run, "i": i_run, "step": step}


@pytest.mark.slow
def test_metrics_equal_the_uninterrupted_run(killed_and_resumed):
    d = killed_and_resumed
    u, k, r, step = read_metrics(d["u"]), read_metrics(d["k"]), read_metrics(d["r"]), d["step"]
    compared = 0
    for key in u:
        if key in RATES:
            continue
        want = list(zip(u[key]["steps"], u[key]["values"]))
        got = [(s, v) for s, v in zip(k.get(key, {}).get("steps", []), k.get(key, {}).get("values", [])) if s <= step]
        got += list(zip(r.get(key, {}).get("steps", []), r.get(key, {}).get("values", [])))
        assert got == want, key  # exactly, not approximately
        compared += len(want)
    assert {"test_return_mean", "return_mean"} <= set(u) and compared > 50
    assert any(s > step for s in r["test_return_mean"]["steps"])  # the resumed run really trained on


@pytest.mark.slow
def test_resume_in_place_continues_the_same_run_record(killed_and_resumed):
    """resume=<run dir>: one run record whose metrics equal the uninterrupted run's (points the
    killed run logged after its checkpoint are replaced), status COMPLETED, the resume listed."""
    d = killed_and_resumed
    u, i = read_metrics(d["u"]), read_metrics(d["i"])
    assert set(u) == set(i)
    for key in set(u) - RATES:
        assert list(zip(i[key]["steps"], i[key]["values"])) == list(zip(u[key]["steps"], u[key]["values"])), key
    run, killed = read_run(d["i"]), read_run(d["k"])
    assert run["status"] == "COMPLETED" and run["start_time"] == killed["start_time"]
    assert [r["after_status"] for r in run["resumes"]] == ["RUNNING"]  # SIGKILL left RUNNING behind
    with open(os.path.join(d["i"], "cout.txt")) as f:
        cout = f.read()
    assert cout.count("run directory:") == 2 and "(resumed)" in cout
    with open(os.path.join(d["i"], "config.json")) as f:
        assert json.load(f)["seed"] == 3  # the run's own seed, not one Sacred drew for the resume


@pytest.mark.slow
def test_weights_equal_the_uninterrupted_run(killed_and_resumed):
    u = _tensors(_final_checkpoint(killed_and_resumed["u"])["learner"])
    r = _tensors(_final_checkpoint(killed_and_resumed["r"])["learner"])
    assert u.keys() == r.keys() and len(u) > 10
    for key in u:
        assert torch.equal(u[key], r[key]), key


@pytest.mark.slow
def test_checkpoint_holds_buffer_and_generators(killed_and_resumed):
    d = killed_and_resumed
    ckpt = torch.load(os.path.join(d["k"], "models", str(d["step"]), "checkpoint.pt"), weights_only=True)
    assert ckpt["buffer"]["size"] > 0 and ckpt["rng"]["torch"].dtype == torch.uint8
    assert ckpt["generators"] and all(s is not None for s in ckpt["runner"]["env_rng"])
    json.dumps(ckpt["runner"]["env_rng"])  # plain data


def test_resume_refuses_a_changed_setting_and_names_new_keys(tmp_path):
    """A resumed run keeps its config: a key the command line changes (other than where and how
    it is recorded) is a one-line error naming it; keys its config.json lacks are listed."""
    from decomarl.config.loader import ConfigError, build_config
    from decomarl.config.resume import resumed_config
    saved = build_config("qmix", "pistonball", {"env_args.n_pistons": 4, "seed": 5})
    del saved["target_unroll_from"]  # as a run from before that key existed
    saved["device"] = "cuda"  # trained on a GPU
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(saved))
    cfg, added = resumed_config("qmix", "pistonball", str(run), {"resume": str(run), "t_max": 500, "seed": 5})
    assert (cfg["seed"], cfg["env_args"]["n_pistons"], cfg["t_max"], added) == (5, 4, 500, ["target_unroll_from"])
    cfg, added = resumed_config("qmix", "pistonball", str(run), {"resume": str(run), "target_unroll_from": 0})
    assert (cfg["target_unroll_from"], added) == (0, [])  # a key added since may be set to the old behaviour
    cfg, _ = resumed_config("qmix", "pistonball", str(run), {"resume": str(run), "device": "cpu"})
    assert cfg["device"] == "cpu"  # a GPU run continues on a CPU
    for bad in ({"seed": 6}, {"lr": 0.5}, {"env_args.n_pistons": 5}):
        with pytest.raises(ConfigError, match=f"{next(iter(bad))}=.* differs from the run's own") as e:
            resumed_config("qmix", "pistonball", str(run), {"resume": str(run), **bad})
        assert "\n" not in str(e.value)


@pytest.mark.parametrize("anneal", [0, 20000])
def test_a_new_t_max_on_resume_keeps_the_sigma_decay_of_the_run(anneal, tmp_path):
    """``sigma_anneal_time: 0`` decays σ over t_max: a run resumed with another t_max (longer or
    shorter) goes on decaying over its own, so its σ at every step is the uninterrupted run's."""
    from decomarl.config.loader import build_config
    from decomarl.config.view import FrozenConfig
    from decomarl.config.resume import resumed_config
    from decomarl.utils.schedules import sigma_schedule
    saved = build_config("jad3", "pistonball_continuous", {"seed": 3, "t_max": 100000, "sigma_anneal_time": anneal})
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(saved))
    before = sigma_schedule(0.2, 0.05, FrozenConfig(saved))
    for t_max in (30000, 200000):
        cfg, _ = resumed_config("jad3", "pistonball_continuous", str(run), {"resume": str(run), "t_max": t_max})
        after = sigma_schedule(0.2, 0.05, FrozenConfig(cfg))
        assert cfg["t_max"] == t_max and cfg["sigma_anneal_time"] == (anneal or 100000)
        assert [after(t) for t in range(0, 200001, 5000)] == [before(t) for t in range(0, 200001, 5000)]
