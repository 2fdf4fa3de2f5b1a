"""Bad input: exit code 2, one line ``decomarl: error: ...`` naming the key/file, no run dir.

The first half runs ``src/main.py`` in a subprocess (cwd = an empty tmp dir, so a stray
``results/`` would show); the second half checks the same errors at ``build_config`` /
``validate`` level, which is much faster.
"""
from __future__ import annotations

import os

import pytest

from decomarl.config.loader import ConfigError, available, build_config
from decomarl.config.view import FrozenConfig

from conftest import make_cfg, start_main

GROUPS = "agent_groups"

# id -> (argv before "with", "with" updates, substrings the one-line message must contain)
CLI_CASES = {
    "unknown_key": (["--config=qmix", "--env-config=pistonball"], ["foo=1"], ["foo", "unknown config key"]),
    "unknown_nested_key": (["--config=qmix", "--env-config=pistonball"], ["env_args.bogus=1"],
                           ["env_args.bogus"]),
    "missing_config": (["--env-config=pistonball"], [], ["--config", "available", "qmix", "vdn", "iql"]),
    "unknown_config": (["--config=nosuchalg", "--env-config=pistonball"], [],
                       ["--config=nosuchalg", "available", "qmix", "vdn", "iql"]),
    "unknown_env_config": (["--config=qmix", "--env-config=nosuchenv"], [], ["--env-config=nosuchenv", "pistonball"]),
    "wrong_type_int": (["--config=qmix", "--env-config=pistonball"], ["t_max=abc"], ["t_max", "abc"]),
    "wrong_type_nested": (["--config=qmix", "--env-config=pistonball"], ["env_args.n_pistons=1.5"],
                          ["env_args.n_pistons", "1.5"]),
    "qmix_continuous": (["--config=qmix", "--env-config=pistonball"], ["env_args.continuous=True"],
                        ["qmix", "continuous", "discrete"]),
    "bad_groups": (["--config=qmix", "--env-config=pistonball"],
                   [f"{GROUPS}=[[0,1],[2]]", "env_args.n_pistons=5"], [GROUPS]),
    "missing_checkpoint": (["--config=qmix", "--env-config=pistonball"],
                           ["checkpoint_path=/nonexistent/run/dir"], ["checkpoint_path", "/nonexistent/run/dir"]),
}

