"""A key the user sets that the chosen components will not read is a one-line error (not a silent
record in config.json); each component's ``reads_keys`` declaration matches what it reads: every
read of a real run's config is recorded and held to the declaration of the component that made it,
and every key a repo alg x env config sets is read by one of its components."""
from __future__ import annotations

import os
import sys
from collections import defaultdict
from typing import Any, Callable

import pytest

from conftest import QUIET, make_cfg, train_in_process

from decomarl.config import loader
from decomarl.config.loader import ConfigError
from decomarl.config.view import record_reads
from decomarl.config.key_readers import CHOICE_KEYS, RUN_KEYS, chosen_components, declared_keys, is_read
from decomarl.main import prepare
from decomarl.registry import agents, buffers, controllers, critics, envs, learners, load_components, mixers, runners

QMIX = ["--config=qmix", "--env-config=pistonball", "with", "env_args.n_pistons=3"]
JAD3 = ["--config=jad3", "--env-config=pistonball_continuous", "with", "env_args.n_pistons=3"]


@pytest.mark.parametrize("argv, update, message", [
    (QMIX, "batch_size_run=2", "batch_size_run: not read by this run's components (env 'pistonball', runner "
                               "'episode', controller 'discrete', learner 'q_learner', agent 'rnn', mixer 'qmix', "
                               "buffer 'episode'); read by runners parallel; leave it unset"),
    (JAD3, "lr=0.01", "lr: not read by this run's components (env 'pistonball', runner 'parallel', controller "
                      "'continuous', learner 'jad3', agent 'mlp_actor', mixer 'qmix', critic 'agent', buffer "
                      "'transition'); read by learners dqn, maddpg_discrete, q_learner; leave it unset"),
    (["--config=iql", "--env-config=pistonball", "with"], "mixer_args.mixing_embed_dim=64",
     "mixer_args.mixing_embed_dim: not read by this run's components"),
    (QMIX, "env_step_timeout=5", "env_step_timeout: not read by this run's components"),  # the env workers' limit
])
def test_a_key_the_components_do_not_read_is_refused(argv, update, message, tmp_path):
    with pytest.raises(ConfigError) as e:
        prepare([*argv, update, f"local_results_path={tmp_path}"])
    assert str(e.value).startswith(message), str(e.value)
    assert "\n" not in str(e.value)
    assert not os.listdir(tmp_path)


@pytest.mark.parametrize("argv, update", [(QMIX, "lr=0.01"), (QMIX, "batch_size_run=1"), (JAD3, "actor_lr=0.01"),
                                          (JAD3, "batch_size_run=2"), (QMIX, "mixer_args.mixing_embed_dim=16"),
                                          (["--config=maddpg_discrete", "--env-config=pistonball", "with",
                                            "env_args.n_pistons=3"], "critic_lr=0.01")])
def test_a_key_the_components_read_is_accepted(argv, update, tmp_path):
    cfg = prepare([*argv, update, f"local_results_path={tmp_path}"])[4]
    key, value = update.split("=")
    top, _, sub = key.partition(".")
    assert str(cfg[top][sub] if sub else cfg[key]) == value


def test_a_key_of_a_users_own_yaml_that_nothing_reads_is_refused(tmp_path):
    own = tmp_path / "my_qmix.yaml"
    own.write_text("extends: qmix\nenv_step_timeout: 5.0\n")
    with pytest.raises(ConfigError) as e:
        prepare([f"--config={own}", "--env-config=pistonball", "with", f"local_results_path={tmp_path / 'r'}"])
    assert str(e.value).startswith(f"{own}: env_step_timeout: not read by this run's components"), str(e.value)


def _default() -> dict[str, Any]:
    return loader.read_yaml(os.path.join(loader.CONFIG_DIR, "default.yaml"))


# the generic PettingZoo adapter's env config with a discrete env too (its default, Multiwalker, is continuous)
VARIANTS = {"pettingzoo": [{}, {"env_args.env": "pettingzoo.sisl.pursuit_v6"}]}
PAIRS = [(a, e, v) for a in loader.available("algs") for e in loader.available("envs") for v in VARIANTS.get(e, [{}])]


@pytest.mark.parametrize("alg, env, env_args", PAIRS, ids=[f"{a}-{e}{'-' + str(len(v)) if v else ''}"
                                                           for a, e, v in PAIRS])
def test_every_key_a_repo_config_sets_is_read(alg, env, env_args):
    """Each key the alg/env YAML layers set to other than default.yaml's value (a key default.yaml
    lacks counts as null there) is read by one of the run's components or the loop."""
    from decomarl.config.validate import check_components_fit
    load_components()
    cfg = loader.build_config(alg, env, env_args)
    try:
        check_components_fit(cfg, alg)
    except ConfigError:
        pytest.skip("a pairing the config check refuses")
    default = _default()
    unread = [k for k, v in cfg.items() if v != default.get(k) and not is_read(cfg, k)]
    assert not unread, f"--config={alg} --env-config={env} sets keys no chosen component reads: {unread}"


