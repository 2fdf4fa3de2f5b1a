"""Every method x runner x env config: it trains a few steps, or the config check refuses it in one
line before anything is built (``contracts.check_fit`` and ``validate``). Nothing in between: no
traceback from inside a run."""
from __future__ import annotations

import time
from typing import Any

import pytest

from conftest import QUIET, train_in_process

from decomarl.config import loader
from decomarl.config.view import FrozenConfig
from decomarl.errors import ConfigError

ALGS, ENVS, RUNNERS = loader.available("algs"), loader.available("envs"), ("episode", "parallel")

# Small and short: every env with at most a few agents and 10-step episodes, 40 env steps in all.
SMALL_ENV = {
    "pistonball": {"env_args.n_pistons": 4, "env_args.max_cycles": 10},
    "pistonball_continuous": {"env_args.n_pistons": 4, "env_args.max_cycles": 10},
    "pettingzoo": {"env_args.episode_limit": 10},
}
for _mujoco in ("ant", "ant_direction", "gym_split", "swimmer", "swimmer_10x2"):
    SMALL_ENV[_mujoco] = {"env_args.max_episode_steps": 10}
SHORT = {"t_max": 40, "batch_size": 4, "buffer_size": 100, "batch_size_run": 1, "test_nepisode": 1,
         "test_interval": 20, "log_interval": 20, "save_model": False, "learning_starts": 0, "start_steps": 0,
         "updates_per_round": 0, "update_schedule": "round", "compile": False, "obs_history": 0, **QUIET}


def cell_config(alg: str, env: str, runner: str, results: str) -> dict[str, Any]:
    """The merged config of one cell (the overrides its alg x env declares), or a ``ConfigError``."""
    schema = loader.schema(alg, env)
    overrides = {k: v for k, v in {**SHORT, **SMALL_ENV[env]}.items() if schema.known(k)}
    return loader.build_config(alg, env, {**overrides, "runner": runner, "seed": 0, "local_results_path": results})


def run_cell(alg: str, env: str, runner: str, results: str) -> tuple[str, str]:
    """("trains", the loss keys logged) or ("refuses", the one-line message)."""
    from decomarl.registry import load_components
    from decomarl.config.validate import validate
    load_components()
    try:
        cfg = cell_config(alg, env, runner, results)
        validate(cfg, alg_name=alg)
    except ConfigError as e:
        return "refuses", str(e)
    result, logger = train_in_process(FrozenConfig(cfg))
    assert result["t_env"] >= 40, (alg, env, runner, result)
    losses = sorted(k for k in logger.recent if k.endswith("loss"))
    return "trains", ",".join(losses)


CELLS = [(a, e, r) for a in ALGS for e in ENVS for r in RUNNERS]


@pytest.mark.slow
@pytest.mark.parametrize("alg, env, runner", CELLS, ids=[f"{a}-{e}-{r}" for a, e, r in CELLS])
def test_cell_trains_or_refuses_in_one_line(alg, env, runner, tmp_path):
    if env == "pettingzoo":
        pytest.importorskip("pettingzoo.sisl")
    outcome, detail = run_cell(alg, env, runner, str(tmp_path))
    if outcome == "refuses":
        assert detail and "\n" not in detail, detail
    else:
        assert detail, f"{alg} x {env} x {runner}: ran without an update (no loss logged)"


@pytest.mark.parametrize("alg, env, runner, needle", [
    # the discrete methods on the transition runner (once an AttributeError deep in the runner)
    *[(a, "pistonball", "parallel", "runner: 'parallel' collects transitions") for a in
      ("qmix", "vdn", "iql", "transf_qmix", "maddpg_discrete")],
    ("jad3", "swimmer", "episode", "set runner=parallel"),
    ("dqn", "pistonball", "episode", "set runner=parallel"),
    ("qmix", "swimmer", "episode", "needs discrete actions"),
])
def test_misfits_are_refused_before_anything_is_built(alg, env, runner, needle, tmp_path):
    outcome, detail = run_cell(alg, env, runner, str(tmp_path))
    assert outcome == "refuses" and needle in detail and "\n" not in detail, detail