# the same contract, checked in-process through decomarl.main.main (no interpreter start-up)
IN_PROCESS_CASES = {
    "missing_config_file": (["--config=does/not/exist.yaml", "--env-config=pistonball"], [],
                            ["does/not/exist.yaml", "no such file"]),
    "bad_groups_string": (["--config=vdn", "--env-config=pistonball"], [f"{GROUPS}=everyone"], [GROUPS, "everyone"]),
    "upstream_negative_dimension": (["--config=jad3", "--env-config=pettingzoo"], ["env_args.kwargs.n_walkers=-1"],
                                    ["env_args.kwargs: n_walkers=-1: env 'pettingzoo' could not be built",
                                     "negative dimensions are not allowed"]),
    "bad_groups_duplicate": (["--config=iql", "--env-config=pistonball"],
                             [f"{GROUPS}=[[0,1,2],[2,3,4]]", "env_args.n_pistons=5"], [GROUPS]),
    "nonpositive_t_max": (["--config=iql", "--env-config=pistonball"], ["t_max=0"], ["t_max"]),
    "unknown_learner": (["--config=qmix", "--env-config=pistonball"], ["learner=nope"], ["learner", "nope", "q_learner"]),
    "bad_env_value": (["--config=qmix", "--env-config=pistonball"], ["env_args.n_actions=4"], ["n_actions"]),
    "bad_plugin": (["--config=qmix", "--env-config=pistonball"], ["plugins=['no_such_plugin_mod']"],
                   ["plugins", "no_such_plugin_mod"]),
    "list_as_component_name": (["--config=qmix", "--env-config=pistonball"], ["mixer=[1]"], ["mixer"]),
    "no_key_value": (["--config=qmix", "--env-config=pistonball"], ["t_max"], ["t_max", "key=value"]),
    "wrong_type_bool": (["--config=qmix", "--env-config=pistonball"], ["env_args.continuous=3"],
                        ["env_args.continuous"]),
}
QMIX, JAD3 = ["--config=qmix", "--env-config=pistonball"], ["--config=jad3", "--env-config=pistonball_continuous"]
# values of the right type but out of the range their spec declares, and keys that constrain each other
RANGE_CASES = {
    "gamma_above_1": (QMIX, ["gamma=1.5"], ["gamma", "[0, 1]", "1.5"]),
    "gamma_negative": (QMIX, ["gamma=-0.1"], ["gamma", "[0, 1]"]),
    "target_tau_above_1": (JAD3, ["target_tau=1.5"], ["target_tau", "(0, 1]"]),
    "negative_sigma": (JAD3, ["sigma_start=-0.1"], ["sigma_start", "[0, inf)"]),
    "negative_target_sigma": (JAD3, ["target_sigma_finish=-1.0"], ["target_sigma_finish"]),
    "zero_lr": (QMIX, ["lr=0.0"], ["lr", "(0, inf)"]),
    "negative_actor_lr": (JAD3, ["actor_lr=-0.001"], ["actor_lr"]),
    "zero_hidden_dim": (QMIX, ["hidden_dim=0"], ["hidden_dim", "[1, inf)"]),
    "zero_policy_delay": (JAD3, ["policy_delay=0"], ["policy_delay", "[1, inf)"]),
    "zero_torch_threads": (QMIX, ["torch_threads=0"], ["torch_threads"]),
    "zero_max_cycles": (QMIX, ["env_args.max_cycles=0"], ["env_args.max_cycles"]),
    "one_piston": (QMIX, ["env_args.n_pistons=1"], ["env_args.n_pistons", "[2, inf)"]),
    "buffer_smaller_than_batch": (QMIX, ["buffer_size=10", "batch_size=20"], ["buffer_size", "batch_size"]),
    "negative_updates_per_round": (QMIX, ["updates_per_round=-1"], ["updates_per_round"]),
    "fractional_agent_index": (JAD3, ["env_args.n_pistons=3", "actor_groups=[[0.5],[1,2]]"], ["actor_groups"]),
    "huge_test_nepisode": (QMIX, ["test_nepisode=100000000"], ["test_nepisode", "[1, 1000]"]),
    "evaluate_without_checkpoint": (QMIX, ["evaluate=True"], ["evaluate", "checkpoint_path"]),
    "bad_choice": (JAD3, ["actor_update=both"], ["actor_update", "'individual'", "'joint'"]),
    "joint_without_mixer": (JAD3, ["actor_update=joint", "mixer=''"], ["actor_update", "mixer"]),
    "negative_seed": (QMIX, ["seed=-3"], ["seed"]),
    "seeds_empty": (QMIX, ["seeds=[]"], ["seeds", "non-empty"]),
    "seeds_repeated": (JAD3, ["seeds=[1,2,1]"], ["seeds", "1 is listed twice"]),
    "seeds_not_ints": (QMIX, ["seeds=[1,'a']"], ["seeds", "'a'"]),
    "seeds_and_seed": (QMIX, ["seeds=[1,2]", "seed=3"], ["seeds", "seed or seeds"]),
    "seeds_with_evaluate": (QMIX, ["seeds=[1,2]", "evaluate=True", "transfer_from=x"], ["seeds", "evaluate"]),
    "shift_without_standardise": (QMIX, ["standardise_rewards_shift=True"], ["standardise_rewards_shift"]),
    "zero_env_step_timeout": (JAD3, ["env_step_timeout=0.0"], ["env_step_timeout"]),
    "results_path_is_a_file": (QMIX, ["local_results_path=/etc/hostname"], ["local_results_path", "not a directory"]),
    "results_path_unwritable": (QMIX, ["local_results_path=/proc/decomarl_results"], ["local_results_path",
                                                                                      "cannot write"]),
}
IN_PROCESS_CASES.update(RANGE_CASES)


@pytest.mark.parametrize("case", list(IN_PROCESS_CASES))
def test_main_error_in_process(case, tmp_path, capsys, monkeypatch):
    from decomarl.main import main
    argv, updates, needles = IN_PROCESS_CASES[case]
    results = tmp_path / "res"
    monkeypatch.chdir(tmp_path)
    rc = main(["main.py", *argv, "with", f"local_results_path={results}", *updates])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("decomarl: error: "), err
    for needle in needles:
        assert needle in lines[0], f"{needle!r} not in {lines[0]!r}"
    assert os.listdir(tmp_path) == []