# --- the declarations against the reads of real runs ---------------------------------------------

KINDS = {reg.kind: reg for reg in (envs, runners, controllers, learners, buffers, agents, mixers, critics)}
# the config keys naming the parts a component (or the loop: the config check, checkpoints) builds and may
# read the config for: a key that a part of that kind declares
BUILDS = {"learner": ("mixer", "critic"), "controller": ("agent", "actor"), "runner": ("env",), "loop": ("env",)}


def _registered() -> dict[type, str]:
    load_components()
    return {reg.get(n): reg.kind for reg in KINDS.values() for n in reg.names()}


def _owner(registered: dict[type, str]) -> tuple[str, type | None]:
    """The innermost component on the stack (a method's ``self`` or ``cls``): (its kind, its class)."""
    f = sys._getframe(2)
    while f is not None:
        code = f.f_code
        first = code.co_varnames[0] if code.co_argcount else ""
        if first in ("self", "cls"):
            obj = f.f_locals.get(first)
            cls = obj if isinstance(obj, type) else type(obj)
            for base in getattr(cls, "__mro__", ()):
                if base in registered:
                    return registered[base], cls
        f = f.f_back
    return "loop", None


def undeclared_reads(action: Callable[[], None]) -> list[str]:
    """``action()`` under a read recorder: each read of a component's config key that neither it,
    a part of the kinds it builds (mixers, critics, agents, envs) nor ``RUN_KEYS`` declare."""
    registered = _registered()
    reads: dict[tuple[str, Any], set[str]] = defaultdict(set)
    with record_reads(lambda key: reads[_owner(registered)].add(key)):
        action()
    bad = []
    for (kind, cls), keys in reads.items():
        allowed = set(RUN_KEYS) | (declared_keys(cls) if cls else set())
        for key in BUILDS.get(kind, ()):  # e.g. a learner reads mixer_args for whichever mixer it builds
            registry = CHOICE_KEYS[key]
            allowed |= set().union(*(declared_keys(registry.get(n)) for n in registry.names()))
        bad += [f"{kind} {getattr(cls, '__name__', '')} reads {k}" for k in sorted(keys - allowed)]
    return bad


SMALL = {"env_args.n_pistons": 3, "env_args.max_cycles": 10}
SHORT = {"t_max": 40, "batch_size": 4, "buffer_size": 100, "test_nepisode": 1, "test_interval": 20,
         "log_interval": 20, "save_model": False, "learning_starts": 0, "start_steps": 0, **QUIET}
RUNS = [(a, "pistonball", {}) for a in ("qmix", "vdn", "iql", "transf_qmix", "dqn", "maddpg_discrete")] + \
       [(a, "pistonball_continuous", {}) for a in ("facmac", "jad3", "maddpg", "td3", "iql_continuous")] + \
       [("jad3", "pistonball_continuous", {"batch_size_run": 2}), ("qmix", "pistonball", {"td_lambda": 0.5})]


@pytest.mark.parametrize("alg, env, extra", RUNS, ids=[f"{a}-{e}-{len(x)}" for a, e, x in RUNS])
def test_each_component_declares_the_keys_it_reads(alg, env, extra):
    """The config check and a short real run (construction, collection, updates, tests) with every
    read of the config recorded: each is declared by the component that made it."""
    from decomarl.config.validate import validate
    schema = loader.schema(alg, env)
    overrides = {k: v for k, v in {**SHORT, **SMALL, **extra}.items() if schema.known(k)}
    plain = loader.build_config(alg, env, {**overrides, "seed": 0})
    cfg = make_cfg(alg, env, overrides)

    def run() -> None:
        validate(plain, alg_name=alg)
        result, _ = train_in_process(cfg)
        assert result["t_env"] >= 40

    assert undeclared_reads(run) == []


def test_an_undeclared_read_is_caught():
    """A learner that reads a key it does not declare (here the controller's ``hidden_dim``) fails
    the check above."""
    from decomarl.learners.q_learner import QLearner

    class Sloppy(QLearner):
        def __init__(self, mac: Any, info: Any, cfg: Any) -> None:
            super().__init__(mac, info, cfg)
            self.width = cfg.hidden_dim

    cfg = make_cfg("qmix", "pistonball", {**SMALL, **QUIET})

    def build() -> None:
        runner = runners.get(cfg.runner)(cfg)
        mac = controllers.get(cfg.mac)(runner.info, cfg)
        Sloppy(mac, runner.info, cfg)
        runner.close()

    assert undeclared_reads(build) == ["learner Sloppy reads hidden_dim"]
    assert "hidden_dim" in declared_keys(controllers.get("discrete"))
    assert chosen_components(cfg)["learner 'q_learner'"] is learners.get("q_learner")
