"""``learning_starts``: no update before that many env steps, then the usual schedule."""
from __future__ import annotations

import pytest

from conftest import make_cfg, train_in_process


@pytest.mark.parametrize("alg, env", [("qmix", "pistonball"), ("jad3", "pistonball_continuous")])
def test_no_update_before_learning_starts(alg, env, monkeypatch):
    import decomarl.training.trainer as run_module

    seen = []
    real = run_module.learners.get

    def recording(name):
        cls = real(name)

        class Recording(cls):
            def train(self, batch, t_env):
                seen.append(t_env)
                return super().train(batch, t_env)
        return Recording

    monkeypatch.setattr(run_module.learners, "get", recording)
    cfg = make_cfg(alg, env, {"env_args.n_pistons": 3, "batch_size": 4, "test_nepisode": 1, "t_max": 900,
                              "learning_starts": 400, "test_interval": 1000, "log_interval": 1000, "use_tqdm": False,
                              "save_model": False})
    train_in_process(cfg)
    assert seen and min(seen) >= 400