@pytest.fixture(scope="module")
def cli_results(tmp_path_factory):
    """Run every CLI case once, a few at a time (each is mostly interpreter start-up)."""
    procs, out = {}, {}
    pending = list(CLI_CASES)
    while pending or procs:
        while pending and len(procs) < 3:
            case = pending.pop(0)
            argv, updates, _ = CLI_CASES[case]
            base = tmp_path_factory.mktemp(case)
            work = base / "cwd"
            work.mkdir()
            results = base / "res"
            procs[case] = (start_main([*argv, "with", f"local_results_path={results}", *updates], cwd=str(work)),
                           work, results)
        case = next(iter(procs))
        proc, work, results = procs.pop(case)
        stdout, stderr = proc.communicate(timeout=300)
        out[case] = (proc.returncode, stderr, work, results)
    return out


@pytest.mark.parametrize("case", list(CLI_CASES))
def test_cli_error(case, cli_results):
    _, _, needles = CLI_CASES[case]
    returncode, stderr, work, results = cli_results[case]
    assert returncode == 2, stderr[-2000:]
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    msg = lines[0]
    assert msg.startswith("decomarl: error: "), msg
    for needle in needles:
        assert needle in msg, f"{needle!r} not in {msg!r}"
    assert not results.exists(), "a results dir was created"
    assert os.listdir(work) == [], f"files written to cwd: {os.listdir(work)}"


# ------------------------------------------------------------------------- build_config level
@pytest.mark.parametrize("overrides, needle", [
    ({"foo": 1}, "foo"),
    ({"env_args.bogus": 1}, "env_args.bogus"),
    ({"env_args": 5}, "env_args"),
    ({"t_max": "abc"}, "t_max"),
    ({"t_max": 1.5}, "t_max"),
    ({"t_max": True}, "t_max"),               # a bool is not an int here
    ({"env_args.n_pistons": 1.5}, "env_args.n_pistons"),
    ({"env_args.continuous": "yes"}, "env_args.continuous"),
    ({"gamma": "high"}, "gamma"),
    ({"mixer_args.bogus": 2}, "mixer_args.bogus"),
])
def test_build_config_rejects(overrides, needle):
    with pytest.raises(ConfigError) as e:
        build_config("qmix", "pistonball", overrides)
    msg = str(e.value)
    assert needle in msg and "\n" not in msg


def test_build_config_accepts_valid_overrides():
    cfg = build_config("qmix", "pistonball", {"t_max": 10, "lr": 1, "env_args.n_pistons": 4, "seed": 3,
                                              "mixer_args.monotonic": False})
    assert cfg["t_max"] == 10 and cfg["lr"] == 1 and cfg["seed"] == 3
    assert cfg["env_args"]["n_pistons"] == 4
    assert cfg["env_args"]["max_cycles"] == 125  # siblings of an override keep their values
    assert cfg["mixer_args"]["monotonic"] is False and cfg["mixer_args"]["mixing_embed_dim"] == 32


def test_layering_order_alg_over_env_over_default():
    cfg = build_config("qmix", "pistonball", {})
    assert cfg["epsilon_anneal_time"] == 30000  # algs/qmix.yaml
    assert cfg["grad_norm_clip"] == 50.0       # algs/qmix.yaml over default.yaml's 0.5
    assert cfg["env"] == "pistonball"          # envs/pistonball.yaml
    assert cfg["gamma"] == 0.99                # default.yaml
    assert build_config("vdn", "pistonball", {})["grad_norm_clip"] == 0.5


@pytest.mark.parametrize("alg, env, needles", [
    ("", "pistonball", ["--config", "qmix"]),
    ("nosuchalg", "pistonball", ["nosuchalg", "available", "iql", "qmix", "vdn"]),
    ("qmix", "", ["--env-config", "pistonball"]),
    ("qmix", "nosuchenv", ["nosuchenv", "pistonball"]),
    ("missing/alg.yaml", "pistonball", ["missing/alg.yaml", "no such file"]),
])
def test_build_config_bad_names(alg, env, needles):
    with pytest.raises(ConfigError) as e:
        build_config(alg, env, {})
    for n in needles:
        assert n in str(e.value)


def test_available_lists_yaml_files():
    assert {"qmix", "vdn", "iql"} <= set(available("algs"))
    assert "pistonball" in available("envs")


# ------------------------------------------------------------------------------ validate level
def _validate(alg, **overrides):
    from decomarl.config.validate import validate
    cfg = make_cfg(alg, overrides=overrides)
    validate(cfg.to_dict(), alg_name=alg)