@pytest.mark.parametrize("alg, env, overrides, needle", [
    ("qmix", "pistonball", {"mac": "gumbel"},
     "mac: controller 'gumbel' gives agent_logits output; learner 'q_learner' trains"),
    ("qmix", "pistonball", {"mac": "dqn"}, "mac: controller 'dqn' gives joint_q output"),
    ("maddpg", "pistonball_continuous", {"mixer": "qmix"}, "mixer: learner 'maddpg' takes no mixer"),
    ("dqn", "pistonball", {"single_agent_view": False}, "single_agent_view: learner 'dqn' needs single_agent_view: True"),
])
def test_declared_needs_are_checked(alg, env, overrides, needle):
    """The fit comes from the components' declarations (``contracts``), not from their names."""
    from decomarl.config.validate import check_components_fit
    cfg = loader.build_config(alg, env, overrides)
    from decomarl.registry import load_components
    load_components()
    with pytest.raises(ConfigError, match=needle):
        check_components_fit(cfg, alg)


def test_a_plugin_learner_declaring_a_mixer_need_is_held_to_it():
    from decomarl.contracts import check_fit
    from decomarl.registry import buffers, controllers, load_components, runners
    from decomarl.learners.q_learner import QLearner
    load_components()

    class MixedOnly(QLearner):
        needs_mixer = "required"

    cfg = loader.build_config("iql", "pistonball", {})
    assert not cfg["mixer"]
    with pytest.raises(ValueError, match="mixer: learner 'q_learner' needs a mixer"):
        check_fit(cfg, "discrete", MixedOnly, controllers.get("discrete"), runners.get("episode"),
                  buffers.get("episode"), {"episode": runners.get("episode")})
    check_fit(loader.build_config("qmix", "pistonball", {}), "discrete", MixedOnly, controllers.get("discrete"),
              runners.get("episode"), buffers.get("episode"), {"episode": runners.get("episode")})


def test_every_registered_component_meets_its_protocol():
    """Each built-in runner, buffer, controller, learner and env adapter has its protocol's methods
    and declarations."""
    from decomarl import contracts
    from decomarl.registry import buffers, controllers, envs, learners, load_components, runners
    load_components()
    for registry, protocol, facts in ((runners, contracts.Runner, ("collects",)),
                                      (buffers, contracts.Buffer, ("stores",)),
                                      (controllers, contracts.Controller, ("action_type", "output")),
                                      (learners, contracts.Learner, ("action_type", "buffer", "controller_output",
                                                                     "needs_mixer", "single_agent")),
                                      (envs, contracts.EnvAdapter, ())):
        methods = [m for m in dir(protocol) if not m.startswith("_") and callable(getattr(protocol, m, None))]
        for name in registry.names():
            cls = registry.get(name)
            missing = [m for m in (*methods, *facts) if not hasattr(cls, m)]
            assert not missing, f"{registry.kind} '{name}' lacks {missing}"


if __name__ == "__main__":  # the matrix as a table: python tests/test_component_matrix.py
    import sys
    import tempfile
    import traceback
    counts: dict[str, int] = {}
    for a, e, r in CELLS:
        t0 = time.time()
        try:
            with tempfile.TemporaryDirectory() as d:
                outcome, detail = run_cell(a, e, r, d)
        except Exception as ex:  # noqa: BLE001 - the table reports a crash as one
            outcome, detail = "CRASHES", f"{type(ex).__name__}: {ex}".splitlines()[0]
            traceback.print_exc(file=sys.stderr)
        counts[outcome] = counts.get(outcome, 0) + 1
        print(f"{a:16s} {e:22s} {r:9s} {outcome:8s} {time.time() - t0:5.1f}s  {detail[:150]}", flush=True)
    print(counts)
