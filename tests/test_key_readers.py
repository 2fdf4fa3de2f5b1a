"""A key given on the command line that the chosen components will not read is a one-line error
(not a silent record in config.json); the declarations match what the components read."""
from __future__ import annotations

import pytest

from decomarl.config.loader import ConfigError
from decomarl.config.key_readers import READERS
from decomarl.main import prepare

QMIX = ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=3"]
JAD3 = ["--config=jad3", "--env-config=pistonball_continuous", "with", "env_args.n_pistons=3"]


@pytest.mark.parametrize("argv, update, message", [
    (QMIX, "batch_size_run=2", "batch_size_run: runner 'episode' does not read it (the episode runner steps one "
                               "env; runner=parallel collects from batch_size_run envs; read by runners parallel); "
                               "leave it unset"),
    (JAD3, "lr=0.01", "lr: learner 'jad3' does not read it (actor-critic learners read actor_lr and critic_lr; "
                      "read by learners dqn, maddpg_discrete, q_learner); leave it unset"),
])
def test_a_key_the_components_do_not_read_is_refused(argv, update, message, tmp_path):
    with pytest.raises(ConfigError) as e:
        prepare([*argv, update, f"local_results_path={tmp_path}"])
    assert str(e.value).startswith(message), str(e.value)


@pytest.mark.parametrize("argv, update", [(QMIX, "lr=0.01"), (QMIX, "batch_size_run=1"), (JAD3, "actor_lr=0.01"),
                                          (JAD3, "batch_size_run=2"), (["--config=maddpg_discrete",
                                           "--env-config=pistonball", "with", "env_args.n_pistons=3"], "critic_lr=0.01")])
def test_a_key_the_components_read_is_accepted(argv, update, tmp_path):
    cfg = prepare([*argv, update, f"local_results_path={tmp_path}"])[4]
    key, value = update.split("=")
    assert str(cfg[key]) == value


def test_the_declared_readers_read_the_key():
    """Each declared reader's source reads ``cfg.<key>`` (itself or a base class): a declaration
    that drifts from the code fails here."""
    import inspect
    from decomarl.registry import learners, runners
    for key, (kind, names, _) in READERS.items():
        registry = {"learner": learners, "runner": runners}[kind]
        for name in names:
            src = "".join(inspect.getsource(c) for c in inspect.getmro(registry.get(name)) if c is not object)
            assert f"cfg.{key}" in src or f'cfg["{key}"]' in src, (key, name)