@pytest.mark.parametrize("alg, overrides, needle", [
    ("qmix", {"env_args.continuous": True}, "continuous"),
    ("iql", {"env_args.continuous": True}, "continuous"),
    ("qmix", {GROUPS: [[0, 1], [2]], "env_args.n_pistons": 5}, GROUPS),
    ("vdn", {GROUPS: [[0, 1, 2], [2, 3, 4]], "env_args.n_pistons": 5}, GROUPS),
    ("qmix", {GROUPS: "bogus"}, GROUPS),
    ("qmix", {"checkpoint_path": "/nonexistent/run"}, "checkpoint_path"),
    ("qmix", {"t_max": 0}, "t_max"),
    ("qmix", {"batch_size": -1}, "batch_size"),
    ("qmix", {"mixer": "nosuchmixer"}, "nosuchmixer"),
    ("qmix", {"learner": "nope"}, "nope"),
    ("qmix", {"mixer": [1]}, "mixer"),      # a list where a component name belongs
    ("qmix", {"agent": ["rnn"]}, "agent"),
    ("qmix", {"target_update_mode": "sometimes"}, "target_update_mode"),
])
def test_validate_rejects(alg, overrides, needle):
    with pytest.raises(ConfigError) as e:
        _validate(alg, **overrides)
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_validate_rejects_empty_checkpoint_dir(tmp_path):
    with pytest.raises(ConfigError, match="no checkpoints"):
        _validate("qmix", checkpoint_path=str(tmp_path))


def test_validate_rejects_bad_env_arg_value():
    with pytest.raises(ValueError, match="n_actions"):
        _validate("qmix", **{"env_args.n_actions": 4})


@pytest.mark.parametrize("alg", ["qmix", "vdn", "iql"])
@pytest.mark.parametrize("groups", ["shared", "individual", [[0, 4], [1, 2, 3]]])
def test_validate_accepts_good_configs(alg, groups):
    _validate(alg, **{GROUPS: groups, "env_args.n_pistons": 5})  # no exception


def test_frozen_config_is_read_only():
    cfg = FrozenConfig(build_config("qmix", "pistonball", {}))
    assert cfg.env_args.n_pistons == 15
    with pytest.raises(TypeError):
        cfg.t_max = 5
    with pytest.raises(TypeError):
        cfg.env_args.n_pistons = 3
    with pytest.raises(AttributeError, match="no_such_key"):
        _ = cfg.no_such_key


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_frozen_config_survives_copy_and_pickle(how):
    import copy
    import pickle

    cfg = FrozenConfig(build_config("jad3", "swimmer_10x2", {}))
    other = copy.deepcopy(cfg) if how == "deepcopy" else pickle.loads(pickle.dumps(cfg))
    assert isinstance(other, FrozenConfig) and other.to_dict() == cfg.to_dict()
    assert other.critic_groups == cfg.critic_groups and other.env_args.agent_conf == "10x2"
    with pytest.raises(TypeError):
        other.t_max = 5  # still read-only


# ------------------------------------------------------------------------- algs/<alg>/<env>.yaml
@pytest.fixture
def config_copy(tmp_path, monkeypatch):
    """A private copy of src/config that the loader reads, so tests can add tuned layers."""
    import shutil

    from decomarl.config import loader as config_loader

    dst = tmp_path / "config"
    shutil.copytree(config_loader.CONFIG_DIR, dst)
    monkeypatch.setattr(config_loader, "CONFIG_DIR", str(dst))
    return dst


def test_tuned_layer_goes_after_the_alg_and_before_overrides(config_copy):
    from decomarl.config.loader import layer_paths

    (config_copy / "algs" / "qmix").mkdir(exist_ok=True)
    (config_copy / "algs" / "qmix" / "pistonball.yaml").write_text("grad_norm_clip: 7.0\nmixer_args:\n  mixing_embed_dim: 8\n")
    cfg = build_config("qmix", "pistonball", {})
    assert cfg["grad_norm_clip"] == 7.0                       # over algs/qmix.yaml's 50
    from decomarl.config.loader import read_yaml

    alg_mixer = read_yaml(str(config_copy / "algs" / "qmix.yaml"))["mixer_args"]
    assert cfg["mixer_args"] == {**alg_mixer, "mixing_embed_dim": 8}  # siblings keep the alg's values
    assert build_config("qmix", "pistonball", {"grad_norm_clip": 3.0})["grad_norm_clip"] == 3.0
    assert build_config("vdn", "pistonball", {})["grad_norm_clip"] == 0.5   # no tuned file for vdn
    assert layer_paths("qmix", "pistonball")[-1].endswith(os.path.join("algs", "qmix", "pistonball.yaml"))
    assert [os.path.basename(p) for p in layer_paths("vdn", "pistonball")][2:] == ["qmix.yaml", "vdn.yaml"]  # vdn extends qmix


