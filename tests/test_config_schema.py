"""The config schema read from YAML spec comments: grammar, checks, declarations, generated tables."""
from __future__ import annotations

import math
import os

import pytest

from decomarl.config.loader import ConfigError, available, build_config
from decomarl.config.schema import KeySpec, Range, Schema, SchemaError, parse_spec, read_specs
from decomarl.config.tables import main


@pytest.mark.parametrize("comment, describe", [
    ("float [0, 1] | discount", "float [0, 1]"),
    ("int [1, inf) | units", "int [1, inf)"),
    ("float (0, inf) | lr", "float (0, inf)"),
    ("{hard, soft} | mode", "{hard, soft}"),
    ("list? | partition", "list?"),
    ("int? [0, inf) | obsk", "int? [0, inf)"),
    ("groups | sharing", "groups"),
    ("map? | kwargs", "map?"),
])
def test_spec_grammar(comment, describe):
    spec = parse_spec(comment, "k")
    assert spec is not None and spec.describe() == describe and spec.doc


@pytest.mark.parametrize("comment", ["2: down, up (the thesis); 3: down, stay, up", "false: approximation 1 only",
                                     "unused: one central critic", "c"])
def test_prose_is_not_a_spec(comment):
    assert parse_spec(comment, "k") is None


def test_bad_range_names_file_line_and_key():
    with pytest.raises(SchemaError, match=r"^f.yaml:3: k: a range needs type int or float"):
        parse_spec("str [0, 1] | x", "k", "f.yaml", 3)


@pytest.mark.parametrize("rng, inside, outside", [
    (Range(0, 1, False, False), [0, 0.5, 1], [-1e-9, 1.0000001, math.nan]),
    (Range(0, 1, True, False), [1e-12, 1], [0]),
    (Range(1, math.inf, False, True), [1, 10 ** 9], [0, 0.999]),
])
def test_range_bounds(rng, inside, outside):
    assert all(rng.contains(x) for x in inside) and not any(rng.contains(x) for x in outside)


@pytest.mark.parametrize("spec, good, bad", [
    ("int [1, inf) | x", [1, 5], [0, 1.5, True, "3", None]),
    ("float [0, 1] | x", [0, 0.3, 1], [1.1, False, "0.1"]),
    ("bool | x", [True, False], [0, 1, "true"]),
    ("{a, b} | x", ["a", "b"], ["c", 1, None]),
    ("groups | x", ["shared", "individual", [[0], [1, 2]]], ["everyone", [[0, 0.5]], [[True]], [[-1]], [0, 1]]),
    ("strs | x", ["m", ["a", "b"], []], [[1], 3]),
    ("list? | x", [None, [1], []], ["[1]", 3]),
])
def test_values_against_specs(spec, good, bad):
    s = parse_spec(spec, "key")
    for v in good:
        s.check(v)
    for v in bad:
        with pytest.raises(ValueError, match="^key: "):
            s.check(v)


def test_every_shipped_config_builds_and_every_key_has_a_spec():
    from decomarl.config.loader import declaring_layers, schema
    for alg in available("algs"):
        for env in available("envs"):
            cfg = build_config(alg, env, {})
            sch = schema(alg, env)
            sch.check(cfg)
            for path in declaring_layers(alg, env):
                for key in read_specs(path).keys:
                    assert key == "extends" or sch.known(key), (path, key)


def test_a_key_declared_twice_differently_is_an_error(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("lr: 0.1  # float (0, inf) | learning rate\n")
    b.write_text("lr: 0.2  # int [1, 5] | learning rate\n")
    s = Schema()
    s.declare(read_specs(str(a)))
    with pytest.raises(SchemaError, match=r"b.yaml:1: lr: declared as int \[1, 5\], but .*a.yaml:1 declares it"):
        s.declare(read_specs(str(b)))


def test_misspelled_key_in_a_user_alg_yaml_is_one_line(tmp_path, capsys, monkeypatch):
    """Before the schema, ``lerning_rate`` in a user's own --config YAML was silently a new key."""
    from decomarl.main import main as decomarl_main
    alg = tmp_path / "my_qmix.yaml"
    alg.write_text("extends: qmix\nlerning_rate: 0.01\n")
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    rc = decomarl_main(["main.py", f"--config={alg}", "--env-config=pistonball"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and str(alg) in lines[0] and "lerning_rate: unknown config key" in lines[0]
    assert os.listdir(work) == []


def test_a_user_alg_yaml_may_declare_a_new_key_with_a_spec(tmp_path):
    alg = tmp_path / "my_qmix.yaml"
    alg.write_text("extends: qmix\nmy_coef: 0.5  # float [0, 1] | my learner's coefficient\n")
    assert build_config(str(alg), "pistonball", {})["my_coef"] == 0.5
    with pytest.raises(ConfigError, match=r"^my_coef: must be in \[0, 1\], got 2"):
        build_config(str(alg), "pistonball", {"my_coef": 2})


def test_tuned_layer_value_out_of_range_names_its_file(tmp_path, monkeypatch):
    import decomarl.config.loader as loader
    import shutil
    config = tmp_path / "config"
    shutil.copytree(loader.CONFIG_DIR, config)
    monkeypatch.setattr(loader, "CONFIG_DIR", str(config))
    (config / "algs" / "qmix").mkdir()
    (config / "algs" / "qmix" / "pistonball.yaml").write_text("gamma: 2.0\n")
    with pytest.raises(ConfigError, match=r"qmix/pistonball.yaml: gamma: must be in \[0, 1\], got 2.0$"):
        build_config("qmix", "pistonball", {})


def test_generated_key_tables_are_current(capsys):
    assert main([]) == 0, capsys.readouterr().err


def test_keyspec_describe_round_trips():
    spec = KeySpec("x", "int", nullable=True, range=Range(0, math.inf, False, True))
    assert parse_spec(f"{spec.describe()} | doc", "x").describe() == spec.describe()


def test_command_line_lists_and_bools_get_their_types():
    """``with observers=[file,sql]`` reaches the config as the string "[file,sql]" (Sacred's parser
    keeps what is not a Python literal): a ``strs`` key gets the list, other keys keep the string."""
    from decomarl.config.loader import command_line_values, build_config
    cfg = build_config("qmix", "pistonball", {"observers": "[file, sql]", "sql_url": "sqlite:///x.db"})
    assert cfg["observers"] == ["file", "sql"]
    assert command_line_values("qmix", "pistonball", {"plugins": "['a.b']", "sql_url": "[x]"}) == \
        {"plugins": ["a.b"], "sql_url": "[x]"}
    # bools written in lower case, flat or nested as Sacred nests dotted updates
    assert command_line_values("qmix", "pistonball", {"use_tqdm": "false", "env_args": {"random_drop": "True"},
                                                      "env_args.random_rotate": "false"}) == \
        {"use_tqdm": False, "env_args": {"random_drop": True}, "env_args.random_rotate": False}
    # YAML's null for a nullable key that is not a string; a string key keeps the word
    assert command_line_values("qmix", "pistonball", {"test_seed": "null", "test_env_args": "~",
                                                      "sql_url": "null"}) == \
        {"test_seed": None, "test_env_args": None, "sql_url": "null"}
    assert build_config("qmix", "pistonball", {"test_seed": "Null"})["test_seed"] is None