@pytest.mark.parametrize("text, needle", [("bogus_key: 1\n", "bogus_key"), ("t_max: fast\n", "t_max")])
def test_tuned_layer_with_bad_key_names_file_and_key(config_copy, text, needle):
    (config_copy / "algs" / "qmix").mkdir(exist_ok=True)
    (config_copy / "algs" / "qmix" / "pistonball.yaml").write_text(text)
    with pytest.raises(ConfigError) as e:
        build_config("qmix", "pistonball", {})
    msg = str(e.value)
    assert os.path.join("qmix", "pistonball.yaml") in msg and needle in msg and "\n" not in msg


def shipped_tuned_layers() -> list[tuple[str, str]]:
    from decomarl.config.loader import CONFIG_DIR

    algs = os.path.join(CONFIG_DIR, "algs")
    return [(a, f[:-5]) for a in sorted(os.listdir(algs)) if os.path.isdir(os.path.join(algs, a))
            for f in sorted(os.listdir(os.path.join(algs, a))) if f.endswith(".yaml")]


@pytest.mark.parametrize("alg, env", shipped_tuned_layers())
def test_shipped_tuned_layers_are_valid(alg, env):
    from decomarl.registry import load_components
    from decomarl.config.validate import validate

    load_components()
    assert alg in available("algs") and env in available("envs")
    validate(build_config(alg, env, {}), alg)


def test_shipped_swimmer_tuning_reaches_the_config():
    first_and_rest = [[0], [1, 2, 3, 4, 5, 6, 7, 8, 9]]
    jad3 = build_config("jad3", "swimmer_10x2", {})
    assert jad3["actor_groups"] == first_and_rest and jad3["critic_groups"] == first_and_rest
    facmac = build_config("facmac", "swimmer_10x2", {})
    assert facmac["actor_groups"] == first_and_rest and facmac["critic_groups"] == "shared"
    assert build_config("jad3", "swimmer", {})["critic_groups"] == "individual"
    # the saved configurations' τ 0.005 for JAD3; FACMAC's mixed critic diverges with it here
    assert {build_config("jad3", e, {})["target_tau"] for e in ("swimmer", "swimmer_10x2")} == {0.005}
    assert {build_config("facmac", e, {})["target_tau"] for e in ("swimmer", "swimmer_10x2")} == {0.001}
    assert build_config("jad3", "swimmer_10x2", {})["target_sigma_clock"] == "critic_updates"
    assert build_config("jad3", "pistonball_continuous", {})["target_tau"] == 0.005  # the thesis's value elsewhere
    assert build_config("td3", "swimmer", {})["gamma"] == 0.9999
    iql = build_config("iql_continuous", "swimmer", {})  # its 8-env saved configuration (figure 43)
    assert (iql["actor_groups"], iql["critic_groups"], iql["critic_lr"], iql["start_steps"]) == \
        ("individual", "shared", 0.0005, 10000)
    maddpg = build_config("maddpg", "swimmer", {})
    assert (maddpg["sigma_start"], maddpg["sigma_finish"], maddpg["actor_lr"], maddpg["buffer_size"]) == \
        (0.2, 0.15, 0.0005, 500000)


@pytest.mark.parametrize("test_env_args, needle", [
    ({"n_pistons": 5}, "test_env_args: the test env differs from the training env"),  # another agent count
    ({"n_actions": 4}, "test_env_args: the test env could not be built (env_args.n_actions: must be 2"),
])
def test_bad_test_env_args_are_one_line_errors(test_env_args, needle):
    from decomarl.registry import load_components
    from decomarl.config.validate import ConfigError, validate
    load_components([])
    cfg = build_config("qmix", "pistonball", {"env_args.n_pistons": 3, "test_env_args": test_env_args})
    with pytest.raises(ConfigError) as e:
        validate(cfg)
    assert str(e.value).startswith(needle) and "\n" not in str(e.value), str(e.value)
